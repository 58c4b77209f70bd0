"""Recording a run into MCAP with `cml-maze record`, reading it back with mcap_ros2, and
playing it back to an rclpy listener with `cml-maze play`."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cml_maze_ros.ros import ros_io
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import generate_paper_maze

pytestmark = [pytest.mark.graph, pytest.mark.flaky(reruns=2, reruns_delay=1)]

CLI = [sys.executable, '-m', 'cml_maze_ros.cli']
SEED = 4


def _read(path):
    """{topic: [decoded messages]} (mcap_ros2.reader) and {topic: (schema name, schema
    encoding, message encoding)} of every channel."""
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    schemas = {ch.topic: (summary.schemas[ch.schema_id].name,
                          summary.schemas[ch.schema_id].encoding, ch.message_encoding)
               for ch in summary.channels.values()}
    messages = {}
    for m in read_ros2_messages(str(path)):
        messages.setdefault(m.channel.topic, []).append(m.ros_msg)
    return messages, schemas


@pytest.fixture
def recording(tmp_path_factory):
    """A recorded run of the paper maze of SEED (its own DDS domain); one per test, so
    that a rerun of a failed test records afresh."""
    from conftest import next_domain_id       # noqa: E402  (the graph tests' conftest)
    import os
    out = tmp_path_factory.mktemp('rec') / 'run.mcap'
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    run = subprocess.run(CLI + ['record', '--out', str(out), '--seed', str(SEED),
                                '--policy', 'k t h', '--view', 'none', '--timeout', '90'],
                         env=env, capture_output=True, text=True, timeout=150)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return out, env, run


def test_recorded_run_has_every_topic_with_its_schema_and_the_whole_run(recording):
    out, _env, run = recording
    assert '[record]' in run.stderr and 'messages on' in run.stderr
    messages, schemas = _read(out)
    table = ros_io.load_topics()
    for spec in table:                          # every topic, with its ROS 2 schema
        topic = ros_io.full_name(spec.name)
        assert schemas[topic] == (spec.type, 'ros2msg', 'cdr'), topic
    status = [json.loads(m.data) for m in messages[ros_io.full_name('status')]]
    assert status[-1]['state'] == 'complete'
    moves = status[-1]['moves']
    maze = generate_paper_maze(SEED)
    expected = Agent(maze, AgentConfig()).run('k t h')
    assert moves == expected.moves
    moved = [json.loads(m.data) for m in messages[ros_io.full_name('move')]]
    assert len({(m['session'], m['seq']) for m in moved}) == moves     # each move recorded
    # occupancy is the maze (walls 100, free 0), in the map frame
    grid = messages[ros_io.full_name('occupancy')][-1]
    assert grid.header.frame_id == 'map' and (grid.info.width, grid.info.height) == (20, 10)
    occupied = (np.array(grid.data, dtype=np.int16).reshape(10, 20) == 100)[::-1]
    assert (occupied == maze.walls).all()
    # the last path: one pose per cell, start included, ending where the robot stopped
    path = messages[ros_io.full_name('path')][-1]
    assert len(path.poses) == moves + 1
    cells = [ros_io.xy_to_cell(p.pose.position.x, p.pose.position.y, maze.rows)
             for p in path.poses]
    assert cells[0] == maze.objects['h'] and cells == [tuple(c) for c in expected.path]
    assert cells[-1] == (status[-1]['row'], status[-1]['col'])
    last = messages[ros_io.full_name('pose_stamped')][-1]
    assert ros_io.msg_to_pose_cell(last, maze.rows) == cells[-1]
    assert last.header.stamp.sec > 0
    # markers name every object; goal and subgoal were highlighted along the way
    arrays = messages[ros_io.full_name('markers')]
    labels = set().union(*(ros_io.msg_to_marker_labels(a) for a in arrays))
    assert set(maze.object_names) <= labels
    spaces = set().union(*(ros_io.marker_namespaces(a) for a in arrays))
    assert {'goal', 'subgoal', 'objects', 'doors'} <= spaces
    # the planner's imagined legs start where the robot stood
    planned = messages[ros_io.full_name('planned_path')]
    assert planned and all(p.poses for p in planned)


def test_play_republishes_the_recording_and_summary_reports_it(recording):
    out, env, _run = recording
    summary = subprocess.run(CLI + ['play', str(out), '--summary', '--json'], env=env,
                             capture_output=True, text=True, timeout=60)
    assert summary.returncode == 0, summary.stderr
    info = json.loads(summary.stdout)
    assert info['last_status']['state'] == 'complete'
    png = out.parent / 'run.png'
    drawn = subprocess.run(CLI + ['play', str(out), '--draw', str(png)], env=env,
                           capture_output=True, text=True, timeout=60)
    assert drawn.returncode == 0 and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', drawn.stderr
    # every move is there (a move re-sent after a lost answer is there twice)
    assert info['topics'][ros_io.full_name('move')]['count'] >= info['last_status']['moves']
    from conftest import Listener
    listener = Listener(int(env['ROS_DOMAIN_ID']), name='play_listener')
    try:
        status = listener.subscribe('status')
        from rclpy.qos import DurabilityPolicy, QoSProfile
        deep = QoSProfile(depth=200, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        poses = listener.subscribe(ros_io.full_name('pose_stamped'),
                                   ros_io.msg_type_for('pose_stamped'), deep)
        player = subprocess.Popen(CLI + ['play', str(out), '--rate', '4', '--delay', '2',
                                         '--topics', 'status', 'pose_stamped'],
                                  env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True)
        try:
            listener.spin_until(
                lambda: any(json.loads(m.data)['state'] == 'complete' for m in status), 60,
                'the played status to complete')
            assert player.wait(timeout=60) == 0
        finally:
            if player.poll() is None:
                player.kill()
        listener.spin(0.5)
        assert len(poses) == info['topics'][ros_io.full_name('pose_stamped')]['count']
    finally:
        listener.close()


@pytest.mark.parametrize('args, says', [
    (['play', 'no/such.mcap'], 'does not exist'),
    (['play', __file__], 'not a readable MCAP file'),
    (['play', __file__, '--rate', '0'], '--rate must be a positive number'),
    (['record', '--out', 'no/such/dir/run.mcap'], 'no directory'),
])
def test_bad_record_and_play_input_is_one_line_exit_2(args, says):
    run = subprocess.run(CLI + args, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and says in run.stderr, run.stderr
    assert 'Traceback' not in run.stderr and run.stderr.count('\n') == 1
