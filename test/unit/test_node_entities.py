"""Entities the nodes destroy while they spin: no QoS event may be left for the executor.

grid_planner drops its latched ``pose`` and ``touch`` subscriptions at the first answered
move, the executive its ``pose`` subscription once move_results arrive. A subscription
with rclpy's default event handlers (incompatible QoS, incompatible type) whose event is
queued when it is destroyed (a volatile publisher of the latched topic appears: any
``ros2 topic pub`` or fuzzer) made the events executor call ``take_data`` on a destroyed
handle: ``InvalidHandle: cannot use Destroyable because destruction was requested`` out of
``spin_once``, and the node died. Each case runs in its own process (rclpy's default
context, the node's own code path) on its own domain.
"""
from __future__ import annotations

import os
import random
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

_PRELUDE = '''
import json, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from cml_maze_ros.ros import ros_io

rclpy.init(args=sys.argv)
fuzzer = rclpy.create_node('fuzzer')
pubs = []

def volatile_publishers(*topics):
    """A volatile publisher on each latched topic: the reader's incompatible-QoS event."""
    for topic in topics:
        pubs.append(fuzzer.create_publisher(
            ros_io.msg_type_for(topic), ros_io.full_name(topic),
            QoSProfile(depth=1, durability=DurabilityPolicy.VOLATILE)))
    time.sleep(1.0)      # inside a callback: the events are queued, not yet run

def run(node, drop):
    executor = ros_io.make_executor('events')
    executor.add_node(node)
    def once():
        timer.cancel()
        drop()
        done.append(True)
    done = []
    timer = node.create_timer(0.2, once)
    deadline = time.monotonic() + 4.0
    while time.monotonic() < deadline and not (done and time.monotonic() > start + 2.5):
        executor.spin_once(timeout_sec=0.1)
    assert done
    executor.shutdown()
    node.destroy_node()
    print('spun on')

start = time.monotonic()
'''

_GRID_PLANNER = '''
from cml_maze_ros.ros.nodes.grid_planner import GridPlanner
node = GridPlanner()

def drop():
    volatile_publishers('pose', 'touch')
    node.pending = (1, 0, None)          # one move out; its answer drops pose and touch
    node.on_result(ros_io.json_to_msg({'seq': 1, 'row': 1, 'col': 1, 'touch': [1, 0, 0, 1],
                                       'accepted': False, 'error': None,
                                       'session': node.session}, 'move_result'))
    assert node.pose_sub is None and node.touch_sub is None

run(node, drop)
'''

_EXECUTIVE = '''
from cml_maze_ros.ros.nodes.executive import ExecutiveNode
node = ExecutiveNode()

def drop():
    volatile_publishers('pose')
    node._watch_pose(False)              # the move_results carry the pose from here on
    assert node.pose_sub is None

run(node, drop)
'''


def _run(body: str):
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(101 + random.randrange(100))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [p for p in env.get('PYTHONPATH', '')
                                                      .split(os.pathsep) if p])
    script = textwrap.dedent(_PRELUDE) + textwrap.dedent(body)
    return subprocess.run([sys.executable, '-c', script], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize('body', [_GRID_PLANNER, _EXECUTIVE], ids=['grid_planner', 'executive'])
def test_a_subscription_dropped_with_a_qos_event_queued_leaves_the_node_spinning(body):
    out = _run(body)
    assert 'InvalidHandle' not in out.stderr, out.stderr[-2000:]
    assert out.returncode == 0 and 'spun on' in out.stdout, out.stderr[-2000:]


def test_droppable_subscriptions_have_no_event_handlers():
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=101 + random.randrange(100))
    try:
        node = rclpy.create_node('entities', context=context)
        from cml_maze_ros.ros import ros_io
        plain = ros_io.make_subscription(node, 'pose', lambda m: None)
        drop = ros_io.make_droppable_subscription(node, 'pose', lambda m: None)
        assert len(plain.event_handlers) >= 1       # rclpy's default incompatible-QoS warning
        assert drop.event_handlers == []
        assert node.destroy_subscription(drop)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
