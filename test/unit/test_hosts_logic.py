"""hosts.py and bench/hosts.py without namespaces: status parsing, run summaries, the
section's table and targets from synthetic rows."""
from __future__ import annotations

import json

import pytest

from cml_maze_ros.bench.hosts import hosts_markdown, hosts_targets, row_summary
from cml_maze_ros.ros.hosts import Hosts, parse_status_line, summarize_statuses


def _status(state, stamp, moves, **extra):
    return {'state': state, 'stamp': stamp, 'moves': moves, **extra}


def test_parse_status_line():
    body = {'seq': 3, 'stamp': 1.5, 'moves': 4}
    got = parse_status_line('[status] subgoal ' + json.dumps(body) + '\n')
    assert got == {**body, 'state': 'subgoal'}
    assert parse_status_line('[launcher] hello') is None
    assert parse_status_line('[status] subgoal {not json') is None
    assert parse_status_line('[status] subgoal [1, 2]') is None


def test_summary_times_the_run_and_finds_the_longest_stall():
    statuses = [{'state': 'started', 'stamp': 0.0},
                _status('policy_accepted', 10.0, 0),
                _status('subgoal', 10.5, 20),
                _status('goal_reached', 11.0, 50),
                _status('subgoal', 14.0, 60),          # a 3 s stall
                _status('complete', 14.5, 100, goals_completed=['k', 't'])]
    s = summarize_statuses(statuses)
    assert s['ok'] and s['moves'] == 100 and s['goals_completed'] == ['k', 't']
    assert s['run_s'] == pytest.approx(4.5)
    assert s['moves_per_s'] == pytest.approx(100 / 4.5)
    assert s['stall_s'] == pytest.approx(3.0)
    assert s['first_leg_s'] == 0.0 and s['steady_moves_per_s'] == pytest.approx(100 / 4.5)
    slow_start = [_status('policy_accepted', 0.0, 0), _status('subgoal', 0.1, 0),
                  _status('subgoal_reached', 2.0, 10),          # discovery still finishing
                  _status('subgoal', 2.1, 10), _status('complete', 3.0, 100)]
    s = summarize_statuses(slow_start)
    assert s['first_leg_s'] == pytest.approx(2.0)
    assert s['steady_moves_per_s'] == pytest.approx(90 / 1.0)
    assert s['moves_per_s'] == pytest.approx(100 / 3.0)
    assert s['stall_s'] == pytest.approx(0.9)                   # the first leg is not a stall
    failed = summarize_statuses(statuses[:3] + [{'state': 'failed', 'stamp': 11, 'moves': 20,
                                                 'error': 'boxed in'}])
    assert not failed['ok'] and failed['reason'] == 'boxed in'
    assert summarize_statuses(statuses[:1])['ok'] is False


def test_hosts_names_are_checked():
    with pytest.raises(ValueError):
        Hosts([])
    with pytest.raises(ValueError):
        Hosts(['a', 'a'])


def _run(mps, moves=312, ok=True, stall=0.05, rtt=1.0):
    return {'ok': ok, 'moves': moves, 'moves_per_s': mps, 'steady_moves_per_s': mps,
            'first_leg_s': 0.1, 'run_s': moves / mps, 'stall_s': stall,
            'rtt': {'median_ms': rtt, 'p95_ms': 2 * rtt, 'timed_out': 0}}


def test_section_targets_and_table_from_rows():
    H = {'core_moves': 312, 'policy': 'k t h', 'maze_seed': 0, 'rows': [
        {'label': 'one host', 'fault': None, 'runs': [_run(800), _run(600), _run(700)]},
        {'label': 'three hosts', 'fault': None, 'runs': [_run(400), _run(500), _run(450)]},
        {'label': 'three hosts, 10 % loss each way on B', 'fault': ('loss', 10), 'runs': [_run(200)]},
        {'label': 'three hosts, 20 % loss each way on B', 'fault': ('loss', 20),
         'runs': [_run(50, moves=313)]},                       # one move too many
        {'label': 'three hosts, B cut for 10 s', 'fault': ('cut', 10), 'runs': [_run(30, stall=10.6)]}]}
    T = hosts_targets(H)
    assert T['cross_of_one'] == pytest.approx(450 / 700)
    assert T['loss10_of_cross'] == pytest.approx(200 / 450)
    assert T['loss20_of_cross'] == pytest.approx(50 / 450)
    assert T['cut10_stall_s'] == pytest.approx(10.6)
    assert not row_summary(H['rows'][3], 312)['core_moves']
    md = hosts_markdown(H)
    assert '**moves differ**' in md and '| one host | 3/3 | 700 | 800 / 600 / 700 | 700 |' in md
    assert hosts_markdown({'skipped': 'not root'}) == 'Skipped: not root.'
