"""Section ros: moves/s through the four node processes against a DDS round trip (needs
rclpy and cml_maze_ros/ros/launcher.py; skipped with a note otherwise)."""
from __future__ import annotations

import os
import shutil
import tempfile
import time

import numpy as np

from ..ros import ros_io
from ..core.hierarchy import Agent, AgentConfig
from ..core.world import generate_paper_maze
from .common import fmt, log, md_table
from .ros_runs import (LONG_POLICY, message_sizes, dds_round_trip, inprocess_step_path,
                       ros_available, ros_episode)
from .ros_trace import profile_markdown, ros_profile_run, ros_trace_run, trace_markdown


# The launcher listens to status only (--view none): the view is a sixth consumer of every
# move on two cores; one long run with it is reported beside the others.
QUIET = ('--view', 'none')
# The long runs, interleaved so that load changes hit them all: (key, executor, view label,
# launcher arguments, record?). "no std topics" is the cost of the standard topics
# (occupancy, path, markers, ...): the same run without them; "recorded" the cost of a
# recorder watching every topic (cml-maze record); "composed" the four nodes in one
# process on one executor (launch --compose).
LONG_VARIANTS = (
    ('long', 'events', 'none', QUIET, False),
    ('long_single', 'single', 'none', QUIET + ('-p', 'executor:=single'), False),
    ('long_view', 'events', 'plain', ('--view', 'plain'), False),
    ('long_nostd', 'events', 'none, no std topics', QUIET + ('-p', 'standard_topics:=false'), False),
    ('long_rec', 'events', 'none, recorded', QUIET, True),
    ('long_compose', 'events', 'none, composed', QUIET + ('--compose',), False),
)


def ros_graph(maze_seeds=(0, 1, 2), rtt_n: int = 300, long_runs: int = 2, trace: bool = True,
              profile: bool = True) -> dict:
    why = ros_available()
    if why:
        return {'skipped': why}
    sizes = message_sizes()
    log(f'[bench] ros: DDS round trip, {rtt_n} pings of {sizes["move_result"]} bytes, per executor')
    rtts = {ex: dds_round_trip(rtt_n, payload=sizes['move_result'] - 4, executor=ex)
            for ex in ros_io.EXECUTORS}
    rtt = min(rtts.values(), key=lambda r: r['median_ms'])   # the bound: the faster one
    log(f'[bench] ros: {len(maze_seeds)} short + {long_runs} x {len(LONG_VARIANTS)} long launcher runs')
    runs = [ros_episode(s, launcher_args=QUIET) for s in maze_seeds]
    for run in runs:
        run['executor'], run['view'] = 'events', 'none'
    out = {'rtt': rtt, 'rtts': rtts, 'runs': runs, **_long_runs(long_runs),
           'inproc': _inprocess_runs(maze_seeds), 'sizes': sizes}
    try:
        out['step_path'] = inprocess_step_path()
    except Exception as err:                                  # pragma: no cover
        out['step_path'] = {'skipped': repr(err)}
    if trace:
        log('[bench] ros: traced run')
        out['trace'] = ros_trace_run()
    if profile:
        log('[bench] ros: py-spy run')
        out['profile'] = ros_profile_run()
    for key, *_ in LONG_VARIANTS:
        got = [r['moves_per_s'] for r in out[key] if r.get('ok') and r.get('moves_per_s')]
        out['moves_per_s' if key == 'long' else f'{key}_moves_per_s'] = (
            float(np.median(got)) if got else None)
    out['bound_moves_per_s'] = 1e3 / rtt['median_ms']
    out['of_bound'] = (out['moves_per_s'] / out['bound_moves_per_s']
                       if out['moves_per_s'] else None)
    return out


def _long_runs(long_runs: int) -> dict:
    """``long_runs`` rounds of every LONG_VARIANTS run of the long policy on maze 0."""
    out = {key: [] for key, *_ in LONG_VARIANTS}
    rec_dir = tempfile.mkdtemp(prefix='cml_maze_bench_rec_')
    mcap = os.path.join(rec_dir, 'run.mcap')
    record = ('-m', 'cml_maze_ros.cli', 'record', '--overwrite', '--out', mcap)
    try:
        for _ in range(long_runs):
            for key, executor, view, args, recorded in LONG_VARIANTS:
                run = ros_episode(0, timeout=60.0, policy=LONG_POLICY, launcher_args=args,
                                  **({'command': record} if recorded else {}))
                if recorded:
                    run['mcap_kib'] = os.path.getsize(mcap) / 1024
                run['executor'], run['view'] = executor, view
                out[key].append(run)
    finally:
        shutil.rmtree(rec_dir, ignore_errors=True)
    return out


def _inprocess_runs(maze_seeds) -> list:
    """The same mazes in one process (Agent.run): moves and seconds."""
    inproc = []
    for s in maze_seeds:
        agent = Agent(generate_paper_maze(s), AgentConfig())
        t0 = time.perf_counter()
        r = agent.run('k t h')
        inproc.append({'moves': r.moves, 's': time.perf_counter() - t0})
    return inproc


def ros_markdown(R: dict) -> str:
    if 'skipped' in R:
        return f'Skipped: {R["skipped"]}.'
    rtt = R['rtt']
    rows = []
    longs = [run for key, *_ in LONG_VARIANTS for run in R.get(key, [])]
    for run, ip in zip(R['runs'] + longs, R['inproc'] + [None] * len(longs)):
        setup = f'{run.get("executor", "single")} / {run.get("view", "plain")}'
        if not run.get('ok'):
            rows.append([run['maze_seed'], setup, run.get('goals', ''), 'FAILED',
                         run.get('reason', f'rc {run.get("rc")}'), '', '', '', '', ''])
            continue
        rows.append([run['maze_seed'], setup, run['goals'], run['moves'], f'{run["run_s"]:.3f}',
                     f'{run["moves_per_s"]:.0f}', f'{run["ms_per_move"]:.2f}',
                     f'{run["ms_per_move"] / rtt["median_ms"]:.1f}',
                     f'{ip["moves"] / ip["s"]:.0f}' if ip else '',
                     f'{run["startup_s"]:.1f} / {run["wall_s"]:.1f}'])
    t = md_table(['maze seed', 'executor / view', 'goals', 'moves', 'run s (first status -> complete)',
                  'moves/s (the graph)',
                  'ms per move', 'DDS round trips per move', 'moves/s in-process',
                  'first status / launcher wall s'], rows)
    each = '; '.join(f'`{ex}` executor: median {r["median_ms"]:.3f} ms, p95 {r["p95_ms"]:.3f} ms, '
                     f'min {r["min_ms"]:.3f} ms' for ex, r in R.get('rtts', {'single': rtt}).items())
    head = (f'DDS round trip (rclpy, std_msgs/String of {R["sizes"]["move_result"]} bytes = one '
            f'`move_result`, reliable, two processes, localhost, {rtt["n"]} pings; both ends spin '
            f'the same executor): {each}. A move needs one such round trip (`move` out, '
            '`move_result` back), so the bound is the faster median, '
            f'**{R["bound_moves_per_s"]:.0f} moves/s**. The long runs (24 goals, nodes on the '
            'default `events` executor, launcher listening to status only) make '
            f'**{fmt(R.get("moves_per_s"), ".0f")} moves/s** (median), '
            f'**{fmt((R.get("of_bound") or 0) * 100, ".0f")} %** of the bound; the same runs with '
            f'`-p executor:=single` make {fmt(R.get("long_single_moves_per_s"), ".0f")} moves/s, and with '
            f'the launcher\'s plain view drawing the path {fmt(R.get("long_view_moves_per_s"), ".0f")} '
            'moves/s. Without the standard topics (`-p standard_topics:=false`: no occupancy, '
            'pose_stamped, path, planned_path, markers: built only while someone subscribes) '
            f'the same runs make {fmt(R.get("long_nostd_moves_per_s"), ".0f")} moves/s, and '
            'recorded by `cml-maze record` (a subscriber on every topic) '
            f'{fmt(R.get("long_rec_moves_per_s"), ".0f")} moves/s'
            + (f' ({R["long_rec"][0]["mcap_kib"]:.0f} KiB of MCAP per run)'
               if R.get('long_rec') and 'mcap_kib' in R['long_rec'][0] else '')
            + '. The four nodes in one process on one executor (`launch --compose`) make '
            f'{fmt(R.get("long_compose_moves_per_s"), ".0f")} moves/s, '
            f'{fmt((R.get("long_compose_moves_per_s") or 0) / R["bound_moves_per_s"] * 100, ".0f")} % '
            'of the bound.\n\n')
    parts = [head + t]
    sp = R.get('step_path')
    if sp and 'skipped' not in sp:
        parts.append(f'Python work of one move without DDS (real node objects in one process, '
                     f'{sp["n"]} moves): grid_planner step + `move` publish {sp["grid_step_us"]:.0f} µs, '
                     f'maze_sim `on_move` (move, touch, 3 publishes) {sp["maze_sim_us"]:.0f} µs, '
                     f'grid_planner `on_result` {sp["grid_result_us"]:.0f} µs: **{sp["total_us"]:.0f} µs** '
                     'per move in all.')
    if R.get('trace'):
        parts.append(trace_markdown(R['trace']))
    if R.get('profile'):
        parts.append(profile_markdown(R['profile']))
    return '\n\n'.join(parts)
