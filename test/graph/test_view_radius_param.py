"""maze_sim's view radius changed while the robot explores (`cml-maze param set maze_sim
view_radius 2` on a running `--knowledge explore` graph): every observation after the
change reads the cells the new radius sees, the run goes on to its end, and a value out of
the descriptor's range is refused with the reason."""
from __future__ import annotations

import subprocess
import sys

import pytest

from cml_maze_ros.core.belief import Sensors
from cml_maze_ros.core.world import generate_paper_maze
from cml_maze_ros.ros import ros_io

pytestmark = pytest.mark.graph

SEED = 3              # the paper-class maze of seed 3: 108 moves for k t h at radius 0


def param(ros_env, *args):
    return subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'param', *args,
                           '--wait', '30'], env=ros_env.env, capture_output=True, text=True,
                          timeout=90)


def seen(obs) -> set:
    return {(tuple(cell), bool(free), name) for cell, free, name in obs.seen}


def radius_of(obs, sensors) -> int:
    """The radius (of ``sensors``: radius -> Sensors) whose reading ``obs`` is exactly."""
    found = [r for r, s in sensors.items() if seen(s.sense(obs.cell)) == seen(obs)]
    assert len(found) == 1, (obs, found)
    return found[0]


def test_view_radius_changes_while_exploring_and_out_of_range_is_refused(
        start_node, listener, ros_env, tmp_path):
    from rclpy.qos import DurabilityPolicy, QoSProfile
    maze = generate_paper_maze(SEED)
    sensors = {0: Sensors(maze, 0), 2: Sensors(maze, 2)}
    observations = listener.subscribe(ros_io.full_name('observation'),
                                      ros_io.msg_type_for('observation'),
                                      QoSProfile(depth=500,
                                                 durability=DurabilityPolicy.TRANSIENT_LOCAL))
    status = listener.subscribe('status')
    names = listener.publisher('policy_names')
    launch = start_node('-m cml_maze_ros.ros.launcher', '--timeout', '150', '--knowledge',
                        'explore', '--seed', str(SEED), '--view', 'none', '-p',
                        f'state_dir:={tmp_path / "state"}', '-p', "policy:=''", '-p',
                        'step_period:=0.1', name='launcher')
    listener.wait_for_subscribers(names, timeout=60)
    listener.wait_for(ros_io.full_name('observation'), 1, timeout=60)
    names.publish(ros_io.text_to_msg('k t h'))
    listener.wait_for(ros_io.full_name('observation'), 6, timeout=60)   # a few moves in
    before = len(observations)          # (no spinning while the CLI runs: all taken later)
    got = param(ros_env, 'get', 'maze_sim', 'view_radius')
    assert got.returncode == 0 and 'range [0, 50]' in got.stdout, got
    assert 'settable at run time' in got.stdout
    changed = param(ros_env, 'set', 'maze_sim', 'view_radius', '2')
    assert changed.returncode == 0 and 'view_radius = 2' in changed.stdout, changed
    for bad in ('51', '-1'):
        refused = param(ros_env, 'set', 'maze_sim', 'view_radius', bad)
        assert refused.returncode == 2 and 'refused' in refused.stderr, refused
        assert 'range' in refused.stderr and 'Traceback' not in refused.stderr
    def ended():
        return next((e for e in map(ros_io.msg_to_status, status)
                     if e['state'] in ('complete', 'failed')), None)
    end = listener.spin_until(ended, 90, 'the run to end')
    assert end['state'] == 'complete', launch.output[-3000:]
    listener.spin_until(lambda: ros_io.msg_to_observation(observations[-1])[1]['moves']
                        == end['moves'], 10, 'the reading after the last move')
    readings = [ros_io.msg_to_observation(m)[0] for m in observations]
    radii = [radius_of(obs, sensors) for obs in readings]
    # radius 0 until the change, radius 2 from then on: at once, and to the run's end
    switch = radii.index(2)
    assert radii[:switch] == [0] * switch and radii[switch:] == [2] * (len(radii) - switch)
    assert switch >= before >= 6 and len(radii) - switch >= 5
    assert param(ros_env, 'get', 'maze_sim', 'view_radius').stdout.startswith('view_radius = 2')
