"""Where a move's time goes in the ROS graph: per-process traces of publishes and callbacks
(no node file changed for it) and a py-spy profile of the four node processes."""
from __future__ import annotations

import functools
import os
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from .common import fmt, md_table
from .ros_runs import LONG_POLICY, graph_env, ros_episode

# The step path is traced in the node processes by a sitecustomize module on PYTHONPATH
# (written to a temporary folder by ros_trace_run; active only with CML_BENCH_TRACE set):
# it timestamps every rclpy publish (start, end) and every subscription callback (start,
# end) with time.monotonic(), which is one clock for all processes of the machine, and
# writes them at exit. No node file is changed for it.
_TRACE_SITECUSTOMIZE = r'''
import os
if os.environ.get('CML_BENCH_TRACE'):
    try:
        import atexit, sys, time
        import rclpy.node, rclpy.publisher
    except ImportError:
        pass
    else:
        _events, _mono = [], time.monotonic

        def _dump():
            mod = next((a for a in getattr(sys, 'orig_argv', sys.argv) if a.startswith('cml_maze_ros.')), 'other')
            path = os.path.join(os.environ['CML_BENCH_TRACE'], f'{mod}.{os.getpid()}.trace')
            with open(path, 'w') as fh:
                fh.write(f'# {mod}\n')
                fh.writelines(f'{t:.9f} {k} {topic}\n' for t, k, topic in _events)
        atexit.register(_dump)
        _publish = rclpy.publisher.Publisher.publish

        def publish(self, msg):
            _events.append((_mono(), 'pub', self.topic_name))
            try:
                return _publish(self, msg)
            finally:
                _events.append((_mono(), 'pubend', self.topic_name))
        rclpy.publisher.Publisher.publish = publish
        _create = rclpy.node.Node.create_subscription

        def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
            def traced(msg, _cb=callback, _topic=topic):
                _events.append((_mono(), 'cb', _topic))
                try:
                    return _cb(msg)
                finally:
                    _events.append((_mono(), 'end', _topic))
            return _create(self, msg_type, topic, traced, *args, **kwargs)
        rclpy.node.Node.create_subscription = create_subscription
'''


def read_traces(folder) -> dict:
    """{node: [(t, kind, topic)]} from the .trace files of a traced run."""
    out = {}
    for f in sorted(Path(folder).glob('*.trace')):
        lines = f.read_text(encoding='utf-8').splitlines()
        if not lines:
            continue
        node = lines[0].lstrip('# ').strip().rsplit('.', 1)[-1]
        events = []
        for line in lines[1:]:
            t, kind, topic = line.split(' ', 2)
            events.append((float(t), kind, topic.rsplit('/', 1)[-1]))
        out[node] = events
    return out


def segment_stats(x, intervals: int) -> dict:
    """Median, mean, p90 (ms) of one segment's durations, and its share per move."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {'median_ms': None, 'mean_ms': None, 'per_move_ms': 0.0, 'n': 0}
    return {'median_ms': float(np.median(x) * 1e3), 'mean_ms': float(x.mean() * 1e3),
            'p90_ms': float(np.percentile(x, 90) * 1e3), 'n': int(x.size),
            'per_move_ms': float(x.sum() / intervals * 1e3)}


def node_load(events, t0: float, t1: float, intervals: int) -> dict:
    """One process's callbacks, busy time, publishes and publish time per move, over the
    window [t0, t1] of ``intervals`` moves."""
    calls, busy, pubs, pub_s, start, pstart = Counter(), Counter(), Counter(), Counter(), {}, {}
    for t, kind, topic in events:
        if not t0 <= t <= t1:
            continue
        if kind == 'cb':
            start[topic] = t
            calls[topic] += 1
        elif kind == 'end' and topic in start:
            busy[topic] += t - start.pop(topic)
        elif kind == 'pub':
            pstart[topic] = t
            pubs[topic] += 1
        elif kind == 'pubend' and topic in pstart:
            pub_s[topic] += t - pstart.pop(topic)
    return {'callbacks': {k: v / intervals for k, v in calls.items()},
            'busy_ms': {k: v / intervals * 1e3 for k, v in busy.items()},
            'publishes': {k: v / intervals for k, v in pubs.items()},
            'publish_ms': {k: v / intervals * 1e3 for k, v in pub_s.items()}}


def analyse_trace(ev: dict) -> dict:
    """Cut each move into its four segments on the critical path and account for the rest.

    Per move i: grid_planner publishes move_i -> maze_sim's move callback starts (hop 1:
    publish + DDS + wake-up + rclpy take) -> maze_sim publishes move_result (its work) ->
    grid_planner's move_result callback starts (hop 2) -> grid_planner publishes move_i+1
    (its work, or the wait for a new grid_target after an arrival: the executive and
    object_planner round of a subgoal). Also callbacks, busy time and publishes per move
    in every process over the same window."""
    def times(node, kind, topic):
        return np.array([t for t, k, tp in ev.get(node, ()) if k == kind and tp == topic])
    gp_pub = times('grid_planner', 'pub', 'move')
    ms_cb = times('maze_sim', 'cb', 'move')
    ms_pub = times('maze_sim', 'pub', 'move_result')
    gp_cb = times('grid_planner', 'cb', 'move_result')
    gp_target = times('grid_planner', 'cb', 'grid_target')
    n = min(len(gp_pub), len(ms_cb), len(ms_pub), len(gp_cb))
    if n < 3:
        return {'moves': n}
    gp_pub, ms_cb, ms_pub, gp_cb = gp_pub[:n], ms_cb[:n], ms_pub[:n], gp_cb[:n]
    t0, t1 = gp_pub[0], gp_pub[-1]
    hop1, ms_work, hop2 = ms_cb - gp_pub, ms_pub - ms_cb, gp_cb - ms_pub
    gap = gp_pub[1:] - gp_cb[:-1]                        # result received -> next move sent
    # a gap with a grid_target callback inside it waited for the next subgoal
    waited = np.array([bool(((gp_target > a) & (gp_target < b)).any())
                       for a, b in zip(gp_cb[:-1], gp_pub[1:])])
    per_move = (t1 - t0) / (n - 1)

    segments = {'hop1': hop1[:-1], 'maze_sim': ms_work[:-1], 'hop2': hop2[:-1],
                'grid_planner': gap[~waited], 'subgoal_wait': gap[waited]}
    segments = {k: segment_stats(v, n - 1) for k, v in segments.items()}
    nodes = {node: node_load(events, t0, t1, n - 1) for node, events in ev.items()}
    return {'moves': n, 'ms_per_move': per_move * 1e3, 'segments': segments,
            'subgoal_waits': int(waited.sum()), 'nodes': nodes}


def ros_trace_run(maze_seed: int = 0, policy: str = LONG_POLICY) -> dict:
    """One long launcher run with the tracing sitecustomize on PYTHONPATH."""
    import tempfile
    with tempfile.TemporaryDirectory(prefix='cml_bench_trace_') as tmp:
        hook, out = Path(tmp) / 'hook', Path(tmp) / 'trace'
        hook.mkdir()
        out.mkdir()
        (hook / 'sitecustomize.py').write_text(_TRACE_SITECUSTOMIZE, encoding='utf-8')
        env = graph_env()
        extra = {'CML_BENCH_TRACE': str(out),
                 'PYTHONPATH': os.pathsep.join([str(hook), env['PYTHONPATH']])}
        run = ros_episode(maze_seed, timeout=60.0, policy=policy, env_extra=extra,
                          launcher_args=('--view', 'none'))
        trace = analyse_trace(read_traces(out))
    trace['run'] = run
    return trace


def _pyspy() -> str | None:
    import shutil
    exe = Path(sys.executable).with_name('py-spy')
    return str(exe) if exe.exists() else shutil.which('py-spy')


@functools.lru_cache(maxsize=None)
def node_spin_frame() -> str:
    """The py-spy frame of the nodes' ``executor.spin_once(...)`` line (nodes/common.py). With
    the C++ EventsExecutor py-spy sees no deeper Python frame while it waits, so samples that
    end here are the wait plus the executor's own C++ work (take, deserialise, dispatch)."""
    try:
        import inspect
        from ..ros.nodes import common
        lines, first = inspect.getsourcelines(common.spin)
        k = next(i for i, line in enumerate(lines) if 'executor.spin_once(' in line)
        return f'spin (cml_maze_ros/ros/nodes/common.py:{first + k})'
    except Exception:                                         # pragma: no cover
        return 'spin (cml_maze_ros/ros/nodes/common.py:?)'


@functools.lru_cache(maxsize=None)
def rcl_wait_frame() -> str:
    """The py-spy frame of rclpy's blocking ``wait_set.wait(...)`` line (idle time)."""
    try:
        import inspect
        import rclpy.executors as ex
        lines, first = inspect.getsourcelines(ex.Executor._wait_for_ready_callbacks)
        k = next(i for i, line in enumerate(lines) if 'wait_set.wait(' in line)
        return f'Executor._wait_for_ready_callbacks (rclpy/executors.py:{first + k})'
    except Exception:                                         # pragma: no cover
        return 'Executor._wait_for_ready_callbacks (rclpy/executors.py:?)'


PROFILE_CATEGORIES = (
    # (category, test on a frame 'function (file:line)'), first match from the leaf up wins
    ('wait (rcl_wait: idle until a message)', lambda f: f == rcl_wait_frame()),
    ('wait + C++ EventsExecutor (idle, take, dispatch)',
     lambda f: f.startswith('spin (') and f.endswith(node_spin_frame()[len('spin ('):])),
    ('publish (rclpy + DDS write)', lambda f: f.startswith('Publisher.publish (rclpy/')),
    ('message <-> numpy/JSON (ros_io)', lambda f: 'cml_maze_ros/ros/ros_io.py' in f),
    ('core compute (cml_maze_ros/core)', lambda f: 'cml_maze_ros/core/' in f),
    ('node callback code (cml_maze_ros/ros/nodes)', lambda f: 'cml_maze_ros/ros/nodes/' in f and 'common.py' not in f),
    ('rclpy executor (wait set, take, tasks)', lambda f: 'rclpy/' in f),
)


@functools.lru_cache(maxsize=None)
def _classify_frame(frame: str) -> str | None:
    return next((name for name, test in PROFILE_CATEGORIES if test(frame)), None)


def classify_stack(frames) -> str:
    """Category of one sampled stack (outermost first), judged from the leaf upwards."""
    for frame in reversed(frames):
        name = _classify_frame(frame)
        if name:
            return name
    return 'other (Python, numpy, json)'


def aggregate_pyspy(raw_text: str) -> dict:
    """py-spy --format raw (collapsed stacks, with --subprocesses and --idle): per node, the
    samples taken while it spins (start-up and imports left out), split into categories."""
    out = {}
    spin_line = node_spin_frame()[len('spin ('):]
    for line in raw_text.splitlines():
        stack, _, count = line.rpartition(' ')
        if not stack or not count.isdigit():
            continue
        frames = stack.split(';')
        node = next((f.split('cml_maze_ros.ros.nodes.')[1].split(' ')[0].split('"')[0]
                     for f in frames[:3] if 'cml_maze_ros.ros.nodes.' in f), None)
        if node is None or not any(f.startswith('spin (rclpy/') or
                                   (f.startswith('spin (') and f.endswith(spin_line)) for f in frames):
            continue
        cat = classify_stack(frames)
        rec = out.setdefault(node, Counter())
        rec[cat] += int(count)
    return {k: dict(v) for k, v in out.items()}


def ros_profile_run(maze_seed: int = 0, policy: str = LONG_POLICY, rate: int = 250) -> dict:
    """One long launcher run under py-spy (all four node processes, idle included)."""
    exe = _pyspy()
    if exe is None:
        return {'skipped': 'py-spy not installed (pip install -r requirements.txt)'}
    import tempfile
    with tempfile.TemporaryDirectory(prefix='cml_bench_pyspy_') as tmp:
        raw = Path(tmp) / 'profile.txt'
        prefix = [exe, 'record', '--subprocesses', '--idle', '--nonblocking', '--rate', str(rate),
                  '--format', 'raw', '--output', str(raw), '--']
        run = ros_episode(maze_seed, timeout=60.0, policy=policy, prefix=prefix,
                          launcher_args=('--view', 'none'))
        if not raw.exists():
            return {'skipped': 'py-spy wrote no profile (needs ptrace permission)', 'run': run}
        prof = aggregate_pyspy(raw.read_text(encoding='utf-8'))
    return {'run': run, 'rate': rate, 'nodes': prof}


SEGMENT_LABELS = {
    'hop1': 'hop 1: grid_planner publishes `move` -> maze_sim callback starts',
    'maze_sim': 'maze_sim: move callback start -> `move_result` published',
    'hop2': 'hop 2: maze_sim publishes `move_result` -> grid_planner callback starts',
    'grid_planner': 'grid_planner: `move_result` callback -> next `move` published',
    'subgoal_wait': 'arrivals: `move_result` -> next `move` via the executive\'s `grid_target`',
}


def trace_markdown(T: dict) -> str:
    if T.get('moves', 0) < 3 or 'segments' not in T:
        return f'Trace: too few moves traced ({T.get("moves", 0)}); run: {T.get("run")}.'
    rows = []
    total = T['ms_per_move']
    for key, label in SEGMENT_LABELS.items():
        s = T['segments'][key]
        rows.append([label, s['n'], fmt(s['median_ms'], '.3f'), fmt(s['mean_ms'], '.3f'),
                     f'{s["per_move_ms"]:.3f}', f'{s["per_move_ms"] / total * 100:.0f} %'])
    t1 = md_table(['segment of the critical path', 'count', 'median ms', 'mean ms', 'ms per move',
                   'share'], rows)
    rows = []
    for node in ('grid_planner', 'maze_sim', 'executive', 'object_planner', 'launcher'):
        rec = T['nodes'].get(node)
        if not rec:
            continue
        cbs = ', '.join(f'{k} {v:.2f}' for k, v in sorted(rec['callbacks'].items()))
        busy = sum(rec['busy_ms'].values())
        pubs = ', '.join(f'{k} {v:.2f}' for k, v in sorted(rec['publishes'].items()))
        pub_ms = sum(rec['publish_ms'].values())
        rows.append([node, cbs or '-', f'{busy:.3f}', pubs or '-', f'{pub_ms:.3f}'])
    t2 = md_table(['process', 'callbacks per move', 'ms in callbacks per move', 'publishes per move',
                   'ms in publish per move'], rows)
    run = T.get('run') or {}
    if not run.get('ok', True):
        t2 += (f'\n\n**This traced run did not complete** ({run.get("reason")}, launcher rc '
               f'{run.get("rc")}); the table covers the {T["moves"]} moves it made.')
    seg = T['segments']
    hops = seg['hop1']['per_move_ms'] + seg['hop2']['per_move_ms']
    work = seg['maze_sim']['per_move_ms'] + seg['grid_planner']['per_move_ms']
    arr = seg['subgoal_wait']['per_move_ms']
    words = (f'Where the time of a move goes: **{hops / total * 100:.0f} %** in the two DDS hops of '
             f'the move round trip ({hops:.2f} ms per move, against {total:.2f} ms in all), '
             f'**{arr / total * 100:.0f} %** in the arrivals at objects ({T["subgoal_waits"]} of '
             f'{T["moves"]} moves wait for the next `grid_target`, '
             f'{fmt(seg["subgoal_wait"]["median_ms"], ".1f")} ms each: the executive sees the '
             'arrival on `move_result` and sends the target at once, as it asked object_planner '
             'for that subgoal a leg ahead), and '
             f'**{work / total * 100:.0f} %** in the two nodes\' own work on the path. A hop costs more '
             'than half the bare round trip because every move also fans out off the critical '
             'path (move_result to the executive, pose and touch from maze_sim), and those '
             'wake-ups and publishes compete for the same two cores.')
    return (f'Traced run ({T["moves"]} moves, {total:.2f} ms per move with tracing on):\n\n' + t1
            + '\n\n' + t2 + '\n\n' + words)


def profile_markdown(P: dict) -> str:
    if 'skipped' in P:
        return f'py-spy profile skipped: {P["skipped"]}.'
    cats = [c for c, _ in PROFILE_CATEGORIES] + ['other (Python, numpy, json)']
    nodes = [n for n in ('grid_planner', 'maze_sim', 'executive', 'object_planner') if n in P['nodes']]
    rows = []
    for cat in cats:
        row = [cat]
        for n in nodes:
            tot = sum(P['nodes'][n].values()) or 1
            row.append(f'{P["nodes"][n].get(cat, 0) / tot * 100:.1f} %')
        rows.append(row)
    rows.append(['samples while spinning'] + [str(sum(P['nodes'][n].values())) for n in nodes])
    run = P.get('run', {})
    if not run.get('ok'):
        return (f'py-spy profile: the profiled run did not complete ({run.get("reason")}, launcher rc '
                f'{run.get("rc")}); no table.')
    return (f'py-spy (`py-spy record --subprocesses --idle --nonblocking --rate {P["rate"]}`) over one '
            f'run of {run.get("moves", "?")} moves ({fmt(run.get("moves_per_s"), ".0f")} moves/s under the '
            'profiler); share of each process\'s wall time after start-up:\n\n'
            + md_table(['where'] + nodes, rows))
