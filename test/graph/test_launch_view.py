"""`cml-maze launch` as a person runs it: in a terminal (a pty here) it redraws the maze,
robot and path in place; piped, it prints status lines and the final maze."""
from __future__ import annotations

import os
import pty
import re
import select
import subprocess
import sys
import time

import pytest

from cml_maze_ros.core.hierarchy import Agent
from cml_maze_ros.core.world import load_maze

pytestmark = pytest.mark.graph
MAZE = os.path.join(os.path.dirname(__file__), '..', '..', 'mazes', 'offset_rooms.txt')
ANSI = re.compile(r'\x1b\[[0-9;?]*[A-Za-z]')


def launch_cmd(tmp_path, *extra):
    return [sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--maze', MAZE,
            '--policy', 'key treasure home', '--exit-on-complete', '--timeout', '90',
            '-p', f'state_dir:={tmp_path / "state"}', *extra]


def run_in_pty(cmd, env, timeout=100.0) -> tuple[int, str]:
    """Run ``cmd`` with a pseudo-terminal as stdin/stdout/stderr; (exit code, output)."""
    master, slave = pty.openpty()
    # Not a session of its own: as from a shell, the terminal stays up when the launcher
    # exits (a session leader's exit hangs it up and the kernel drops unread output).
    proc = subprocess.Popen(cmd, stdin=slave, stdout=slave, stderr=slave, env=env,
                            close_fds=True)
    os.close(slave)
    chunks, deadline = [], time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:          # EIO: the child closed the terminal
                    data = b''
                if not data and proc.poll() is not None:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        else:
            proc.send_signal(2)
    finally:
        rc = proc.wait(timeout=30)
        os.close(master)
    return rc, b''.join(chunks).decode(errors='replace')


def expected_run():
    maze = load_maze(MAZE)
    return maze, Agent(maze).run('k t h')


def test_launch_in_a_terminal_redraws_the_maze_live(ros_env, tmp_path):
    rc, out = run_in_pty(launch_cmd(tmp_path, '-p', 'step_period:=0.02'), ros_env.env)
    assert rc == 0, out[-3000:]
    frames = out.split('\x1b[H\x1b[2J')
    assert len(frames) >= 5, f'expected several redraws, got {len(frames) - 1}'
    maze, result = expected_run()
    last = ANSI.sub('', frames[-1]).replace('\r', '')
    grid = last.split('\n')[:maze.rows]
    hr, hc = maze.objects['h']
    assert grid[hr][hc] == '@', repr(out[-2500:])      # the robot ends at home
    for r, c in result.path:                            # the whole path is drawn
        assert grid[r][c] in '*@' + ''.join(maze.objects), (r, c, repr(out[-2500:]))
    assert 'state: complete' in last and 'k -> t -> h' in last
    assert f'moves: {result.moves}' in last
    assert '[status]' not in out                        # status lines live in the view
    assert 'node logs in' in out


def test_launch_piped_prints_status_lines_and_the_final_maze(ros_env, tmp_path):
    run = subprocess.run(launch_cmd(tmp_path), env=ros_env.env, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert '\x1b[' not in run.stdout                    # plain log mode: no escapes
    assert run.stdout.count('[status] complete') == 1
    maze, result = expected_run()
    tail = run.stdout[run.stdout.rindex('[status] complete'):].split('\n')[1:]
    grid = tail[:maze.rows]
    assert [len(row) for row in grid] == [maze.cols] * maze.rows
    hr, hc = maze.objects['h']
    assert grid[hr][hc] == '@'
    assert f'moves: {result.moves}' in run.stdout


def test_launch_rejects_a_missing_maze_file(ros_env, tmp_path):
    run = subprocess.run([sys.executable, '-m', 'cml_maze_ros.cli', 'launch', '--maze',
                          str(tmp_path / 'nope.txt')], env=ros_env.env, capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 2 and 'does not exist' in run.stderr
