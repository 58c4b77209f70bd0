"""``cml-maze minigrid --all``: the suite runner, its rows, its table and its bad input."""
import json

import pytest

from cml_maze_ros.worlds import minigrid_cli
from cml_maze_ros.worlds.minigrid_suite import (EnvRow, family, markdown, registered_envs,
                                                run_env, run_suite, summarize, verdict)


def test_every_registered_env_is_listed_once_with_its_family():
    envs = registered_envs()
    assert len(envs) == len(set(envs)) >= 170
    assert all(e.startswith(('MiniGrid-', 'BabyAI-')) for e in envs)
    assert family('BabyAI-PutNextS5N2Carrying-v0') == 'PutNext'
    assert family('MiniGrid-DoorKey-16x16-v0') == 'DoorKey'
    assert family('BabyAI-GoToLocalS8N7-v0') == 'GoToLocal'
    assert family('MiniGrid-LavaCrossingS11N5-v0') == 'LavaCrossing'
    assert family('BabyAI-KeyCorridorS3R3-v0') == 'KeyCorridor'


def test_a_small_env_row_has_ours_the_oracle_and_the_bot():
    row = run_env('BabyAI-GoToRedBallNoDists-v0', [0, 1], time_limit=60)
    assert row.status == 'ran' and row.done == 2
    assert row.ours_success == 1.0 and row.oracle_success == 1.0
    assert row.bot_success is not None and row.bot_steps >= row.oracle_steps
    assert row.ratio >= 1.0 - 1e-9
    assert verdict(row) == 'solved'


def test_a_minigrid_env_has_no_bot_column():
    row = run_env('MiniGrid-DoorKey-5x5-v0', [0], time_limit=60)
    assert row.ours_success == 1.0 and row.bot_success is None


def test_a_refused_mission_gets_a_reason_row():
    row = run_env('MiniGrid-Playground-v0', [0], time_limit=60)
    assert verdict(row) == 'refused'
    assert 'mission' in row.reason


def test_an_env_past_its_time_limit_is_a_timed_out_row():
    row = run_env('BabyAI-GoToSeq-v0', list(range(50)), time_limit=0.3)
    assert row.status == 'timed out'
    assert row.reason.startswith('timed out after 0.3 s')
    assert row.done < 50


def test_summary_counts_verdicts_and_compares_with_the_bot():
    rows = [EnvRow('BabyAI-A-v0', 'A', ours_success=1.0, ours_steps=10, bot_success=1.0,
                   bot_steps=30, ratio=1.1, done=1),
            EnvRow('BabyAI-B-v0', 'B', ours_success=0.5, ours_steps=10, bot_success=1.0,
                   bot_steps=30, ratio=1.0, done=2),
            EnvRow('MiniGrid-C-v0', 'C', status='refused', reason='no skill')]
    s = summarize(rows)
    assert s['counts'] == {'solved': 1, 'partly': 1, 'refused': 1}
    assert s['bot_levels'] == 2 and s['ours_at_least_bot'] == 1
    assert s['below_bot'] == ['BabyAI-B-v0']
    assert s['ours_steps_both'] == 10 and s['bot_steps_both'] == 30
    assert s['max_ratio_env'] == 'BabyAI-A-v0'
    md = markdown(rows, {'command': 'x', 'when': 'now', 'seconds': 1, 'jobs': 1,
                         'time_limit': 5, 'seeds': '0'})
    assert '7×7 view' in md and '| MiniGrid-C-v0 | refused |' in md and 'no skill' in md


def test_all_writes_the_table_and_the_json(tmp_path, capsys):
    md, js = tmp_path / 'minigrid.md', tmp_path / 'rows.json'
    rc = minigrid_cli.main(['--all', '--envs', '^MiniGrid-(Empty-5x5|Playground)-v0$', '--seeds',
                            '0-1', '--out', str(md), '--json', str(js), '--jobs', '1'])
    assert rc == 0
    data = json.loads(js.read_text())
    assert [r['env_id'] for r in data['rows']] == ['MiniGrid-Empty-5x5-v0', 'MiniGrid-Playground-v0']
    assert data['summary']['counts'] == {'solved': 1, 'refused': 1}
    text = md.read_text()
    assert '| MiniGrid-Empty-5x5-v0 | solved |' in text
    assert '1 solved' in capsys.readouterr().out


@pytest.mark.parametrize('argv', [
    ['--all', '--seeds', '5-2'],
    ['--all', '--envs', 'NoSuchFamily'],
    ['--all', '--envs', '('],
    ['--all', 'MiniGrid-DoorKey-5x5-v0'],
    ['--all', '--jobs', '0'],
    ['--seeds', '0'],
])
def test_bad_input_is_one_line_and_exit_2(argv, capsys):
    assert minigrid_cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('error:')


def test_suite_over_two_workers_keeps_the_order():
    envs = ['MiniGrid-Empty-6x6-v0', 'MiniGrid-Empty-5x5-v0']
    rows = run_suite(envs, [0], time_limit=60, jobs=2, progress=False)
    assert [r.env_id for r in rows] == envs
    assert all(verdict(r) == 'solved' for r in rows)
