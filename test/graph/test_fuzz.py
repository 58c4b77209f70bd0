"""Hostile input on a running graph: random and malformed messages on every topic of
topics.yaml, from publishers of both durabilities (a volatile publisher of a latched topic
never reaches its readers, and raises their incompatible-QoS event), then a valid policy.
No node may print a traceback or be respawned, and the policy must make the in-process
moves. With authentication, forged (well-formed, unsigned) messages join them, and a run
in progress during the fuzz must make exactly the in-process moves."""
from __future__ import annotations

import json
import os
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
FUZZ_SEED = int(os.environ.get('CML_FUZZ_SEED', SEED))    # another fuzz: CML_FUZZ_SEED=N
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


def launch(ros_env, tmp_path, *extra, exit_on_complete=True):
    logs = tmp_path / 'logs'
    cmd = [sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--seed', str(SEED),
           '--view', 'plain', '--timeout', '120', '--log-dir', str(logs),
           '-p', f'state_dir:={tmp_path / "state"}', *extra]
    if exit_on_complete:
        cmd.append('--exit-on-complete')
    # its output to a file: a pipe nobody reads while the fuzz makes it print (a status
    # line per rejected input) fills, and the launcher would block writing to it
    out = open(tmp_path / 'launcher.log', 'w')
    proc = subprocess.Popen(cmd, env=ros_env.env, stdout=out, stderr=subprocess.STDOUT)
    proc.out_path = tmp_path / 'launcher.log'
    return proc, logs


def finish(proc, logs, timeout=60):
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(2)
        proc.wait(timeout=30)
    nodes = {p.name: p.read_text(errors='replace') for p in logs.glob('*.log')}
    return proc.returncode, proc.out_path.read_text(errors='replace'), nodes


def walked(results) -> list:
    """The cells of maze_sim's move_results, one per move (a re-sent move is answered
    again with the same move count)."""
    by_move = {}
    for msg in results:
        result = json.loads(msg.data)
        by_move.setdefault(result['moves'], (result['row'], result['col']))
    return [by_move[k] for k in sorted(by_move)]


def _spin_quietly(listener, predicate, timeout):
    try:
        listener.spin_until(predicate, timeout)
    except TimeoutError:
        pass                                   # the assertion after says what is missing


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
        sent = fuzz(listener, np.random.default_rng(FUZZ_SEED), FUZZ_SECONDS,
                    lambda spec, rng: malformed(spec, rng))
        assert sent > 300
        listener.spin(1.0)
        del results[:], statuses[:]
        policy.publish(ros_io.text_to_msg('k t h'))
        listener.spin_until(lambda: any(json.loads(m.data).get('state') in ('complete', 'failed')
                                        for m in statuses), 60, 'the run to end')
        # the status and the last move_results come from two nodes: wait for those too
        _spin_quietly(listener, lambda: len(walked(results)) >= len(expected.path) - 1, 10)
    finally:
        rc, out, nodes = finish(proc, logs)
    assert_no_traceback_no_respawn(out, nodes)
    ends = [json.loads(m.data) for m in statuses]
    assert ends[-1]['state'] == 'complete', out[-3000:]
    assert rc == 0, out[-3000:]
    assert walked(results) == expected.path[1:]
    assert 'dropped' in nodes['executive.log']


def _captured_replays(listener, topics):
    """What the graph publishes on ``topics``, as it went over the wire (tags and all),
    for the fuzzer to replay."""
    box = []
    for topic in topics:
        listener.node.create_subscription(ros_io.msg_type_for(topic), ros_io.full_name(topic),
                                          lambda msg, t=topic: box.append((t, msg)),
                                          ros_io.qos_for(topic))
    return box


def _verified_box(listener, verifier, topic):
    """A subscription to ``topic`` that keeps, as they arrive, only the messages with a
    valid, fresh tag (the graph's own), untagged."""
    from cml_maze_ros.ros import auth
    box = []

    def take(msg):
        try:
            box.append(verifier.check(ros_io.full_name(topic), msg, False))
        except auth.AuthError:
            pass
    qos = ros_io.qos_for(topic)
    qos.depth = 1000            # the fuzzer's own messages share the reader's history
    listener.node.create_subscription(ros_io.msg_type_for(topic), ros_io.full_name(topic),
                                      take, qos)
    return box


def test_with_auth_forged_and_replayed_messages_leave_a_run_as_in_process(
        ros_env, tmp_path, listener):
    from cml_maze_ros.ros import auth
    from fuzz_messages import forged
    key_file = auth.make_key_file(tmp_path / 'graph.key')
    key = auth.load_key(key_file)
    maze = generate_paper_maze(SEED)
    agent = Agent(maze)
    first, second = agent.run('k t h'), None
    second = agent.run('t k h', start=first.path[-1])
    proc, logs = launch(ros_env, tmp_path, '--auth', key_file, '--policy', 'k t h',
                        '-p', 'step_period:=0.08', exit_on_complete=False)
    grid = ros_io.topic_spec('grid_target') and __import__(
        'cml_maze_ros.core.grid', fromlist=['shared_grid']).shared_grid(maze.rows, maze.cols)
    try:
        statuses = listener.subscribe('status')
        results = _verified_box(listener, auth.Verifier(key), 'move_result')
        layouts = listener.subscribe('layout')
        replays = _captured_replays(listener, ['move', 'grid_target', 'subgoal', 'object_query',
                                               'policy_names', 'touch', 'pose'])
        listener.wait_for('layout', timeout=60)
        layout = json.loads(auth.strip(layouts[-1]).data)
        world = {'grid': grid, 'doors': list(maze.doors), 'layout': layout,
                 'symbols': __import__('cml_maze_ros.core.hierarchy', fromlist=['x']).build_symbols(
                     list(maze.objects), __import__('cml_maze_ros.core.hierarchy',
                                                    fromlist=['x']).AgentConfig()),
                 'cells': [(r, c) for r in range(maze.rows) for c in range(maze.cols)
                           if maze.is_free(r, c)]}
        listener.spin_until(lambda: any('policy_accepted' in m.data for m in statuses), 60,
                            'the run to start')

        def hostile(spec, rng):
            pick = rng.random()
            if pick < 0.4:
                return malformed(spec, rng)
            if pick < 0.8 or not replays:
                return forged(spec, rng, world) or malformed(spec, rng)
            topic, msg = replays[int(rng.integers(0, len(replays)))]
            return msg if topic == spec.name else malformed(spec, rng)
        sent = fuzz(listener, np.random.default_rng(FUZZ_SEED + 1), FUZZ_SECONDS, hostile)
        assert sent > 300
        listener.spin_until(lambda: len(walked(results)) >= len(first.path) - 1, 60,
                            'the first run to end')
        assert walked(results) == first.path[1:]
        # a second policy, signed: it starts where the first ended
        auth.attach(listener.node, key)
        policy = ros_io.make_publisher(listener.node, 'policy_names')
        listener.wait_for_subscribers(policy)
        del results[:]
        policy.publish(ros_io.text_to_msg('t k h'))
        listener.spin_until(lambda: len(walked(results)) >= len(second.path) - 1, 60,
                            'the second run to end')
        listener.spin(0.5)                               # nothing more comes
        assert walked(results) == second.path[1:]
    finally:
        proc.send_signal(2)
        rc, out, nodes = finish(proc, logs)
    assert_no_traceback_no_respawn(out, nodes)
    assert 'AuthError: unsigned' in nodes['executive.log']
    last = json.loads(auth.strip(statuses[-1]).data)
    assert sum(last['dropped'].values()) > 50, last        # counted on status
