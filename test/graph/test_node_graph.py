"""End-to-end tests of the node graph: the launcher starts the four nodes as real
processes (rclpy + Fast DDS); the test listens on /cml_maze/status with rclpy."""
from __future__ import annotations

import os
import signal
import subprocess

import numpy as np
import pytest

from cml_maze_ros.ros import ros_io
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import generate_paper_maze


pytestmark = [pytest.mark.graph]
NODES = ('maze_sim', 'grid_planner', 'object_planner', 'executive')


def node_pids(domain_id: int, name: str) -> list[int]:
    """PIDs of processes running node ``name`` on this test's DDS domain."""
    out = []
    for pid in os.listdir('/proc'):
        if not pid.isdigit():
            continue
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as fh:
                cmd = fh.read().decode(errors='replace')
            if f'cml_maze_ros.ros.nodes.{name}' not in cmd:
                continue
            with open(f'/proc/{pid}/environ', 'rb') as fh:
                env = fh.read().split(b'\0')
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain_id}'.encode() in env:
            out.append(int(pid))
    return out


class Run:
    """A launcher process plus an rclpy listener on status."""

    def __init__(self, start_node, listener, tmp_path, *params, policy='k t h', seed=0,
                 exit_on_complete=True, launch_args=()):
        args = ['-m', 'cml_maze_ros.ros.launcher', *launch_args, '--timeout', '120',
                '--respawn-delay', '0.2', '-p', f'state_dir:={tmp_path / "state"}',
                '-p', f'maze_seed:={seed}', '-p', "policy:=''"]
        if exit_on_complete:
            args.insert(2, '--exit-on-complete')
        for p in params:
            args += ['-p', p]
        self.listener = listener
        self.status = listener.subscribe('status')
        # user-input publishers made up front, so discovery is done before they are needed
        self.pubs = {t: listener.publisher(t) for t in
                     ('policy', 'policy_names', 'close_door', 'open_door', 'move_object')}
        self.maps = listener.subscribe('map')
        self.proc = start_node(args[0] + ' ' + args[1], *args[2:], name='launcher')
        # The graph waits with no policy until this listener is connected, then gets one.
        # The executive publishes its map once it has the layout: a policy before that
        # would be rejected ("no layout yet").
        self.wait_state('started', timeout=30)
        listener.spin_until(lambda: self.maps, 30, 'the executive\'s map (layout received)')
        self.publish('policy_names', ros_io.text_to_msg(policy))
        self.wait_state('policy_accepted', timeout=30)

    def events(self):
        return [ros_io.msg_to_status(m) for m in self.status]

    def wait_state(self, state, timeout=60.0, where=None):
        def found():
            for e in self.events():
                if e['state'] == state and (where is None or where(e)):
                    return e
            return None
        return self.listener.spin_until(found, timeout, f'status {state!r}; got '
                                        f'{[e["state"] for e in self.events()][-10:]}')

    def final(self, timeout=90.0):
        return self.listener.spin_until(
            lambda: next((e for e in self.events() if e['state'] in ('complete', 'failed')), None),
            timeout, 'complete/failed')

    def publish(self, topic, msg):
        pub = self.pubs[topic]
        self.listener.wait_for_subscribers(pub)
        pub.publish(msg)
        self.listener.spin(0.2)


def goal_events(run):
    return [e['goal'] for e in run.events() if e['state'] == 'goal_reached']


def in_policy_order(goals, policy) -> bool:
    """``goals`` (goal_reached events seen) are the policy's in order, none twice: a
    status published just before a SIGKILL may be lost with its process, never repeated."""
    rest = iter(policy.split())
    return all(any(g == p for p in rest) for g in goals)


def test_full_run_matches_in_process_core(start_node, listener, tmp_path):
    # Three rounds: each leg start races the planners (grid_target vs the last move's
    # move_result), so a longer run catches a path that depends on who was faster.
    policy = 'k t h k t h k t h'
    run = Run(start_node, listener, tmp_path, seed=3, policy=policy)
    done = run.final()
    assert done['state'] == 'complete', done
    assert done['goals_completed'] == policy.split()
    # goal_reached names the goal just reached, next_goal the one pursued after it
    reached = [e for e in run.events() if e['state'] == 'goal_reached']
    assert [e['goal'] for e in reached] == policy.split()
    assert [e['next_goal'] for e in reached] == policy.split()[1:] + [None]
    expected = Agent(generate_paper_maze(3), AgentConfig()).run(policy)
    assert expected.success
    run.listener.spin(0.5)
    assert run.proc.proc.wait(timeout=30) == 0
    assert done['moves'] == expected.moves
    # every node ran as a separate process and all are gone after the launcher exits
    for name in NODES:
        assert f'[{name}]' in run.proc.output or name in run.proc.output
        assert node_pids(int(os.environ['ROS_DOMAIN_ID']), name) == []


@pytest.mark.parametrize('kind, size, seed', [('labyrinth', (21, 41), 3), ('field', (15, 30), 4)])
def test_maze_kinds_run_over_landmarks_like_the_core(start_node, listener, tmp_path, kind, size,
                                                     seed):
    from cml_maze_ros.core.kinds import generate_maze
    expected = Agent(generate_maze(kind, *size, seed), AgentConfig()).run('k t h')
    assert expected.success
    run = Run(start_node, listener, tmp_path, f'maze_kind:={kind}',
              f'maze_size:={size[0]}x{size[1]}', seed=seed)
    done = run.final()
    assert done['state'] == 'complete', done
    assert done['goals_completed'] == ['k', 't', 'h']
    assert done['moves'] == expected.moves
    reached = [e['object'] for e in run.events() if e['state'] == 'subgoal_reached']
    assert reached == expected.object_path[1:]          # status names the landmarks passed
    if kind == 'labyrinth':
        assert any(o.startswith('lm') for o in reached)


def test_new_policy_mid_run_starts_from_where_robot_stands(start_node, listener, tmp_path):
    # 37 moves from the key to the end: at 0.1 s a move the new policy has 3.7 s to come
    run = Run(start_node, listener, tmp_path, 'step_period:=0.1', seed=1, exit_on_complete=False)
    run.wait_state('goal_reached')                 # the key is done
    run.publish('policy_names', ros_io.text_to_msg('t h'))
    accepted = run.wait_state('policy_accepted',
                              where=lambda e: e.get('source') == "policy_names 't h'")
    assert accepted['goal'] == 't' and accepted['goals_completed'] == []
    assert not [e for e in run.events() if e['state'] in ('complete', 'failed')]
    done = run.final()
    assert done['state'] == 'complete'
    assert done['goals_completed'] == ['t', 'h']


def test_closing_door_on_route_reroutes(start_node, listener, tmp_path):
    seed = 2
    agent = Agent(generate_paper_maze(seed), AgentConfig())
    route = agent.run('k t h').object_path
    door = next(o for o in route if o in 'abcde')      # first door the plan uses
    # the door is 8 moves on from the key: at 0.2 s a move the close has 1.6 s to arrive
    run = Run(start_node, listener, tmp_path, 'step_period:=0.2', seed=seed)
    run.wait_state('goal_reached')                      # at the key, before any door
    run.publish('close_door', ros_io.text_to_msg(door))
    done = run.final()
    assert done['state'] == 'complete', done
    reached = [e['object'] for e in run.events() if e['state'] == 'subgoal_reached']
    after_close = reached[reached.index('k') + 1:]
    assert door not in after_close


def test_closing_the_only_ways_gives_unreachable(start_node, listener, tmp_path):
    run = Run(start_node, listener, tmp_path, 'step_period:=0.1', seed=4)
    run.wait_state('goal_reached')
    for door in ('d', 'e'):                             # both doors of the treasure's room
        run.publish('close_door', ros_io.text_to_msg(door))
    done = run.final()
    assert done['state'] == 'failed'
    assert 'unreachable' in done['error']


def test_sigkill_each_node_in_turn_mid_run_respawns_and_completes(start_node, listener,
                                                                   tmp_path):
    """Each of the four nodes SIGKILLed once, one after the other, in one run: each comes
    back (its state file) and the run completes with the in-process moves."""
    # The graph stays up after complete: a respawned executive is a new DDS participant,
    # and a run that ends (and exits) before this listener has matched it would leave its
    # last statuses unseen here, though the launcher printed them.
    policy = 'k t h k t h'
    run = Run(start_node, listener, tmp_path, 'step_period:=0.04', seed=5, policy=policy,
              exit_on_complete=False)
    paths = listener.subscribe('path')
    domain, moves = int(os.environ['ROS_DOMAIN_ID']), 3
    for victim in NODES:
        # the run has moved on since the last respawn (the status after it names the moves)
        seen = run.wait_state('subgoal_reached', where=lambda e: e.get('moves', 0) >= moves)
        pids = node_pids(domain, victim)
        assert pids, f'{victim} is not running'
        for pid in pids:
            os.kill(pid, signal.SIGKILL)
        run.proc.wait_for_output(rf'{victim} respawned', timeout=30)
        moves = seen['moves'] + 2
    done = run.final(timeout=90)
    assert done['state'] == 'complete', done
    assert done['goals_completed'] == policy.split()
    assert in_policy_order(goal_events(run), policy)      # no goal repeated
    assert done['moves'] == Agent(generate_paper_maze(5), AgentConfig()).run(policy).moves
    # the executed path survives too: one pose per move since the start, none lost
    moves = done['moves']
    last = listener.spin_until(lambda: paths and len(paths[-1].poses) == moves + 1 and paths[-1],
                               10, f'a path of {moves + 1} poses')
    cells = ros_io.msg_to_path(last, 10)
    assert cells[0] == generate_paper_maze(5).objects['h'] and cells[-1] == (done['row'], done['col'])
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(cells, cells[1:]))


def test_a_door_does_not_close_on_the_robot_in_the_graph(start_node, listener, tmp_path):
    # home stands in a one-cell gap, so it is a door: the robot starts in it
    maze_file = tmp_path / 'home_in_gap.txt'
    maze_file.write_text('.....\n.###.\n..h..\n.###.\nk...t\n')
    run = Run(start_node, listener, tmp_path, f'maze_file:={maze_file}', 'rows:=5', 'cols:=5',
              policy='h', exit_on_complete=False)
    assert run.final()['state'] == 'complete'            # already home
    run.publish('close_door', ros_io.text_to_msg('h'))
    rejected = run.wait_state('input_rejected')
    assert 'robot stands in it' in rejected['error'], rejected
    layouts = listener.subscribe('layout')
    listener.spin_until(lambda: layouts, 10, 'the layout')
    assert ros_io.msg_to_json(layouts[-1], 'layout')['closed_doors'] == []
    completes = len([e for e in run.events() if e['state'] == 'complete'])
    run.publish('policy_names', ros_io.text_to_msg('k t h'))
    listener.spin_until(lambda: len([e for e in run.events() if e['state'] == 'complete'])
                        > completes, 60, 'the second policy to complete')
    done = [e for e in run.events() if e['state'] == 'complete'][-1]
    from cml_maze_ros.core.world import parse_maze
    expected = Agent(parse_maze(maze_file.read_text()), AgentConfig()).run('k t h')
    assert done['moves'] == expected.moves and done['goals_completed'][-3:] == ['k', 't', 'h']


def test_bad_input_is_rejected_and_run_continues(start_node, listener, tmp_path):
    from std_msgs.msg import Int8MultiArray
    # the graph stays up after complete: inputs still on their way are answered all the same
    run = Run(start_node, listener, tmp_path, 'step_period:=0.1', seed=6, exit_on_complete=False)
    run.wait_state('subgoal')
    bad = []
    short = Int8MultiArray()
    short.data = [1, -1, 1]
    bad.append(('policy', short))
    zeros = Int8MultiArray()
    zeros.data = [0] * 1000
    bad.append(('policy', zeros))
    nonbip = Int8MultiArray()
    nonbip.data = [2] * 1000
    bad.append(('policy', nonbip))
    random_policy = ros_io.hv_to_int8_msg(
        np.random.default_rng(1).choice([-1, 1], size=1000).astype(np.int8), 1000)
    bad.append(('policy', random_policy))               # bipolar but names no object
    for text in ('', 'dragon', 'k dragon'):
        bad.append(('policy_names', ros_io.text_to_msg(text)))
    bad.append(('close_door', ros_io.text_to_msg('zz')))
    bad.append(('move_object', ros_io.text_to_msg('k three 4')))
    for topic, msg in bad:
        run.publish(topic, msg)

    def rejections():
        return [e for e in run.events() if e['state'] == 'input_rejected']
    listener.spin_until(lambda: len(rejections()) >= 8, 30, '8 inputs rejected')
    done = run.final()
    rejected = rejections()
    assert all(e['error'] for e in rejected)
    assert done['state'] == 'complete'
    assert done['goals_completed'] == ['k', 't', 'h']


def test_composed_nodes_run_in_one_process_and_respawn_as_a_whole(start_node, listener,
                                                                   tmp_path):
    """``--compose``: the four nodes in one process, the in-process moves; that process
    SIGKILLed mid-run comes back with all four (lifecycle active again, state files) and
    the run completes with the same moves."""
    policy = 'k t h k t h'
    run = Run(start_node, listener, tmp_path, 'step_period:=0.04', seed=5, policy=policy,
              exit_on_complete=False, launch_args=('--compose',))
    out = subprocess.run(['ps', '-ww', '-o', 'pid=,args=', '--ppid', str(run.proc.pid)],
                         capture_output=True, text=True).stdout.splitlines()
    assert len(out) == 1 and 'nodes.composed maze_sim,grid_planner,object_planner,executive' \
        in out[0], out
    run.wait_state('subgoal_reached', where=lambda e: e.get('moves', 0) >= 3)
    os.kill(int(out[0].split()[0]), signal.SIGKILL)
    run.proc.wait_for_output(r'graph respawned', timeout=30)
    done = run.final(timeout=90)
    assert done['state'] == 'complete', done
    assert in_policy_order(goal_events(run), policy)
    assert done['moves'] == Agent(generate_paper_maze(5), AgentConfig()).run(policy).moves
    assert 'lifecycle: executive active again' in run.proc.output
