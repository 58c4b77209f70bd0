"""The four nodes as managed nodes (real processes): the launcher configures them all and
activates them in order, a deactivated node pauses the run (which then makes the same
moves), a transition the state does not allow is refused with the node unchanged, and a
process killed with SIGKILL is brought back to active."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import generate_paper_maze

pytestmark = [pytest.mark.graph]
NODES = ('maze_sim', 'grid_planner', 'object_planner', 'executive')


def lifecycle(ros_env, *args):
    return subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'lifecycle', *args,
                           '--wait', '30'], env=ros_env.env, capture_output=True, text=True,
                          timeout=90)


def param(ros_env, *args):
    return subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'param', *args,
                           '--wait', '30'], env=ros_env.env, capture_output=True, text=True,
                          timeout=90)


def child_pid(launcher, name):
    out = subprocess.run(['ps', '-o', 'pid=,args=', '--ppid', str(launcher.pid)],
                         capture_output=True, text=True).stdout
    return next(int(line.split()[0]) for line in out.splitlines()
                if f'nodes.{name} ' in line + ' ')


def test_the_launcher_manages_the_nodes_through_their_lifecycle(start_node, ros_env, tmp_path):
    cmd = [sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--seed', '0', '--view', 'plain',
           '--respawn-delay', '0.2', '-p', "policy:=''", '-p', 'step_period:=0.1',
           '-p', f'state_dir:={tmp_path / "state"}']
    graph = start_node(cmd, name='launcher')
    graph.wait_for_output(r'lifecycle: maze_sim, object_planner, grid_planner, executive active',
                          timeout=90)
    for name in NODES:                                        # 4/4 active after launch
        got = lifecycle(ros_env, name)
        assert got.returncode == 0 and got.stdout.startswith(f'{name}: active'), got
    refused = lifecycle(ros_env, 'executive', 'configure')    # not allowed from active
    assert refused.returncode == 2 and 'not allowed' in refused.stderr
    assert lifecycle(ros_env, 'executive').stdout.startswith('executive: active')
    unknown = lifecycle(ros_env, 'navigator')
    assert unknown.returncode == 2 and unknown.stderr.startswith(
        "cml-maze lifecycle: error: unknown node 'navigator'")
    # parameters over the same graph: read, refused out of range, changed at run time
    got = param(ros_env, 'get', 'grid_planner', 'step_period')
    assert got.returncode == 0 and '0.1' in got.stdout, got
    refused = param(ros_env, 'set', 'grid_planner', 'step_period', '-1')
    assert refused.returncode == 2 and 'refused' in refused.stderr, refused
    assert param(ros_env, 'set', 'grid_planner', 'step_period', '0.05').returncode == 0
    assert '0.05' in param(ros_env, 'get', 'grid_planner', 'step_period').stdout

    # a paused grid_planner holds the robot; activated again, the run makes the same moves.
    # It is paused before the goal is sent: paused after, a fast run may be over first.
    expected = Agent(generate_paper_maze(0), AgentConfig()).run('k t h')
    paused = lifecycle(ros_env, 'grid_planner', 'deactivate')
    assert paused.returncode == 0 and 'inactive' in paused.stdout, paused
    run = subprocess.Popen([sys.executable, '-m', 'cml_maze_ros.cli', 'run', 'k', 't', 'h',
                            '--json', '--wait', '60'], env=ros_env.env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    graph.wait_for_output(r'policy_accepted .*"source": "run_policy"', timeout=60)
    time.sleep(2.0)
    assert run.poll() is None                                 # no moves while it is inactive
    moves = [int(m) for m in re.findall(r'^\[status\] .*"moves": (\d+)', graph.output, re.M)]
    assert moves and max(moves) == 0, graph.output
    assert lifecycle(ros_env, 'grid_planner', 'activate').returncode == 0
    out, err = run.communicate(timeout=90)
    assert run.returncode == 0, err
    result = json.loads(out)
    assert result['moves'] == expected.moves and result['goals_reached'] == ['k', 't', 'h']

    # SIGKILL: the respawned process is brought back to active by the launcher
    os.kill(child_pid(graph, 'executive'), signal.SIGKILL)
    graph.wait_for_output(r'lifecycle: executive active again', timeout=90)
    assert lifecycle(ros_env, 'executive').stdout.startswith('executive: active')
    again = subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'run', 't', '--json',
                            '--wait', '60'], env=ros_env.env, capture_output=True, text=True,
                           timeout=120)
    assert again.returncode == 0 and json.loads(again.stdout)['goals_reached'] == ['t'], again.stderr
