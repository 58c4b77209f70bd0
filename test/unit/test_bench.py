"""cml_maze_ros.bench: a cheap smoke run of the CLI and the ROS trace / profile analysis
on synthetic input (the ROS section itself runs real processes and is not run here)."""
from __future__ import annotations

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
    wait = bench._rcl_wait_frame()
    head = ('process 1:"python -m cml_maze_ros.launcher";process 2:"python -m cml_maze_ros.nodes.maze_sim '
            '--ros-args";<module> (cml_maze_ros/nodes/maze_sim.py:1);spin (rclpy/__init__.py:324)')
    raw = '\n'.join([
        f'{head};SingleThreadedExecutor.spin_once (rclpy/executors.py:941);{wait} 30',
        f'{head};SingleThreadedExecutor.spin_once (rclpy/executors.py:941);Task.__call__ (rclpy/task.py:304);'
        'MazeSim.on_move (cml_maze_ros/nodes/maze_sim.py:120);Publisher.publish (rclpy/publisher.py:72) 5',
        f'{head};MazeSim.on_move (cml_maze_ros/nodes/maze_sim.py:120);touch_to_msg (cml_maze_ros/ros_io.py:572) 2',
        'process 1:"python -m cml_maze_ros.launcher";process 2:"python -m cml_maze_ros.nodes.maze_sim";'
        '<module> (cml_maze_ros/nodes/maze_sim.py:1);import_module (importlib/__init__.py:1) 40',
    ])
    agg = bench.aggregate_pyspy(raw)
    assert set(agg) == {'maze_sim'}                     # start-up samples (no spin) left out
    assert agg['maze_sim']['wait (rcl_wait: idle until a message)'] == 30
    assert agg['maze_sim']['publish (rclpy + DDS write)'] == 5
    assert agg['maze_sim']['message <-> numpy/JSON (ros_io)'] == 2


def test_aggregate_pyspy_counts_the_events_executor_wait():
    spin = bench._node_spin_frame()
    head = ('process 1:"python -m cml_maze_ros.launcher";process 2:"python -m cml_maze_ros.nodes.grid_planner '
            f'--ros-args";<module> (cml_maze_ros/nodes/grid_planner.py:1);main (x);{spin}')
    raw = '\n'.join([f'{head} 40',
                     f'{head};GridPlanner.on_result (cml_maze_ros/nodes/grid_planner.py:110) 3'])
    agg = bench.aggregate_pyspy(raw)
    assert agg['grid_planner']['wait + C++ EventsExecutor (idle, take, dispatch)'] == 40
    assert agg['grid_planner']['node callback code (cml_maze_ros/nodes)'] == 3
