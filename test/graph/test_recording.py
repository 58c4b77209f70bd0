"""Recording a run into MCAP with `cml-maze record`, reading it back with mcap_ros2, and
playing it back to an rclpy listener with `cml-maze play`: a run of the policy parameter,
and a run driven through the RunPolicy action by `cml-maze run`, whose feedback, goal
status and typed status are in the file with the interface package's schemas."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cml_maze_ros.ros import ros_io
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import generate_paper_maze

pytestmark = [pytest.mark.graph]

CLI = [sys.executable, '-m', 'cml_maze_ros.cli']
SEED = 4
INTERFACE_TOPICS = (('status_msg', 'cml_maze_interfaces/msg/Status'),
                    ('run_policy/_action/feedback',
                     'cml_maze_interfaces/action/RunPolicy_FeedbackMessage'),
                    ('run_policy/_action/status', 'action_msgs/msg/GoalStatusArray'))


def _read(path):
    """{topic: [decoded messages]} (mcap_ros2, with schemas.decoder_factory for the action's
    feedback) and {topic: (schema name, schema encoding, message encoding)} of every channel."""
    from mcap.reader import make_reader
    from cml_maze_ros.ros.schemas import decoder_factory
    messages = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[decoder_factory()])
        summary = reader.get_summary()
        for _schema, channel, _message, msg in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append(msg)
    schemas = {ch.topic: (summary.schemas[ch.schema_id].name,
                          summary.schemas[ch.schema_id].encoding, ch.message_encoding)
               for ch in summary.channels.values()}
    return messages, schemas


def _env():
    from conftest import next_domain_id       # noqa: E402  (the graph tests' conftest)
    import os
    return dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """A recorded run of the paper maze of SEED, the policy given at launch (its own DDS
    domain)."""
    out, env = tmp_path_factory.mktemp('rec') / 'run.mcap', _env()
    run = subprocess.run(CLI + ['record', '--out', str(out), '--seed', str(SEED),
                                '--policy', 'k t h', '--view', 'none', '--timeout', '90'],
                         env=env, capture_output=True, text=True, timeout=150)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return out, env, run


@pytest.fixture(scope='module')
def action_recording(tmp_path_factory):
    """A recorded run of the same maze with no policy at launch, driven by `cml-maze run
    k t h` (the RunPolicy action): (file, environment, the client's JSON result)."""
    out, env = tmp_path_factory.mktemp('rec_action') / 'run.mcap', _env()
    record = subprocess.Popen(CLI + ['record', '--out', str(out), '--seed', str(SEED), '-p',
                                     "policy:=''", '-p', 'step_period:=0.02', '--view', 'none',
                                     '--timeout', '90'], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    try:
        # The goal goes out once the graph is up (lifecycle: every node active), when the
        # recorder's readers have long matched the action server's writers: the feedback
        # topic is volatile, and a goal sent at once could give its first feedback to the
        # client alone.
        seen = []
        for line in record.stdout:
            seen.append(line)
            if line.startswith('[launcher] lifecycle:') and line.rstrip().endswith('active'):
                break
        client = subprocess.run(CLI + ['run', 'k', 't', 'h', '--json', '--wait', '60'],
                                env=env, capture_output=True, text=True, timeout=120)
        output, _ = record.communicate(timeout=60)     # its complete status ends the record
        output = ''.join(seen) + output
    finally:
        if record.poll() is None:
            record.kill()
            record.wait()
    assert client.returncode == 0, client.stderr + output[-3000:]
    assert record.returncode == 0, output[-3000:]
    return out, env, json.loads(client.stdout)


def _interface(name):
    return f'{ros_io.namespace()}/{name}'


def test_recorded_run_has_every_topic_with_its_schema_and_the_whole_run(recording):
    out, _env, run = recording
    assert '[record]' in run.stderr and 'messages on' in run.stderr
    messages, schemas = _read(out)
    table = ros_io.load_topics()
    for spec in table:                          # every topic, with its ROS 2 schema
        topic = ros_io.full_name(spec.name)
        assert schemas[topic] == (spec.type, 'ros2msg', 'cdr'), topic
    for name, type_name in INTERFACE_TOPICS:   # and the interfaces', with theirs
        assert schemas[_interface(name)] == (type_name, 'ros2msg', 'cdr'), name
    status = [json.loads(m.data) for m in messages[ros_io.full_name('status')]]
    assert status[-1]['state'] == 'complete'
    typed = messages[_interface('status_msg')]    # the typed twin of every status
    assert [(s.seq, s.state, s.moves) for s in typed] == \
        [(j['seq'], j['state'], j.get('moves', 0)) for j in status]
    assert _interface('run_policy/_action/feedback') not in messages   # no goal was sent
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


def test_a_run_driven_by_the_action_records_its_feedback_and_goal_status(action_recording):
    out, _env, result = action_recording
    maze = generate_paper_maze(SEED)
    expected = Agent(maze, AgentConfig()).run('k t h')
    assert result['outcome'] == 'succeeded' and result['moves'] == expected.moves
    messages, schemas = _read(out)
    for name, type_name in INTERFACE_TOPICS:
        assert schemas[_interface(name)] == (type_name, 'ros2msg', 'cdr'), name
    # the feedback of the one goal: its moves as they grew, every subgoal (the result, not
    # a feedback, carries the last moves)
    feedback = messages[_interface('run_policy/_action/feedback')]
    goal_ids = {bytes(m.goal_id.uuid) for m in feedback}
    assert len(goal_ids) == 1
    fb = [m.feedback for m in feedback]
    moves = [f.moves for f in fb]
    assert moves == sorted(moves) and 0 < moves[-1] <= expected.moves and len(fb) > 3
    assert [f.subgoal for f in fb if f.state == 'subgoal'] == list(expected.object_path[1:])
    assert fb[-1].goal == 'h' and fb[-1].goals_total == 3
    assert {f.pose.header.frame_id for f in fb} == {'map'}
    assert all(ros_io.msg_to_pose_cell(f.pose, maze.rows) == (f.row, f.col) for f in fb)
    # the goal's status as the action server published it: executing, then succeeded
    arrays = messages[_interface('run_policy/_action/status')]
    states = [s.status for a in arrays for s in a.status_list if bytes(s.goal_info.goal_id.uuid)
              in goal_ids]
    assert states[-1] == 4 and 2 in states                   # SUCCEEDED after EXECUTING
    typed = messages[_interface('status_msg')]
    accepted = [json.loads(s.json) for s in typed if s.state == 'policy_accepted']
    assert [a['source'] for a in accepted] == ['run_policy']
    assert typed[-1].state == 'complete' and typed[-1].moves == expected.moves
    # and it plays back: feedback, goal status and typed status, to a plain subscriber
    from conftest import Listener
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from cml_maze_interfaces.action import RunPolicy
    from cml_maze_interfaces.msg import Status
    from action_msgs.msg import GoalStatusArray
    listener = Listener(int(_env['ROS_DOMAIN_ID']), name='play_action_listener')
    latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    try:
        got_fb = listener.subscribe(_interface('run_policy/_action/feedback'),
                                    RunPolicy.Impl.FeedbackMessage, QoSProfile(depth=100))
        got_arrays = listener.subscribe(_interface('run_policy/_action/status'),
                                        GoalStatusArray, latched)
        got_typed = listener.subscribe(_interface('status_msg'), Status, latched)
        played = subprocess.run(CLI + ['play', str(out), '--rate', '4', '--delay', '20',
                                       '--topics', 'run_policy/_action/feedback',
                                       'run_policy/_action/status', 'status_msg'],
                                env=_env, capture_output=True, text=True, timeout=90)
        assert played.returncode == 0, played.stderr
        listener.spin_until(lambda: len(got_typed) == len(typed), 10, 'the played statuses')
        listener.spin(0.3)
        assert [m.feedback.moves for m in got_fb] == moves
        assert [(s.seq, s.state) for s in got_typed] == [(s.seq, s.state) for s in typed]
        assert got_arrays[-1].status_list[-1].status == 4
    finally:
        listener.close()
    summary = subprocess.run(CLI + ['play', str(out), '--summary', '--json'], env=_env,
                             capture_output=True, text=True, timeout=60)
    assert summary.returncode == 0, summary.stderr
    info = json.loads(summary.stdout)
    assert info['last_status']['state'] == 'complete'      # status, not the goal status
    assert info['topics'][_interface('run_policy/_action/feedback')]['count'] == len(fb)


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
