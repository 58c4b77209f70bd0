"""knowledge:=explore in the node graph (real processes, rclpy + Fast DDS): maze_sim gives
the agent only sensor readings, the executive explores and publishes each discovery,
object_planner learns C_O from them and keeps it across a kill -9."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from cml_maze_ros.ros import ros_io
from cml_maze_ros.core.explore import explore_policies
from cml_maze_ros.core.hierarchy import AgentConfig, build_symbols
from cml_maze_ros.core.world import generate_paper_maze

from test_node_graph import NODES, node_pids

pytestmark = pytest.mark.graph

SEED, RADIUS = 3, 2          # the paper-class 10x20 maze of seed 3, view radius 2


class ExploreRun:
    """A launcher with --knowledge explore and an rclpy listener on status and discoveries."""

    def __init__(self, start_node, listener, tmp_path, *params, seed=SEED, radius=RADIUS):
        self.state = tmp_path / 'state'
        args = ['--timeout', '150', '--respawn-delay', '0.2',
                '--knowledge', 'explore', '--view-radius', str(radius), '--seed', str(seed),
                '--view', 'plain', '-p', f'state_dir:={self.state}', '-p', "policy:=''"]
        for p in params:
            args += ['-p', p]
        self.listener = listener
        self.status = listener.subscribe('status')
        self.discoveries = listener.subscribe('discoveries')
        self.maps = listener.subscribe('map')
        self.markers = listener.subscribe('markers')
        self.names = listener.publisher('policy_names')
        self.proc = start_node('-m cml_maze_ros.ros.launcher', *args, name='launcher')
        self.wait_state('started', timeout=30)
        listener.spin_until(lambda: self.maps, 30, "the executive's first map (an observation)")

    def events(self):
        return [ros_io.msg_to_status(m) for m in self.status]

    def wait_state(self, state, timeout=60.0, after=0):
        def found():
            return next((e for e in self.events()[after:] if e['state'] == state), None)
        return self.listener.spin_until(found, timeout, f'status {state!r}; got '
                                        f'{[e["state"] for e in self.events()][-10:]}')

    def policy(self, text, timeout=90.0):
        """Publish a policy and wait for its end (complete or failed)."""
        after = len(self.events())
        self.listener.wait_for_subscribers(self.names)
        self.names.publish(ros_io.text_to_msg(text))
        return self.listener.spin_until(
            lambda: next((e for e in self.events()[after:]
                          if e['state'] in ('complete', 'failed')), None), timeout, 'complete/failed')

    def learned(self):
        """The discoveries received, decoded, one per seq."""
        return {e['seq']: e for e in map(ros_io.msg_to_discovery, self.discoveries)}

    def planner_state(self):
        path = self.state / 'object_planner.json'
        return json.loads(path.read_text()) if path.exists() else {}


def test_explore_run_completes_like_in_process_then_a_second_policy_explores_nothing(
        start_node, listener, tmp_path, ros_env):
    agent, expected = explore_policies(generate_paper_maze(SEED), ['k t h', 't k h'], RADIUS,
                                       AgentConfig())
    assert all(r.success for r in expected)
    run = ExploreRun(start_node, listener, tmp_path)
    first = run.policy('k t h')
    assert first['state'] == 'complete', first
    assert first['goals_completed'] == ['k', 't', 'h']
    assert [e['goal'] for e in run.events() if e['state'] == 'goal_reached'] == ['k', 't', 'h']
    # the same moves as cml-maze solve --knowledge explore on the same maze
    assert (first['policy_moves'], first['explore_moves']) == (expected[0].moves,
                                                               expected[0].explore_moves)
    after_first = first['learned_nodes']
    # each discovery once, in order, the learned graph growing: C_O as the agent learned it
    run.listener.spin_until(lambda: len(run.learned()) >= after_first, 10, 'the discoveries')
    learned = run.learned()
    assert sorted(learned) == list(range(1, len(learned) + 1))
    sizes = [(learned[s]['nodes'], learned[s]['edges']) for s in sorted(learned)]
    assert sizes == sorted(sizes) and sizes[0] == (1, 0) and learned[1]['name'] == 'h'
    assert any(e['kind'] == 'edge' for e in learned.values())

    second = run.policy('t k h')
    assert second['state'] == 'complete', second
    assert second['explore_moves'] == 0                   # planned on the learned maps
    assert second['policy_moves'] == expected[1].moves
    assert second['learned_nodes'] == len(agent.learned.names)
    # markers draw the learned C_O: every node the agent learned, by name
    labels = set().union(*(ros_io.msg_to_marker_labels(m) for m in run.markers))
    assert set(agent.learned.names) <= labels

    # object_planner learned the same C_O and saved it
    saved = run.listener.spin_until(
        lambda: (s := run.planner_state()) and len(s['learned']['nodes']) == len(agent.learned.names)
        and len(s['events']) == len(run.learned()) and s,
        10, "object_planner's saved C_O")
    assert list(saved['learned']['nodes']) == agent.learned.names
    assert saved['learned']['weights'] == agent.learned.weights

    # object_planner plans on the C_O it learned: object_query (t from h) -> a learned
    # neighbour of h on the way
    subgoals = run.listener.subscribe('subgoal')
    query = run.listener.publisher('object_query')
    names = agent.learned.names
    symbols = build_symbols(names, AgentConfig())
    run.listener.wait_for_subscribers(query)
    query.publish(ros_io.object_query_to_msg(symbols[names.index('t')], symbols[names.index('h')],
                                             1000, seq=1))
    answer = ros_io.int8_msg_to_hv(run.listener.wait_for('subgoal', 1, timeout=10)[0], 1000,
                                   name='subgoal')
    nxt = names[int(np.argmax(symbols.astype(float) @ answer))]
    assert {'h', nxt} in [set(e) for e in agent.learned.edges], (nxt, agent.learned.edges)
    assert ros_io.msg_seq(subgoals[0]) == 1

    # cml-maze echo discoveries: the latched history, one line per discovery
    out = subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'echo', 'discoveries',
                          '--count', '3', '--timeout', '20'], env=ros_env.env, text=True,
                         capture_output=True, timeout=40).stdout
    lines = out.splitlines()
    assert len(lines) == 3, out
    assert lines[0].startswith('discoveries: discovery 1: node h at ') and 'learned C_O 1 nodes' in lines[0]


def test_sigkill_each_node_in_turn_mid_exploration_completes_and_keeps_what_was_learned(
        start_node, listener, tmp_path):
    """Each of the four nodes SIGKILLed once, one after the other, while exploring: the run
    completes, no goal is reached twice and nothing learned is lost."""
    run = ExploreRun(start_node, listener, tmp_path, 'step_period:=0.03')
    after = len(run.events())
    # policy_names is volatile: published before the executive's reader has matched our
    # writer it is lost (the executive's first map reaching us says nothing of that pair)
    run.listener.wait_for_subscribers(run.names)
    run.names.publish(ros_io.text_to_msg('k t h'))
    run.wait_state('policy_accepted', timeout=30, after=after)
    domain, learned = int(os.environ['ROS_DOMAIN_ID']), 4
    for victim in NODES:
        run.listener.spin_until(lambda: len(run.learned()) >= learned, 60,
                                f'{learned} discoveries')
        before = run.planner_state()
        if victim == NODES[0]:
            first = before
            assert len(first.get('learned', {}).get('nodes', {})) >= 2
        pids = node_pids(domain, victim)
        assert pids, f'{victim} is not running'
        for pid in pids:
            os.kill(pid, signal.SIGKILL)
        run.proc.wait_for_output(rf'{victim} respawned', timeout=30)
        learned = len(run.learned()) + 1
    done = run.listener.spin_until(
        lambda: next((e for e in run.events()[after:] if e['state'] in ('complete', 'failed')), None),
        120, 'complete/failed')
    assert done['state'] == 'complete', done
    assert done['goals_completed'] == ['k', 't', 'h']
    goals = [e['goal'] for e in run.events() if e['state'] == 'goal_reached']
    assert goals == ['k', 't', 'h']                       # none reached twice
    # nothing learned is lost: the respawned nodes' C_O holds every node from before
    # (the executive's own log: every discovery once, in order)
    log = [json.loads(line) for line in (run.state / 'executive_discoveries.jsonl').read_text().splitlines()]
    assert [e['seq'] for e in log] == list(range(1, len(log) + 1))
    assert log[-1]['nodes'] == done['learned_nodes']
    final = run.listener.spin_until(
        lambda: (s := run.planner_state()) and len(s['events']) == len(log) and s,
        20, "object_planner's C_O to catch up")
    assert set(first['learned']['nodes']) <= set(final['learned']['nodes'])
    assert len(final['learned']['nodes']) == done['learned_nodes']
    assert final['events'] == log


def test_launch_refuses_a_bad_knowledge_or_view_radius_in_one_line(ros_env):
    cmd = [sys.executable, '-m', 'cml_maze_ros.cli', 'launch']
    for args, says in ((['--knowledge', 'guess'], "unknown knowledge 'guess'"),
                       (['--knowledge', 'explore', '--view-radius', '-1'], 'view radius must be'),
                       (['--view-radius', '2'], '--view-radius is for --knowledge explore'),
                       (['-p', 'knowledge:=guess'], "unknown knowledge 'guess'"),
                       (['-p', 'view_radius:=-2'], 'view radius must be')):
        run = subprocess.run(cmd + args, env=ros_env.env, capture_output=True, text=True, timeout=30)
        assert run.returncode == 2 and says in run.stderr, (args, run.stderr)
        assert run.stderr.count('\n') == 1 and 'starting' not in run.stderr
