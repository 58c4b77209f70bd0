"""cml_maze_ros.bench: a cheap smoke run of the CLI and the ROS trace / profile analysis
on synthetic input (the ROS section itself runs real processes and is not run here)."""
from __future__ import annotations

import importlib
import json

from cml_maze_ros import bench


def test_quick_bench_sections_run_and_write_json(tmp_path):
    out = tmp_path / 'bench.json'
    md = tmp_path / 'bench.md'
    rc = bench.main(['--quick', '--sections', 'quality,batch', '--mazes', '10',
                     '--out', str(md), '--json', str(out)])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data['quality']['ours']['n'] == 10
    assert data['batch']['n'] == 200 and data['batch']['success'] == 1.0
    text = md.read_text()
    assert text.startswith('# Benchmarks')
    assert 'cml-maze bench --quick --sections quality,batch --mazes 10' in text
    assert 'Performance work' not in text and 'dc9c5ff' not in text     # numbers, no changelog


def test_unknown_section_is_refused(capsys):
    assert bench.main(['--quick', '--sections', 'nope']) == 2


def _synthetic_trace(moves=5, arrive_at=2):
    """grid_planner/maze_sim events for ``moves`` moves, 1 ms apart, one subgoal wait."""
    gp, ms = [], []
    t = 100.0
    for i in range(moves):
        gp += [(t, 'pub', 'move'), (t + 1e-5, 'pubend', 'move')]
        ms += [(t + 3e-4, 'cb', 'move'), (t + 4e-4, 'pub', 'move_result'),
               (t + 4.5e-4, 'pubend', 'move_result'), (t + 5e-4, 'end', 'move')]
        gp += [(t + 7e-4, 'cb', 'move_result'), (t + 7.5e-4, 'end', 'move_result')]
        if i == arrive_at:
            gp += [(t + 5e-3, 'cb', 'grid_target'), (t + 5.1e-3, 'end', 'grid_target')]
            t += 5e-3
        t += 1e-3
    return {'grid_planner': sorted(gp), 'maze_sim': sorted(ms)}


def test_analyse_trace_cuts_moves_into_segments():
    T = bench.analyse_trace(_synthetic_trace())
    assert T['moves'] == 5 and T['subgoal_waits'] == 1
    seg = T['segments']
    assert abs(seg['hop1']['median_ms'] - 0.3) < 1e-6
    assert abs(seg['maze_sim']['median_ms'] - 0.1) < 1e-6
    assert abs(seg['hop2']['median_ms'] - 0.3) < 1e-6
    total = sum(s['per_move_ms'] for s in seg.values())
    # the segments tile the time from the first to the last move
    assert abs(total - T['ms_per_move']) < 0.35
    assert T['nodes']['maze_sim']['callbacks']['move'] > 0.9


def test_aggregate_pyspy_splits_spinning_samples_by_category():
    wait = bench.rcl_wait_frame()
    head = ('process 1:"python -m cml_maze_ros.ros.launcher";process 2:"python -m cml_maze_ros.ros.nodes.maze_sim '
            '--ros-args";<module> (cml_maze_ros/ros/nodes/maze_sim.py:1);spin (rclpy/__init__.py:324)')
    raw = '\n'.join([
        f'{head};SingleThreadedExecutor.spin_once (rclpy/executors.py:941);{wait} 30',
        f'{head};SingleThreadedExecutor.spin_once (rclpy/executors.py:941);Task.__call__ (rclpy/task.py:304);'
        'MazeSim.on_move (cml_maze_ros/ros/nodes/maze_sim.py:120);Publisher.publish (rclpy/publisher.py:72) 5',
        f'{head};MazeSim.on_move (cml_maze_ros/ros/nodes/maze_sim.py:120);touch_to_msg (cml_maze_ros/ros/ros_io.py:572) 2',
        'process 1:"python -m cml_maze_ros.ros.launcher";process 2:"python -m cml_maze_ros.ros.nodes.maze_sim";'
        '<module> (cml_maze_ros/ros/nodes/maze_sim.py:1);import_module (importlib/__init__.py:1) 40',
    ])
    agg = bench.aggregate_pyspy(raw)
    assert set(agg) == {'maze_sim'}                     # start-up samples (no spin) left out
    assert agg['maze_sim']['wait (rcl_wait: idle until a message)'] == 30
    assert agg['maze_sim']['publish (rclpy + DDS write)'] == 5
    assert agg['maze_sim']['message <-> numpy/JSON (ros_io)'] == 2


def test_aggregate_pyspy_counts_the_events_executor_wait():
    spin = bench.node_spin_frame()
    head = ('process 1:"python -m cml_maze_ros.ros.launcher";process 2:"python -m cml_maze_ros.ros.nodes.grid_planner '
            f'--ros-args";<module> (cml_maze_ros/ros/nodes/grid_planner.py:1);main (x);{spin}')
    raw = '\n'.join([f'{head} 40',
                     f'{head};GridPlanner.on_result (cml_maze_ros/ros/nodes/grid_planner.py:110) 3'])
    agg = bench.aggregate_pyspy(raw)
    assert agg['grid_planner']['wait + C++ EventsExecutor (idle, take, dispatch)'] == 40
    assert agg['grid_planner']['node callback code (cml_maze_ros/ros/nodes)'] == 3


def test_kinds_section_reports_every_kind_and_the_goal_change():
    K = bench.kinds(sizes=((10, 20),), n_mazes=(2,), gc_sizes=((10, 20),), gc_mazes=1, gc_number=2,
                    gc_repeat=1, gc_astar_number=1, kind_names=('paper', 'labyrinth'), gc_kinds=('field',))
    assert [(r['kind'], r['rows'], r['cols'], r['n']) for r in K['rows']] == \
        [('paper', 10, 20, 2), ('labyrinth', 10, 20, 2)]
    for r in K['rows']:
        assert r['seeds'] == [bench.SEED0, bench.SEED0 + 1]
        assert 0.0 <= r['success'] <= 1.0 and r['n'] == 2
        assert sum(r['reasons'].values()) == round((1 - r['success']) * r['n'])
        for key in ('landmarks', 'nodes', 'edges', 'bundles', 'build_s', 'derive_s'):
            assert set(r[key]) == {'mean', 'max'} and r[key]['max'] >= r[key]['mean']
        assert r['nodes']['mean'] >= 3                         # h, k, t at least
    (g,) = K['goal_change']
    assert (g['kind'], g['rows'], g['cols'], g['measured']) == ('field', 10, 20, 1)
    for key in ('cml_us', 'astar_us', 'astar_rebuild_us', 'plan_us', 'map_us'):
        assert g[key] > 0
    assert g['of_astar'] == g['cml_us'] / g['astar_us']
    text = bench.kinds_markdown(K)
    assert '`labyrinth` | 10x20 | 2 |' in text and '**Goal change**' in text
    targets = bench.kinds_targets(K)
    assert len(targets) == 5 and all(len(row) == 4 for row in targets)
    assert targets[-1][2] == 'not run'                     # no 101x101 row in this run


def test_kinds_episode_turns_a_planner_exception_into_a_failure(monkeypatch):
    # the package re-exports the function kinds(), which hides its submodule of that name
    kinds_section = importlib.import_module('cml_maze_ros.bench.kinds')

    class Broken(kinds_section.Agent):
        def run(self, *args, **kwargs):
            raise KeyError('landmark gone')
    monkeypatch.setattr(kinds_section, 'Agent', Broken)
    rec = kinds_section.kind_episode('field', 10, 20, bench.SEED0)
    assert not rec['success'] and rec['reason'] == 'Agent.run raised KeyError'
    assert 'landmark gone' in rec['error'] and rec['build_s'] > 0
    row = kinds_section.summarise_kind([rec], 'field', 10, 20, 0.0)
    assert row['reasons'] == {'Agent.run raised KeyError': 1} and row['ratio']['n'] == 0
    g = kinds_section.goal_change('field', 10, 20, 1, number=1, repeat=1, astar_number=1)
    assert g['measured'] == 0 and list(g['errors']) == ["KeyError: 'landmark gone'"]
    assert '| `field` | 10x20 | 0 | failed: KeyError' in kinds_section.goal_change_table({'goal_change': [g]})


def test_quick_bench_runs_the_kinds_section_into_the_report(tmp_path):
    out, md = tmp_path / 'bench.json', tmp_path / 'bench.md'
    assert bench.main(['--quick', '--sections', 'kinds', '--out', str(md), '--json', str(out)]) == 0
    data = json.loads(out.read_text())
    assert {r['kind'] for r in data['kinds']['rows']} == set(bench.KINDS)
    assert data['kinds']['counts'] == {'10x20': 3, '21x41': 3}
    text = md.read_text()
    assert '## 6. Maze kinds' in text and 'maze kinds: success, every kind and size' in text


def test_rows_mean_se_weighs_rows_alike_and_adds_their_variances():
    import numpy as np
    from cml_maze_ros.bench.common import rows_mean_se
    mean, se = rows_mean_se([np.array([1.0, 2.0, 3.0]), np.array([2.0, 2.5])])
    assert mean == 2.125                                   # (2 + 2.25) / 2, not the pooled 2.1
    assert abs(se - np.sqrt(1.0 / 3 + 0.125 / 2) / 2) < 1e-12
