"""Section hosts: the node graph spread over hosts (network namespaces on a bridge, made
by cml_maze_ros/hosts.py), with packet loss, a bandwidth limit and link cuts on one link,
each run beside a DDS round trip over the same link measured in the same setting.

Rows (three hosts = maze_sim + executive on A, grid_planner on B, object_planner on C;
two hosts = maze_sim + executive on A, both planners on B; the faults are on B's link,
the move hop): one, two, three hosts; 1, 5, 10, 20 % loss each way; a 1 Mbit/s link;
cuts of 1, 5 and 10 s; a kill -9 of grid_planner on B mid-run (its launcher there
respawns it). Every run is the same policy on the same maze, and its moves are checked
against the in-process core's (``Agent.run``): a move lost or made twice shows there.

``python -m cml_maze_ros.bench.hosts echo|ping ...`` are the two ends of the round trip
(started inside the namespaces).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import threading

import numpy as np

from .common import fmt, log, md_table

THREE = {'a': ['maze_sim', 'executive'], 'b': ['grid_planner'], 'c': ['object_planner']}
TWO = {'a': ['maze_sim', 'executive'], 'b': ['grid_planner', 'object_planner']}
ONE = {'a': ['maze_sim', 'executive', 'grid_planner', 'object_planner']}
POLICY = ' '.join(['k t h'] * 6)          # 18 goals
FAULT_HOST = 'b'
RATE = '1mbit'

# (label, layout, fault) rows; fault: ('loss', %), ('rate', tc rate), ('cut', s), ('kill', node)
ROWS = ([('one host', ONE, None), ('two hosts', TWO, None), ('three hosts', THREE, None)]
        + [(f'three hosts, {p} % loss each way on B', THREE, ('loss', p)) for p in (1, 5, 10, 20)]
        + [(f'three hosts, B at {RATE}/s (tbf)', THREE, ('rate', RATE))]
        + [(f'three hosts, B cut for {s} s', THREE, ('cut', s)) for s in (1, 5, 10)]
        + [('three hosts, kill -9 grid_planner on B', THREE, ('kill', 'grid_planner'))])

PING_PAYLOAD = 150                         # bytes: about one move_result


# --------------------------------------------------------------------------------------
# the round trip (both ends run inside the namespaces)
# --------------------------------------------------------------------------------------

def _reliable_qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _echo_main() -> int:
    import rclpy
    from std_msgs.msg import String
    from ..ros import dds_profile, ros_io
    dds_profile.apply()                  # the nodes' Fast DDS profile, both ends
    rclpy.init()
    node = rclpy.create_node('cml_hosts_echo')
    pub = node.create_publisher(String, 'cml_hosts_pong', _reliable_qos())
    node.create_subscription(String, 'cml_hosts_ping', pub.publish, _reliable_qos())
    executor = ros_io.make_executor('events')
    executor.add_node(node)
    print('ready', flush=True)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, BaseException):
        pass
    return 0


def _ping_main(n: int, timeout: float, budget: float) -> int:
    """``n`` pings (after discovery), each waited for up to ``timeout`` s, all in at most
    ``budget`` s; prints one JSON line."""
    import rclpy
    from std_msgs.msg import String
    from ..ros import dds_profile, ros_io
    from .ros_runs import ping_pong, wait_for_echo
    dds_profile.apply()
    rclpy.init()
    node = rclpy.create_node('cml_hosts_ping')
    executor = ros_io.make_executor('events')
    executor.add_node(node)
    got = []
    pub = node.create_publisher(String, 'cml_hosts_ping', _reliable_qos())
    node.create_subscription(String, 'cml_hosts_pong', lambda m: got.append(m.data), _reliable_qos())
    if not wait_for_echo(executor, pub, got, String(), poll=0.2, settle=10):
        print(json.dumps({'error': 'no echo within 30 s'}), flush=True)
        return 1
    rtts, lost = ping_pong(executor, pub, got, String(), n, PING_PAYLOAD, timeout=timeout,
                           poll=0.05, budget=budget)
    r = np.array(rtts) * 1e3 if rtts else np.array([np.nan])
    print(json.dumps({'n': len(rtts), 'timed_out': lost, 'median_ms': float(np.median(r)),
                      'mean_ms': float(np.mean(r)), 'p95_ms': float(np.percentile(r, 95)),
                      'max_ms': float(np.max(r))}), flush=True)
    executor.shutdown()
    rclpy.try_shutdown()
    return 0


def round_trip(hosts, src: str, dst: str, domain_id: int, n: int = 100, timeout: float = 5.0,
               budget: float = 30.0) -> dict:
    """The reliable DDS round trip (std_msgs/String of ~one move_result) from host ``src``
    to an echo on host ``dst``, over the link as it is set now."""
    from ..ros.hosts import ros_host_env
    env = ros_host_env(domain_id)
    echo = hosts.popen(dst, [sys.executable, '-m', 'cml_maze_ros.bench.hosts', 'echo'], env=env,
                       stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        echo.stdout.readline()
        ping = hosts.popen(src, [sys.executable, '-m', 'cml_maze_ros.bench.hosts', 'ping', '--n', str(n),
                                 '--timeout', str(timeout), '--budget', str(budget)],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            out, _ = ping.communicate(timeout=budget + 60)
        finally:
            hosts.stop(ping)
    finally:
        hosts.stop(echo)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    return json.loads(lines[-1]) if lines else {'error': 'no result from the ping'}


# --------------------------------------------------------------------------------------
# the runs
# --------------------------------------------------------------------------------------

def _core_moves(maze_seed: int, policy: str) -> int:
    from ..core.hierarchy import Agent, AgentConfig
    from ..core.world import generate_paper_maze
    return Agent(generate_paper_maze(maze_seed), AgentConfig()).run(policy).moves


def _during(hosts, fault):
    """The on_status hook of a row: cuts B's link, or kills a node on B, after the
    second goal."""
    if fault is None or fault[0] not in ('cut', 'kill'):
        return None, {}
    info = {}

    def on_status(status, launchers):
        if status['state'] != 'goal_reached' or info:
            return
        info['at_moves'] = status.get('moves')
        if fault[0] == 'cut':
            hosts.cut(FAULT_HOST)
            threading.Timer(fault[1], _restore, (hosts,)).start()
        else:
            from ..ros.hosts import kill_node
            info['killed_pid'] = kill_node(launchers[FAULT_HOST].pid, fault[1])
    return on_status, info


def _restore(hosts) -> None:
    try:
        hosts.restore(FAULT_HOST)
    except Exception as err:  # noqa: BLE001 - the run ended (and the hosts went) first
        log(f'[bench] hosts: restore after the cut: {err}')


def host_row(label, layout, fault, domain_id: int, maze_seed: int = 0, policy: str = POLICY,
             rtt_n: int = 100, timeout: float = 150.0) -> dict:
    from ..ros.hosts import Hosts, graph_run
    names = list(layout) if len(layout) > 1 else ['a', 'b']
    with Hosts(names) as hosts:
        if fault and fault[0] == 'loss':
            hosts.set_loss(FAULT_HOST, fault[1])
        elif fault and fault[0] == 'rate':
            hosts.set_rate(FAULT_HOST, fault[1])
        peer = FAULT_HOST if len(layout) > 1 else 'a'
        rtt = round_trip(hosts, 'a', peer, domain_id, n=rtt_n)
        on_status, info = _during(hosts, fault)
        run = graph_run(hosts, layout, domain_id, policy=policy, timeout=timeout,
                        maze_args=('--seed', str(maze_seed)), on_status=on_status)
    run['statuses'] = [{k: v for k, v in st.items() if k in ('state', 'stamp', 'moves')}
                       for st in run.get('statuses', [])]
    run.update(label=label, fault=fault, rtt=rtt, hosts=len(layout), **info)
    return run


def hosts_section(repeats: int = 3, rows=ROWS, maze_seed: int = 0, policy: str = POLICY,
                  rtt_n: int = 100, domain_base: int | None = None) -> dict:
    from ..ros.hosts import unavailable
    why = unavailable()
    if why:
        return {'skipped': why}
    base = domain_base if domain_base is not None else random.Random(os.getpid()).randrange(150, 200)
    core = _core_moves(maze_seed, policy)
    out = {'core_moves': core, 'policy': policy, 'maze_seed': maze_seed, 'rows': []}
    for i, (label, layout, fault) in enumerate(rows):
        reps = repeats if fault is None or fault[0] == 'loss' else 1    # the noisy ones
        runs = []
        for k in range(reps):
            log(f'[bench] hosts: {label} ({k + 1}/{reps})')
            runs.append(host_row(label, layout, fault, 1 + (base + i) % 230, maze_seed, policy, rtt_n))
        out['rows'].append({'label': label, 'fault': fault, 'runs': runs})
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m cml_maze_ros.bench.hosts',
                                     description='The two ends of the hosts section\'s DDS round trip.')
    parser.add_argument('role', choices=('echo', 'ping'))
    parser.add_argument('--n', type=int, default=100)
    parser.add_argument('--timeout', type=float, default=5.0)
    parser.add_argument('--budget', type=float, default=30.0)
    args = parser.parse_args(argv)
    return _echo_main() if args.role == 'echo' else _ping_main(args.n, args.timeout, args.budget)


if __name__ == '__main__':
    sys.exit(main())


# --------------------------------------------------------------------------------------
# the report
# --------------------------------------------------------------------------------------

def _median(values):
    got = [v for v in values if v is not None]
    return float(np.median(got)) if got else None


def row_summary(row: dict, core_moves: int) -> dict:
    """Median moves/s, run s and stall over a row's runs; whether every run made exactly
    the core's moves; the median round trip."""
    from ..ros.hosts import summarize_statuses
    runs = [{**r, **summarize_statuses(r['statuses'])} if r.get('statuses') else r for r in row['runs']]
    ok = [r for r in runs if r.get('ok')]
    return {'label': row['label'], 'fault': row.get('fault'), 'runs': len(runs), 'ok': len(ok),
            'core_moves': all(r.get('moves') == core_moves for r in ok) and len(ok) == len(runs),
            'moves': [r.get('moves') for r in runs],
            'moves_per_s': _median([r.get('moves_per_s') for r in ok]) if len(ok) == len(runs) else None,
            'steady_moves_per_s': (_median([r.get('steady_moves_per_s') for r in ok])
                                   if len(ok) == len(runs) else None),
            'each': [r.get('steady_moves_per_s') for r in runs],
            'first_leg_s': _median([r.get('first_leg_s') for r in runs]),
            'run_s': _median([r.get('run_s') for r in runs]),
            'stall_s': _median([r.get('stall_s') for r in runs]),
            'rtt_ms': _median([r['rtt'].get('median_ms') for r in runs]),
            'rtt_p95_ms': _median([r['rtt'].get('p95_ms') for r in runs]),
            'rtt_timed_out': sum(int(r['rtt'].get('timed_out') or 0) for r in runs),
            'reasons': [r.get('reason') for r in runs if not r.get('ok')]}


def hosts_targets(H: dict) -> dict:
    """The section's targets as ratios of its own rows (None where a row is missing)."""
    rows = {s['label']: s for s in (row_summary(r, H['core_moves']) for r in H['rows'])}

    def mps(label):
        return (rows.get(label) or {}).get('steady_moves_per_s')

    def ratio(a, b):
        return mps(a) / mps(b) if mps(a) and mps(b) else None
    cut = rows.get('three hosts, B cut for 10 s') or {}
    return {'cross_of_one': ratio('three hosts', 'one host'),
            'loss10_of_cross': ratio('three hosts, 10 % loss each way on B', 'three hosts'),
            'loss20_of_cross': ratio('three hosts, 20 % loss each way on B', 'three hosts'),
            'cut10_stall_s': cut.get('stall_s') if cut.get('core_moves') else None}


def hosts_markdown(H: dict) -> str:
    if 'skipped' in H:
        return f'Skipped: {H["skipped"]}.'
    core = H['core_moves']
    lines = []
    for row in H['rows']:
        s = row_summary(row, core)
        done = f'{s["ok"]}/{s["runs"]}'
        if s['reasons']:
            done += ' (' + '; '.join(str(r) for r in s['reasons']) + ')'
        elif not s['core_moves']:
            done += f' (**moves differ**: {s["moves"]})'

        each = ' / '.join(fmt(v, '.0f') for v in s['each']) if len(s['each']) > 1 else ''
        lines.append([s['label'], done, fmt(s['steady_moves_per_s'], '.0f'), each, fmt(s['moves_per_s'], '.0f'),
                      fmt(s['first_leg_s'], '.2f'), fmt(s['stall_s'], '.2f'), f'{fmt(s["rtt_ms"], ".2f")} / {fmt(s["rtt_p95_ms"], ".1f")}'
                      + (f' ({s["rtt_timed_out"]} timed out)' if s['rtt_timed_out'] else ''),
                      fmt(1e3 / s['rtt_ms'] if s['rtt_ms'] else None, '.0f')])
    t = md_table(['hosts, fault', 'complete with the core\'s moves', 'moves/s after the first leg',
                  'each run', 'moves/s whole run', 'first leg s', 'longest stall after it, s', 'DDS round trip ms, median / p95', 'bound moves/s (1 / RTT)'], lines)
    head = (f'Policy of {len(H["policy"].split())} goals on maze seed {H["maze_seed"]}; the in-process core '
            f'makes **{core} moves**, and every run is checked to make exactly those. Hosts are network '
            'namespaces on one bridge on this machine (cml_maze_ros/hosts.py): three hosts = maze_sim + '
            'executive on A, grid_planner on B, object_planner on C; two hosts = both planners on B. '
            'Faults are on B\'s link: loss with nftables `numgen random` (each way), the rate with '
            '`tc tbf` (50 ms queue), a cut sets B\'s bridge port down after the first goal. '
            'Rows without a fault and the loss rows are the median of several runs (each run\'s '
            'rate beside it: this machine is shared, one run moves by ±30 % and more). "After the first leg" times the run '
            'from the first subgoal reached to the end: until then the hosts are still finishing DDS '
            'discovery, which Fast DDS repairs on its own fixed schedule and which on a lossy link '
            'takes seconds (the "first leg" column); the targets are set on that rate. The round trip is a reliable '
            'std_msgs/String of ~one move_result from A to an echo on B (on A for one host), '
            'over the link as set for the row, measured before the row\'s run.\n\n')
    return head + t
