"""The node graph over three hosts (network namespaces on a bridge, cml_maze_ros/hosts.py):
maze_sim + executive on A, grid_planner on B, object_planner on C, each host started with
`cml-maze launch --nodes ...` and ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET.

Needs root and `ip netns` (skipped with the reason otherwise); the loss test needs
nftables, which it installs with apt-get where it is missing (skipped if that fails).
"""
from __future__ import annotations

import threading

import pytest

from cml_maze_ros.ros import hosts as H
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import generate_paper_maze

THREE = {'a': ['maze_sim', 'executive'], 'b': ['grid_planner'], 'c': ['object_planner']}
POLICY = 'k t h k t h'


@pytest.fixture
def hosts():
    why = H.unavailable()
    if why:
        pytest.skip(f'no network namespaces here: {why}')
    with H.Hosts(list(THREE)) as made:
        yield made


def _core(policy=POLICY, seed=0):
    return Agent(generate_paper_maze(seed), AgentConfig()).run(policy)


def _assert_core_run(run, core):
    assert run['ok'], run.get('reason')
    assert run['goals_completed'] == core.goals_reached
    assert run['moves'] == core.moves       # a move lost or made twice would show here


def test_three_hosts_with_loss_and_a_cut_complete_with_the_cores_moves(hosts, ros_env, tmp_path):
    why = H.ensure_nft()
    if why:
        pytest.skip(why)
    hosts.set_loss('b', 10)                  # 10 % of packets each way on the move hop
    cut = {}

    def on_status(status, _launchers):
        if status['state'] == 'goal_reached' and not cut:
            cut['moves'] = status['moves']
            hosts.cut('b')                   # then 2 s without B's cable
            threading.Timer(2.0, hosts.restore, ('b',)).start()

    run = H.graph_run(hosts, THREE, ros_env.domain_id, policy=POLICY, timeout=90,
                      on_status=on_status, log_dir=str(tmp_path))
    assert cut, 'the run never reached a goal'
    _assert_core_run(run, _core())
    assert run['stall_s'] >= 2.0             # the cut did stop the run


def test_kill_9_of_grid_planner_on_a_remote_host_respawns_there_and_completes(hosts, ros_env, tmp_path):
    seen = {}

    def on_status(status, launchers):
        b = launchers['b'].pid
        if status['state'] == 'goal_reached' and 'killed' not in seen:
            seen['killed'] = H.kill_node(b, 'grid_planner')
        elif status['state'] == 'complete':
            seen['after'] = H.node_pids(b, 'grid_planner')

    run = H.graph_run(hosts, THREE, ros_env.domain_id, policy=POLICY, timeout=90,
                      on_status=on_status, log_dir=str(tmp_path),
                      extra_args=('-p', f'state_dir:={tmp_path / "state"}'))
    _assert_core_run(run, _core())
    assert seen['after'] and seen['killed'] not in seen['after']   # B's launcher respawned it
