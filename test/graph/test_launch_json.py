"""`cml-maze launch --policy P --policy Q --json` (real processes, rclpy + Fast DDS): the
launcher runs the policies one after the other on the node graph, each from where the
last ended, and prints one JSON line per policy, as `cml-maze solve --json` does; the
graph makes the in-process moves, cell for cell."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cml_maze_ros import cli
from cml_maze_ros.core.explore import explore_policies
from cml_maze_ros.core.hierarchy import Agent, AgentConfig
from cml_maze_ros.core.world import generate_paper_maze

pytestmark = [pytest.mark.graph]

POLICIES = ['k t h', 't k']
RADIUS = 3


def solve_json(capsys, *args) -> list[dict]:
    """The JSON lines of `cml-maze solve --seed 0 ARGS --json` (in process)."""
    capsys.readouterr()
    assert cli.main(['solve', '--seed', '0', *args, '--json']) == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def launch_json(start_node, tmp_path, *args, timeout=60.0):
    """Run `cml-maze launch --seed 0 ARGS --json --exit-on-complete` to its end; returns
    (exit code, its stdout, its stderr). Stdout and stderr go to separate files."""
    err = tmp_path / 'launch.stderr'
    cmd = ['sh', '-c', 'err=$1; shift; exec "$@" 2>"$err"', 'sh', str(err),
           sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--seed', '0', *args,
           '--json', '--exit-on-complete', '--timeout', '50', '--view', 'plain',
           '--respawn-delay', '0.2', '-p', f'state_dir:={tmp_path / "state"}']
    proc = start_node(cmd, name='launcher')
    try:
        rc = proc.proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.stop()
        raise AssertionError(f'launch did not end in {timeout} s:\n{err.read_text()[-3000:]}') from None
    return rc, proc.output, err.read_text(errors='replace')


def json_lines(out: str, err: str) -> list[dict]:
    lines = out.splitlines()
    assert len(lines) == len(POLICIES), f'stdout:\n{out}\nstderr:\n{err[-3000:]}'
    return [json.loads(line) for line in lines]           # nothing but JSON on stdout


def test_launch_runs_policies_in_turn_and_prints_solve_json(start_node, tmp_path, capsys):
    # solve takes several --policy with --knowledge explore only; with the maze given each
    # policy is its own solve, and the first ends at home, where solve starts the second:
    # the same as one agent running them in turn (checked here)
    expected = [solve_json(capsys, '--policy', p)[0] for p in POLICIES]
    agent = Agent(generate_paper_maze(0), AgentConfig())
    first = agent.run(POLICIES[0])
    second = agent.run(POLICIES[1], start=first.path[-1])
    assert [first.to_json()['path'], second.to_json()['path']] == [e['path'] for e in expected]
    assert all(e['success'] for e in expected)

    rc, out, err = launch_json(start_node, tmp_path, *(a for p in POLICIES for a in ('--policy', p)))
    assert rc == 0, err[-3000:]
    lines = json_lines(out, err)
    for line, want in zip(lines, expected):
        for key in ('success', 'goals', 'goals_reached', 'moves', 'optimal_moves', 'path', 'reason'):
            assert line[key] == want[key], (key, line[key], want[key])
    assert lines[1]['path'][0] == lines[0]['path'][-1]     # the second starts where the first ended
    assert '[status] complete' in err and "policy 2 of 2: 't k'" in err


def test_launch_explores_policies_in_turn_as_solve_does(start_node, tmp_path, capsys):
    policy_args = [a for p in POLICIES for a in ('--policy', p)]
    expected = solve_json(capsys, '--knowledge', 'explore', '--view-radius', str(RADIUS),
                          *policy_args)
    assert len(expected) == 2 and all(e['success'] for e in expected)
    _agent, results = explore_policies(generate_paper_maze(0), POLICIES, RADIUS, AgentConfig())

    rc, out, err = launch_json(start_node, tmp_path, '--knowledge', 'explore',
                               '--view-radius', str(RADIUS), *policy_args)
    assert rc == 0, err[-3000:]
    lines = json_lines(out, err)
    for line, want, result in zip(lines, expected, results):
        assert set(want) <= set(line), (sorted(want), sorted(line))
        for key in want:
            assert line[key] == want[key], (key, line[key], want[key])
        # solve --json has no path for explore; the launcher's is the agent's, cell for cell
        assert line['path'] == [list(c) for c in result.path]
    assert lines[1]['explore_moves'] == 0                  # planned on what was learned


def test_launch_json_refuses_a_bad_policy_in_one_line(ros_env):
    cmd = [sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--seed', '0', '--json']
    for args, says in ((['--policy', 'k t h', '--policy', 'k q'], "--policy 'k q': unknown object 'q'"),
                       (['--knowledge', 'explore', '--policy', 'x'], "--policy 'x': unknown object 'x'"),
                       (['--policy', 'k', '--no-status'], 'drop --no-status')):
        run = subprocess.run(cmd + args, env=ros_env.env, capture_output=True, text=True, timeout=30)
        assert run.returncode == 2 and says in run.stderr, (args, run.stderr)
        assert run.stderr.count('\n') == 1 and 'Traceback' not in run.stderr
        assert run.stdout == '' and 'starting' not in run.stderr
