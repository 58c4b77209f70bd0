"""Hostile input on a running graph: random and malformed messages on every topic of
topics.yaml, from publishers of both durabilities (a volatile publisher of a latched topic
never reaches its readers, and raises their incompatible-QoS event), then a valid policy.
No node may print a traceback or be respawned, and the policy must make the in-process
moves. With authentication, forged (well-formed, unsigned) messages join them, and a run
in progress during the fuzz must make exactly the in-process moves."""
from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from cml_maze_ros.core.hierarchy import Agent
from cml_maze_ros.core.world import generate_paper_maze
from cml_maze_ros.ros import ros_io

from fuzz_messages import malformed

pytestmark = pytest.mark.graph
SEED = 7
FUZZ_SECONDS = 6.0
RATE = 150                     # messages per second, over all topics


def _other_durability(topic):
    from rclpy.qos import DurabilityPolicy
    qos = ros_io.qos_for(topic)
    qos.durability = (DurabilityPolicy.VOLATILE if ros_io.topic_spec(topic).durability ==
                      'transient_local' else DurabilityPolicy.TRANSIENT_LOCAL)
    return qos


def fuzz(listener, rng, seconds, make):
    """``make(spec, rng)`` messages on every topic, from a publisher of each durability,
    for ``seconds``; returns how many were sent."""
    table = ros_io.load_topics()
    pubs = [(spec, pub) for spec in table
            for pub in (listener.publisher(spec.name),
                        listener.publisher(spec.name, qos=_other_durability(spec.name)))]
    listener.spin(1.0)                                   # let them match
    sent, start = 0, time.monotonic()
    while time.monotonic() - start < seconds:
        spec, pub = pubs[int(rng.integers(0, len(pubs)))]
        msg = make(spec, rng)
        if msg is not None:
            pub.publish(msg)
            sent += 1
        if sent % 20 == 0:
            listener.spin(20 / RATE)
    for _spec, pub in pubs:
        listener.node.destroy_publisher(pub)
    return sent


def launch(ros_env, tmp_path, *extra):
    logs = tmp_path / 'logs'
    cmd = [sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--seed', str(SEED),
           '--view', 'plain', '--exit-on-complete', '--timeout', '120', '--log-dir', str(logs),
           '-p', f'state_dir:={tmp_path / "state"}', *extra]
    return subprocess.Popen(cmd, env=ros_env.env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True), logs


def finish(proc, logs, timeout=60):
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(2)
        out, _ = proc.communicate(timeout=30)
    nodes = {p.name: p.read_text(errors='replace') for p in logs.glob('*.log')}
    return proc.returncode, out, nodes


def walked(results) -> list:
    """The cells of maze_sim's move_results, one per move (a re-sent move is answered
    again with the same move count)."""
    by_move = {}
    for msg in results:
        result = json.loads(msg.data)
        by_move.setdefault(result['moves'], (result['row'], result['col']))
    return [by_move[k] for k in sorted(by_move)]


def assert_no_traceback_no_respawn(out, nodes):
    for name, text in {'launcher': out, **nodes}.items():
        assert 'Traceback' not in text, f'{name}:\n{text[-3000:]}'
        assert 'respawn' not in text, f'{name}:\n{text[-3000:]}'


def test_fuzz_every_topic_then_a_valid_policy_makes_the_in_process_moves(
        ros_env, tmp_path, listener):
    maze = generate_paper_maze(SEED)
    expected = Agent(maze).run('k t h')
    proc, logs = launch(ros_env, tmp_path, '-p', "policy:=''")
    try:
        listener.subscribe('layout')
        statuses = listener.subscribe('status')
        results = listener.subscribe('move_result')
        policy = listener.publisher('policy_names')
        listener.wait_for('layout', timeout=60)
        listener.wait_for_subscribers(policy, timeout=30)
        sent = fuzz(listener, np.random.default_rng(SEED), FUZZ_SECONDS,
                    lambda spec, rng: malformed(spec, rng))
        assert sent > 300
        listener.spin(1.0)
        del results[:], statuses[:]
        policy.publish(ros_io.text_to_msg('k t h'))
        listener.spin_until(lambda: any(json.loads(m.data).get('state') in ('complete', 'failed')
                                        for m in statuses), 60, 'the run to end')
    finally:
        rc, out, nodes = finish(proc, logs)
    assert_no_traceback_no_respawn(out, nodes)
    ends = [json.loads(m.data) for m in statuses]
    assert ends[-1]['state'] == 'complete', out[-3000:]
    assert rc == 0, out[-3000:]
    assert walked(results) == expected.path[1:]
    assert 'dropped' in nodes['executive.log']
