"""The bench's named-only sections (explore_bound, explore_choice, causal, explore_graph,
minigrid_graph), each run through the command line on a tiny input: the report has its
section and the numbers are there and finite. The two graph sections start the real
launcher (a few seconds each) and are skipped where rclpy is missing."""
from __future__ import annotations

import json
import math

import pytest

from cml_maze_ros import bench
from cml_maze_ros.bench.ros_runs import ros_available
from cml_maze_ros.core.kinds import KINDS


def _run(tmp_path, *args) -> tuple:
    out, md = tmp_path / 'bench.json', tmp_path / 'bench.md'
    assert bench.main(['--quick', '--jobs', '1', '--out', str(md), '--json', str(out), *args]) == 0
    return json.loads(out.read_text()), md.read_text()


def _finite(*xs) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


def test_named_only_sections_stay_out_of_a_plain_run():
    assert set(bench.NAMED_ONLY) <= set(bench.SECTIONS)
    assert not set(bench.NAMED_ONLY) & set(bench.DEFAULT_SECTIONS)
    assert bench.build_parser().parse_args([]).sections == ','.join(bench.DEFAULT_SECTIONS)


def test_explore_bound_section(tmp_path):
    data, text = _run(tmp_path, '--sections', 'explore_bound')
    X = data['explore_bound']
    assert [w['weight'] for w in X['weights']] == [0.05, 0.5]
    for w in X['weights']:
        assert len(w['rows']) == len(KINDS) and all(r['n'] == 2 for r in w['rows'])
        assert _finite(w['mean'], w['se']) and w['mean'] >= 1.0       # never below the optimum
        assert all(x >= 1.0 for r in w['rows'] for x in r['ratios'])
        assert w['mean'] == pytest.approx(sum(r['mean'] for r in w['rows']) / len(KINDS))
    assert '## Unknown maze: the search with the walls known' in text and 'weight 0.05' in text


def test_explore_bound_matches_walls_known_search():
    from cml_maze_ros.core.kinds import generate_maze
    X = bench.explore_bound(((10, 20),), (2,), (0.05,), kind_names=('rooms',))
    got = [bench.walls_known_search(generate_maze('rooms', 10, 20, s), 3, 0.05) for s in (5000, 5001)]
    assert X['weights'][0]['rows'][0]['ratios'] == got


def test_explore_choice_section_restores_the_gain_weight(tmp_path):
    from cml_maze_ros.core import explore_choice
    weight = explore_choice.GAIN_WEIGHT
    data, text = _run(tmp_path, '--sections', 'explore_choice', '--mazes', '3')
    X = data['explore_choice']
    assert explore_choice.GAIN_WEIGHT == weight and X['weight'] == weight
    assert X['n'] == 3 * len(KINDS) and not X['failures']
    for key in ('ranked', 'nearest', 'paired'):
        assert _finite(X[key]['mean'], X[key]['se'])
    assert X['paired']['mean'] == pytest.approx(X['ranked']['mean'] - X['nearest']['mean'])
    assert '## Unknown maze: frontier ranking against the nearest frontier' in text
    assert 'cml-maze bench --quick --sections explore_choice --mazes 3' in text


def test_causal_section(tmp_path):
    pytest.importorskip('minigrid')
    data, text = _run(tmp_path, '--sections', 'causal')
    C = data['causal']
    assert C['seeds'] == [100, 101] and len(C['rows']) == 2
    S = C['summary']
    assert S['envs'] == 2 and _finite(S['given'], S['learned'], S['steps_ratio'])
    for r in C['rows']:
        assert _finite(r['given']['steps'], r['learned']['steps'])
        assert r['learned']['causal']['trials'] >= r['learned']['causal']['failed']
    assert 'Over the 2 envs: mean success given' in text and r['env_id'] in text


def test_minigrid_graph_section_without_the_launcher(tmp_path):
    pytest.importorskip('minigrid')
    data, text = _run(tmp_path, '--sections', 'minigrid_graph', '--mazes', '2',
                      '--graph-seeds', 'none')
    M = data['minigrid_graph']
    assert M['seeds'] == [100, 101] and M['graph_seeds'] == [] and len(M['rows']) == 1
    row = M['rows'][0]
    assert not row['graph'] and len(row['inproc']) == len(row['twin']) == 2
    assert all(_finite(r['steps'], r['seconds']) for r in row['inproc'] + row['twin'])
    assert '## Minigrid: the node graph, one env per family' in text and '--graph-seeds none' in text


def test_bad_graph_seeds_are_refused():
    assert bench.main(['--quick', '--sections', 'minigrid_graph', '--graph-seeds', 'x']) == 2


@pytest.mark.skipif(ros_available() is not None, reason=f'ROS graph: {ros_available()}')
def test_minigrid_graph_section_through_the_launcher(tmp_path):
    pytest.importorskip('minigrid')
    data, _ = _run(tmp_path, '--sections', 'minigrid_graph')
    row = data['minigrid_graph']['rows'][0]
    assert len(row['graph']) == 1 and _finite(row['graph'][0]['seconds'])
    assert (row['graph'][0]['success'], row['graph'][0]['steps']) == \
        (row['inproc'][0]['success'], row['inproc'][0]['steps'])


@pytest.mark.skipif(ros_available() is not None, reason=f'ROS graph: {ros_available()}')
def test_explore_graph_section(tmp_path):
    data, text = _run(tmp_path, '--sections', 'explore_graph')
    (r,) = data['explore_graph']['rows']
    assert r['maze'] == 'paper 10x20 seed 0' and r['match'], r
    assert len(r['graph_policy_s']) == 2 and _finite(*r['graph_policy_s'], r['core_s'])
    assert '| paper 10x20 seed 0 | 0 |' in text and '| yes |' in text


def test_a_full_run_of_named_only_sections_writes_no_default_report(monkeypatch):
    from cml_maze_ros.bench import runner
    ran, rendered = [], []
    monkeypatch.setattr(runner, 'render_markdown', lambda *a: rendered.append(a) or '')
    monkeypatch.setattr(runner, 'explore_choice_bench', lambda *a, **k: ran.append(a) or {
        'weight': 0.05, 'radius': 3, 'seed0': 1000, 'cells': [], 'n': 0, 'failures': [],
        'counts': {}, 'seconds': 0.0, **{k: {'mean': None, 'se': None, 'rows': []}
                                         for k in ('ranked', 'nearest', 'paired')}})
    assert bench.main(['--sections', 'explore_choice']) == 0
    assert ran and not rendered            # docs/benchmarks.md is left alone
