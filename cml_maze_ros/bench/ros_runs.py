"""Runs for the ROS section: the DDS round trip to an echo process, one launcher run of the
four node processes, and the Python work of a move on real node objects without DDS."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from ..ros import ros_io
from ..core.world import MOVES
from ..ros.domains import claim_domain
from ..ros.supervisor import stop_process
from .common import PACKAGE_DIR, REPO_ROOT

_ECHO = r'''
import sys, rclpy
from rclpy.node import Node
from std_msgs.msg import String
from cml_maze_ros.ros import ros_io
rclpy.init()
node = Node('cml_bench_echo')
pub = node.create_publisher(String, 'cml_bench_pong', 10)
node.create_subscription(String, 'cml_bench_ping', lambda m: pub.publish(m), 10)
executor = ros_io.make_executor(sys.argv[1])
executor.add_node(node)
print('ready', flush=True)
try:
    while rclpy.ok():
        executor.spin_once(timeout_sec=1.0)
except BaseException:
    pass
'''


def ros_available() -> str | None:
    """None if the ROS graph can be measured, else why not."""
    nodes = sorted(p.name for p in (PACKAGE_DIR / 'ros' / 'nodes').glob('*.py') if p.name != '__init__.py')
    if not (PACKAGE_DIR / 'ros' / 'launcher.py').exists() or not nodes:
        return 'cml_maze_ros/ros/launcher.py or cml_maze_ros/ros/nodes/*.py missing'
    try:
        import rclpy  # noqa: F401
        import std_msgs  # noqa: F401
    except ImportError as err:
        return f'rclpy not importable: {err}'
    return None


_claim = []      # the domain id this process's bench graph runs in (ros.domains)


def graph_env() -> dict:
    """The environment of a bench graph run: a domain id of 101..200 that no other run on
    this machine holds (claimed for the next run: the last claim is released)."""
    if _claim:
        _claim.pop().release()
    _claim.append(claim_domain(101, 200))
    env = os.environ.copy()
    env['ROS_DOMAIN_ID'] = str(_claim[-1].domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('ROS_STATIC_PEERS', None)
    pkg_parent = str(REPO_ROOT)
    env['PYTHONPATH'] = os.pathsep.join([pkg_parent] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    env['PYTHONUNBUFFERED'] = '1'
    return env


def wait_for_echo(executor, pub, got: list, msg, poll: float, settle: int,
                  deadline_s: float = 30.0) -> bool:
    """Publish 'hello' until the echo answers (discovery done), then spin ``settle`` short
    rounds so the late discovery traffic is over. False when nothing came back."""
    deadline = time.monotonic() + deadline_s
    while not got and time.monotonic() < deadline:
        msg.data = 'hello'
        pub.publish(msg)
        executor.spin_once(timeout_sec=poll)
    for _ in range(settle if got else 0):
        executor.spin_once(timeout_sec=0.01)
    return bool(got)


def ping_pong(executor, pub, got: list, msg, n: int, payload: int, timeout: float,
              poll: float, budget: float = float('inf')) -> tuple[list, int]:
    """``n`` pings of ``payload`` bytes, one at a time, each waited for up to ``timeout`` s,
    all in at most ``budget`` s. Returns (round trips in s of those answered, lost)."""
    rtts, lost, body = [], 0, 'x' * payload
    end = time.monotonic() + budget
    for i in range(n):
        if time.monotonic() > end:
            break
        got.clear()
        msg.data = f'{i} {body}'
        t0 = time.perf_counter()
        pub.publish(msg)
        while not any(g.startswith(f'{i} ') for g in got):
            executor.spin_once(timeout_sec=poll)
            if time.perf_counter() - t0 > timeout:
                lost += 1
                break
        else:
            rtts.append(time.perf_counter() - t0)
    return rtts, lost


def dds_round_trip(n: int = 300, payload: int = 120, executor: str = 'single') -> dict:
    """Ping-pong over two topics to an echo process on the same machine (std_msgs/String),
    both ends spinning the rclpy executor ``executor`` (ros_io.make_executor)."""
    env = graph_env()
    proc = subprocess.Popen([sys.executable, '-c', _ECHO, executor], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, start_new_session=True)
    old = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import String
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        proc.stdout.readline()                   # 'ready'
        node = rclpy.create_node('cml_bench_ping', context=ctx)
        ex = ros_io.make_executor(executor, context=ctx)
        ex.add_node(node)
        got = []
        pub = node.create_publisher(String, 'cml_bench_ping', 10)
        node.create_subscription(String, 'cml_bench_pong', lambda m: got.append(m.data), 10)
        if not wait_for_echo(ex, pub, got, String(), poll=0.1, settle=20):
            raise RuntimeError('no echo within 30 s (DDS discovery failed?)')
        rtts, lost = ping_pong(ex, pub, got, String(), n, payload, timeout=5.0, poll=1.0)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        stop_process(proc)
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    if not rtts:
        raise RuntimeError(f'none of {n} pings was answered within 5 s')
    r = np.array(rtts) * 1e3
    return {'n': len(rtts), 'timed_out': lost, 'executor': executor,
            'median_ms': float(np.median(r)),
            'p95_ms': float(np.percentile(r, 95)), 'min_ms': float(r.min())}


# The step path is traced in the node processes by a sitecustomize module on PYTHONPATH
# (written to a temporary folder by ros_trace_run; active only with CML_BENCH_TRACE set):
# it timestamps every rclpy publish (start, end) and every subscription callback (start,
# end) with time.monotonic(), which is one clock for all processes of the machine, and


LONG_POLICY = ' '.join(['k t h'] * 8)       # 24 goals, 416 moves on maze seed 0


def ros_episode(maze_seed: int, timeout: float = 120.0, policy: str | None = None,
                env_extra: dict | None = None, prefix=(), launcher_args=(),
                command=('-m', 'cml_maze_ros.ros.launcher')) -> dict:
    """One launcher run (four node processes) with --exit-on-complete; parse its status.
    ``command``: what runs the launcher (e.g. ``cml-maze record --out F``, which takes
    the launcher's options).

    The rate is taken between the first status that carries a move count (normally
    policy_accepted at 0 moves) and the final one, from the executive's own stamps."""
    env = graph_env()
    env.update(env_extra or {})
    cmd = list(prefix) + [sys.executable, *command, '--exit-on-complete',
                          '--output', 'null', '--timeout', str(timeout), '-p', f'maze_seed:={maze_seed}',
                          *launcher_args]
    if policy:
        cmd += ['-p', f'policy:={policy}']
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            stdin=subprocess.DEVNULL, start_new_session=True, text=True)
    statuses = []
    first_status = None
    rc = None
    try:
        for line in proc.stdout:
            if line.startswith('[status] '):
                state, _, rest = line[len('[status] '):].partition(' ')
                try:
                    body = json.loads(rest)
                except json.JSONDecodeError:
                    continue
                body['state'] = state
                statuses.append(body)
                if first_status is None:
                    first_status = time.perf_counter() - t0
        rc = proc.wait(timeout=timeout + 30)
    finally:
        stop_process(proc)
    wall = time.perf_counter() - t0
    counted = [s for s in statuses if 'moves' in s and 'stamp' in s and
               s['state'] in ('policy_accepted', 'subgoal', 'subgoal_reached', 'goal_reached')]
    end = [s for s in statuses if s['state'] in ('complete', 'failed')]
    if not counted or not end:
        return {'maze_seed': maze_seed, 'rc': rc, 'ok': False, 'wall_s': wall, 'policy': policy,
                'reason': 'no policy_accepted/complete status', 'statuses': len(statuses)}
    moves = int(end[-1].get('moves', 0))
    timed = moves - int(counted[0]['moves'])
    run_s = float(end[-1]['stamp']) - float(counted[0]['stamp'])
    return {'maze_seed': maze_seed, 'rc': rc, 'ok': end[-1]['state'] == 'complete', 'moves': moves,
            'run_s': run_s, 'moves_per_s': timed / run_s if run_s > 0 else None,
            'ms_per_move': run_s / timed * 1e3 if timed else None, 'wall_s': wall,
            'startup_s': first_status, 'policy': policy, 'goals': len((policy or 'k t h').split())}


def inprocess_step_path(n: int = 2000) -> dict:
    """The Python work of one move without DDS: grid_planner.maybe_step (step + move
    publish) and maze_sim.on_move (move, touch, move_result/pose/touch publishes) and
    grid_planner.on_result, on real node objects in this process (publishers matched by
    nobody, so a publish costs its serialisation only)."""
    import rclpy
    from ..ros.nodes.grid_planner import GridPlanner
    from ..ros.nodes.maze_sim import MazeSim
    ctx_env = graph_env()
    old = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    os.environ['ROS_DOMAIN_ID'] = ctx_env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init(args=['bench', '--ros-args', '-r', '__ns:=/cml_maze_bench', '--log-level', 'error'])
    try:
        gp, ms = GridPlanner(), MazeSim()
        home, goal = ms.maze.objects['h'], ms.maze.objects['t']
        gp.target = (1, gp.grid.state(goal).astype(float))
        gp.layout_seq = ms.layout_seq            # the layout is in (it gates the first step)
        t_step = t_sim = t_result = 0.0
        for _ in range(n):
            ms.robot = home
            gp.pending, gp.cell, gp.leg = None, home, None   # the leg starts again at home
            gp.touch, gp.immediate = ms.maze.touch(home), True
            gp.start_leg()                       # (once a leg, not once a move: untimed)
            a = time.perf_counter()
            gp.maybe_step()
            b = time.perf_counter()
            seq, move, _pred = gp.pending
            req = ros_io.json_to_msg({'move': MOVES[move], 'seq': seq, 'target_seq': 1,
                                      'session': gp.session}, 'move')
            c = time.perf_counter()
            ms.on_move(req)
            d = time.perf_counter()
            res = ros_io.json_to_msg(ms.last_result, 'move_result')
            gp.immediate = False                 # on_result without starting the next step
            e = time.perf_counter()
            gp.on_result(res)
            f = time.perf_counter()
            t_step += b - a
            t_sim += d - c
            t_result += f - e
        gp.destroy_node()
        ms.destroy_node()
    finally:
        rclpy.try_shutdown()
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return {'n': n, 'grid_step_us': t_step / n * 1e6, 'maze_sim_us': t_sim / n * 1e6,
            'grid_result_us': t_result / n * 1e6,
            'total_us': (t_step + t_sim + t_result) / n * 1e6}


def message_sizes() -> dict:
    move = ros_io.json_to_msg({'move': 'E', 'seq': 412, 'target_seq': 57, 'session': 'a1b2c3d4'}, 'move')
    result = ros_io.json_to_msg({'seq': 412, 'row': 3, 'col': 15, 'touch': [1, 0, 1, 1], 'accepted': True,
                                 'error': None, 'moves': 412, 'session': 'a1b2c3d4'}, 'move_result')
    return {'move': len(move.data), 'move_result': len(result.data)}
