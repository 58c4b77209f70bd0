"""`cml-maze foxglove`: a WebSocket client (the Foxglove protocol) receives a run's topics,
the RunPolicy action's feedback and goal status and the typed status among them (a run
driven by `cml-maze run`), and a client that connects after the run still gets the
latched ones."""
from __future__ import annotations

import json
import re
import signal
import struct
import subprocess
import sys
import time

import pytest

from cml_maze_ros.ros import ros_io
from cml_maze_ros.core.world import generate_paper_maze

pytestmark = pytest.mark.graph

SUBPROTOCOL = 'foxglove.sdk.v1'
SEED = 5
INTERFACE_TOPICS = {'status_msg': 'cml_maze_interfaces/msg/Status',
                    'run_policy/_action/feedback':
                        'cml_maze_interfaces/action/RunPolicy_FeedbackMessage',
                    'run_policy/_action/status': 'action_msgs/msg/GoalStatusArray'}


def _interface(name):
    return f'{ros_io.namespace()}/{name}'


class Client:
    """A minimal Foxglove WebSocket client: subscribe to every channel, decode with the
    advertised ros2msg schemas."""

    def __init__(self, port):
        from websockets.sync.client import connect
        self._connection = connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                   open_timeout=10)
        self.ws = self._connection.__enter__()
        self.channels, self.received = {}, {}

    def pump(self, until, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                frame = self.ws.recv(timeout=0.2)
            except TimeoutError:
                frame = None
            if isinstance(frame, str):
                self._on_text(json.loads(frame))
            elif frame is not None and frame[0] == 1:         # MessageData
                sub_id, _log_time = struct.unpack_from('<IQ', frame, 1)
                channel = self.channels[sub_id]
                self.received.setdefault(channel['topic'], []).append(
                    self._decode(channel, frame[13:]))
            if until(self.received):
                return self.received
        raise TimeoutError(f'timed out; got {sorted(self.received)}')

    def _on_text(self, msg):
        if msg.get('op') == 'advertise':
            subs = []
            for ch in msg['channels']:
                self.channels[ch['id']] = ch
                subs.append({'id': ch['id'], 'channelId': ch['id']})
            self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    @staticmethod
    def _decode(channel, payload):
        from mcap.records import Schema
        from cml_maze_ros.ros.schemas import decoder_factory
        assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
        schema = Schema(id=1, name=channel['schemaName'], encoding='ros2msg',
                        data=channel['schema'].encode())
        return decoder_factory().decoder_for('cdr', schema)(payload)

    def close(self):
        self._connection.__exit__(None, None, None)


def test_foxglove_client_receives_poses_live_and_latched_topics_late(ros_env, tmp_path):
    bridge = subprocess.Popen([sys.executable, '-m', 'cml_maze_ros.cli', 'foxglove', '--port', '0',
                               '--timeout', '120'], env=ros_env.env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    launch = None
    try:
        port = int(re.search(r'ws://127\.0\.0\.1:(\d+)', bridge.stdout.readline()).group(1))
        live = Client(port)
        live.pump(lambda r: len(live.channels) == len(ros_io.load_topics()) + 3, 10)
        advertised = {ch['topic']: ch['schemaName'] for ch in live.channels.values()}
        for name, type_name in INTERFACE_TOPICS.items():     # the interfaces' channels
            assert advertised[_interface(name)] == type_name, name
        # The graph stays up after the run until the live client has its last statuses: a
        # launcher that exits on complete stops the executive while its last samples may
        # still be on their way to the bridge.
        launch = subprocess.Popen(
            [sys.executable, '-m', 'cml_maze_ros.ros.launcher', '--seed', str(SEED), '-p',
             "policy:=''", '--view', 'none', '--output', 'null',
             '--timeout', '90', '-p', 'step_period:=0.02'], env=ros_env.env)
        # the goal goes out once the bridge hears the executive (its status writer matched,
        # and with it the action server's): the feedback topic is volatile, and a goal
        # sent at once could give its first feedback to the client alone
        live.pump(lambda r: any(json.loads(m.data)['state'] == 'started'
                                for m in r.get(ros_io.full_name('status'), [])), 60)
        run = subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'run', 'k', 't', 'h',
                              '--json', '--wait', '60'], env=ros_env.env, capture_output=True,
                             text=True, timeout=120)
        assert run.returncode == 0, run.stderr
        result = json.loads(run.stdout)
        maze = generate_paper_maze(SEED)
        got = live.pump(lambda r: any(json.loads(m.data)['state'] == 'complete'
                                      for m in r.get(ros_io.full_name('status'), []))
                        and any(m.state == 'complete'
                                for m in r.get(_interface('status_msg'), [])), 90)
        poses = got[ros_io.full_name('pose_stamped')]
        cells = [ros_io.msg_to_pose_cell(p, maze.rows) for p in poses]
        # maze_sim publishes pose_stamped once the bridge's reader has matched its writer
        # (WatchedPublisher), and the executive's first move waits for the launcher's status
        # reader only: the live stream may begin a few moves in. What it shows is the walk
        # itself, cell by cell, to the run's end at home.
        assert cells[-1] == maze.objects['h'] and len(cells) > 10
        assert all(maze.is_free(*c) for c in cells)
        assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) <= 1 for a, b in zip(cells, cells[1:]))
        # the goal's feedback, decoded with the advertised schema, and the typed status
        feedback = [m.feedback for m in got[_interface('run_policy/_action/feedback')]]
        moves = [f.moves for f in feedback]
        assert len(feedback) > 3 and moves == sorted(moves) and moves[-1] <= result['moves']
        assert {f.goal for f in feedback} == {'k', 't', 'h'}
        typed = got[_interface('status_msg')]
        assert typed[-1].state == 'complete' and typed[-1].moves == result['moves']
        live.close()
        launch.send_signal(signal.SIGINT)
        assert launch.wait(timeout=30) == 0
        # a client that connects after the run gets the latched map, markers and the goal's
        # last status (succeeded) at once
        late = Client(port)
        got = late.pump(lambda r: ros_io.full_name('occupancy') in r
                        and ros_io.full_name('markers') in r
                        and _interface('run_policy/_action/status') in r, 15)
        grid = got[ros_io.full_name('occupancy')][-1]
        assert (grid.info.width, grid.info.height) == (maze.cols, maze.rows)
        goals = got[_interface('run_policy/_action/status')][-1].status_list
        assert [g.status for g in goals] == [4]                  # SUCCEEDED
        late.close()
    finally:
        for proc in (launch, bridge):
            if proc is not None and proc.poll() is None:
                proc.send_signal(2)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()


def test_shipped_foxglove_layout_is_the_generated_one():
    from cml_maze_ros.ros.foxglove_bridge import foxglove_layout
    from cml_maze_ros.ros.topics import find_share_file
    shipped = find_share_file('config/foxglove_layout.json').read_text().strip()
    assert json.loads(shipped) == json.loads(foxglove_layout())
    for topic in ('occupancy', 'path', 'planned_path', 'markers', 'pose_stamped', 'status'):
        assert ros_io.full_name(topic) in shipped
