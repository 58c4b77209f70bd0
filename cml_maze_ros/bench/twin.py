"""Section twin: the same runs through both buses, the in-process core and the node graph,
and how often they agree exactly.

Modes (``--twin-modes``, default all):

* **given**: ``Agent(maze, AgentConfig()).run('k t h')`` (what ``cml-maze solve`` runs)
  against ``python -m cml_maze_ros.ros.launcher --kind K --size RxC --seed N --policy 'k t h'
  --json --exit-on-complete`` on the paper maze (10x20) and every generated kind of
  core/kinds.KINDS (21x41); a case agrees when success, moves and the path are the same.
* **door**: a door closed mid-run. Not run: the launcher has no way to script a door
  closure at a given move. The graph tests (test/graph/test_node_graph.py) publish
  ``close_door`` from a listener once ``goal_reached`` is heard, so the move it lands on
  depends on DDS and scheduling timing, and bench/ros_runs.py has no such run; an exact
  comparison with an in-process ``close_door`` at a fixed move would not be a fair one.
* **explore**: ``explore_policies(maze, ['k t h', 't k'], 3, AgentConfig())`` (``cml-maze
  solve --knowledge explore --view-radius 3 --policy 'k t h' --policy 't k'``) against the
  launcher with ``--knowledge explore --view-radius 3 --policy 'k t h' --policy 't k'
  --json``; a case agrees when success, moves and path of both policies are the same.
* **minigrid**: one env per family (minigrid_graph.sample), full view: the in-process
  episode (minigrid_graph.in_process, ``cml-maze minigrid``) against the real launcher
  (minigrid_graph.graph, ``-p world:=minigrid:ENV -p world_seed:=S -p policy:=mission``);
  a case agrees when success and Minigrid steps are the same; a mismatch also names what
  minigrid_graph.twin (run_graph_semantics, the graph's steps in one process) gives, which
  tells a graph that strays from its own semantics from semantics that differ from the
  in-process episode. An env that both sides refuse (the in-process run says why, the
  launcher runs nothing) is listed, not counted.

Each launcher run has a ROS domain of its own (minigrid_graph.launch). Seeds from 200 by
default (the tests use 0-6 and 100-102). Needs rclpy (skipped with a note otherwise); the
minigrid mode needs the minigrid package.
"""
from __future__ import annotations

import json
import sys
import time

from ..core.kinds import KINDS
from .common import log, md_table
from .minigrid_graph import graph as minigrid_launch
from .minigrid_graph import in_process as minigrid_in_process
from .minigrid_graph import launch, sample
from .minigrid_graph import twin as minigrid_semantics
from .ros_runs import ros_available

MODES = ('given', 'door', 'explore', 'minigrid')
SEED0 = 200
GIVEN_POLICY = 'k t h'
EXPLORE_POLICIES = ('k t h', 't k')
EXPLORE_RADIUS = 3
PAPER_SIZE, KIND_SIZE = '10x20', '21x41'
LAUNCH_TIMEOUT = 240              # s per launcher run
MG_TIMEOUT = 60.0
DOOR_SKIPPED = ('the launcher cannot script a door closure at a given move; the graph tests '
                'close one from a listener after goal_reached, at a move that depends on DDS '
                'timing, and bench/ros_runs.py has no such run, so there is no exact '
                'in-process twin to compare with')


def maze_size(kind: str) -> str:
    return PAPER_SIZE if kind == 'paper' else KIND_SIZE


def _maze(kind: str, seed: int):
    from ..core.kinds import generate_maze, parse_size
    return generate_maze(kind, *parse_size(maze_size(kind)), seed, None)


def _run_json(r) -> dict:
    return {'success': bool(r.success), 'moves': int(r.moves), 'path': [list(c) for c in r.path]}


def graph_json(maze_args: list, policies, extra=(), timeout: float = LAUNCH_TIMEOUT) -> dict:
    """One launcher run with ``--json --exit-on-complete``: its JSON lines (one per policy),
    exit code and seconds."""
    cmd = [sys.executable, '-m', 'cml_maze_ros.ros.launcher', *maze_args, *extra,
           *[a for p in policies for a in ('--policy', p)], '--json', '--exit-on-complete',
           '--view', 'none', '--quiet-status', '--output', 'null', '--timeout', str(int(timeout))]
    t0 = time.monotonic()
    rc, text = launch(cmd, timeout)
    lines = []
    for line in text.splitlines():
        if line.startswith('{'):
            try:
                lines.append(json.loads(line))
            except ValueError:
                pass
    last = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith('{')][-1:]
    return {'rc': rc, 'lines': lines, 'seconds': time.monotonic() - t0,
            'tail': last[0][:200] if last else ''}


def _first_diff(a: list, b: list):
    """The first index where two paths differ (None: the same)."""
    for i, (x, y) in enumerate(zip(a, b)):
        if list(x) != list(y):
            return i
    return None if len(a) == len(b) else min(len(a), len(b))


def _compare(core: list, graph: list) -> tuple:
    """(exact, per-policy notes) for success, moves and path of each policy."""
    notes, exact = [], len(core) == len(graph)
    for c, g in zip(core, graph):
        diff = _first_diff(c['path'], [list(x) for x in g.get('path', [])])
        same = c['success'] == bool(g.get('success')) and c['moves'] == g.get('moves') \
            and diff is None
        exact = exact and same
        notes.append(None if diff is None else diff)
    return exact, notes


def _maze_case(mode: str, kind: str, seed: int, core_runs, policies, extra=()) -> dict:
    t0 = time.monotonic()
    core = [_run_json(r) for r in core_runs()]
    core_s = time.monotonic() - t0
    g = graph_json(['--kind', kind, '--size', maze_size(kind), '--seed', str(seed)], policies, extra)
    graph = [{'success': bool(x.get('success')), 'moves': x.get('moves'), 'path': x.get('path', []),
              'reason': x.get('reason', '')} for x in g['lines']]
    exact, diffs = _compare(core, graph)
    case = f'{kind} {maze_size(kind)} seed {seed}'
    if not exact:
        log(f'[bench] twin {mode} {case}: MISMATCH in-process {[c["moves"] for c in core]} '
            f'graph {[x["moves"] for x in graph]} (rc {g["rc"]})')
    return {'case': case, 'exact': exact, 'policies': list(policies),
            'inproc': [{'success': c['success'], 'moves': c['moves'], 'path_len': len(c['path'])}
                       for c in core],
            'graph': [{'success': x['success'], 'moves': x['moves'], 'path_len': len(x['path']),
                       'reason': x['reason']} for x in graph],
            'path_diff': diffs, 'rc': g['rc'], 'tail': '' if exact else g['tail'],
            'inproc_s': round(core_s, 3), 'graph_s': round(g['seconds'], 2)}


def given_case(kind: str, seed: int) -> dict:
    from ..core.hierarchy import Agent, AgentConfig
    return _maze_case('given', kind, seed,
                      lambda: [Agent(_maze(kind, seed), AgentConfig()).run(GIVEN_POLICY)],
                      (GIVEN_POLICY,))


def explore_case(kind: str, seed: int, radius: int = EXPLORE_RADIUS) -> dict:
    from ..core.explore import explore_policies
    from ..core.hierarchy import AgentConfig
    return _maze_case('explore', kind, seed,
                      lambda: explore_policies(_maze(kind, seed), list(EXPLORE_POLICIES), radius,
                                               AgentConfig())[1],
                      EXPLORE_POLICIES, ('--knowledge', 'explore', '--view-radius', str(radius)))


def minigrid_case(env_id: str, seed: int, timeout: float = MG_TIMEOUT) -> dict:
    inproc = minigrid_in_process(env_id, seed)
    graph = minigrid_launch(env_id, seed, timeout)
    semantics = minigrid_semantics(env_id, seed)      # the graph's steps in one process
    exact = (inproc['success'], inproc['steps']) == (graph['success'], graph['steps'])
    refused = (str(inproc.get('reason', '')).startswith('refused')
               and not graph['success'] and graph['steps'] == 0)
    if not exact:
        log(f'[bench] twin minigrid {env_id} seed {seed}: MISMATCH in-process '
            f'{inproc["success"]}/{inproc["steps"]} graph {graph["success"]}/{graph["steps"]}')
    return {'case': f'{env_id} seed {seed}', 'exact': exact, 'refused': refused,
            'inproc': {k: inproc[k] for k in ('success', 'steps', 'reason')},
            'graph': {k: graph[k] for k in ('success', 'steps', 'rc', 'reason')},
            'semantics': {k: semantics[k] for k in ('success', 'steps')},
            'inproc_s': round(inproc['seconds'], 3), 'graph_s': round(graph['seconds'], 2)}


def _summary(rows: list, seconds: float) -> dict:
    counted = [r for r in rows if not r.get('refused')]
    n, m = len(counted), sum(r['exact'] for r in counted)
    return {'cases': n, 'exact': m, 'rate': m / n if n else None, 'rows': rows,
            'refused': [r['case'] for r in rows if r.get('refused')], 'seconds': seconds}


def twin_bench(modes=MODES, seeds=(SEED0,), given_kinds=KINDS, explore_kinds=KINDS,
               explore_seeds=None, mg_envs=None, mg_seeds=None, radius: int = EXPLORE_RADIUS,
               mg_timeout: float = MG_TIMEOUT) -> dict:
    """``modes`` of MODES on ``seeds`` (explore: ``explore_seeds``, minigrid: ``mg_seeds``,
    default ``seeds``); minigrid on the first ``mg_envs`` of sample() (None: all)."""
    why = ros_available()
    if why:
        return {'skipped': why}
    t_all, out = time.perf_counter(), {'modes': {}, 'order': list(modes)}
    for mode in modes:
        t0, rows = time.perf_counter(), None
        if mode == 'door':
            out['modes'][mode] = {'skipped': DOOR_SKIPPED}
            continue
        if mode == 'given':
            rows = [given_case(k, s) for k in given_kinds for s in seeds]
        elif mode == 'explore':
            rows = [explore_case(k, s, radius) for k in explore_kinds
                    for s in (explore_seeds or seeds)]
        elif mode == 'minigrid':
            try:
                import minigrid  # noqa: F401
            except ImportError as err:
                out['modes'][mode] = {'skipped': f'minigrid not importable: {err}'}
                continue
            rows = [minigrid_case(e, s, mg_timeout) for e in sample()[:mg_envs]
                    for s in (mg_seeds or seeds)]
        else:
            raise ValueError(f'unknown twin mode {mode!r}: choose from {", ".join(MODES)}')
        out['modes'][mode] = _summary(rows, time.perf_counter() - t0)
        S = out['modes'][mode]
        log(f'[bench] twin {mode}: {S["exact"]} of {S["cases"]} exact '
            f'({S["seconds"]:.0f} s)')
    out['seconds'] = time.perf_counter() - t_all
    out['radius'] = radius
    return out


def parse_modes(text: str | None) -> tuple:
    """``--twin-modes``: a comma-separated subset of MODES (None or '': all)."""
    if not text or not text.strip():
        return MODES
    modes = tuple(m.strip() for m in text.split(',') if m.strip())
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise ValueError(f'unknown mode(s) {", ".join(bad)}: choose from {", ".join(MODES)}')
    return modes


_COMPARED = {'given': 'success, moves, path', 'explore': 'success, moves, path of both policies',
             'minigrid': 'success, Minigrid steps', 'door': '-'}


def _rate(S) -> str:
    return '-' if S.get('rate') is None else f'{S["rate"]:.3f}'


def _maze_mismatch(r) -> str:
    core = ' / '.join(f'{c["moves"]}' + ('' if c['success'] else ' failed') for c in r['inproc'])
    graph = ' / '.join(f'{g["moves"]}' + ('' if g['success'] else ' failed') for g in r['graph'])
    diffs = [f'{p!r}: path differs from cell {d}' for p, d in zip(r['policies'], r['path_diff'])
             if d is not None]
    extra = ('; ' + '; '.join(diffs)) if diffs else ''
    if len(r['graph']) != len(r['inproc']):
        extra += f'; graph gave {len(r["graph"])} of {len(r["inproc"])} results (rc {r["rc"]}: ' \
                 f'{r["tail"]})'
    return f'{r["case"]}: in-process {core} moves, graph {graph or "nothing"} moves{extra}'


def _mg_mismatch(r) -> str:
    p, g, t = r['inproc'], r['graph'], r.get('semantics')
    return (f'{r["case"]}: in-process {"solved" if p["success"] else "failed"} in {p["steps"]} '
            f'steps, graph {"solved" if g["success"] else "failed"} in {g["steps"]} steps'
            + (f' (graph: {g["reason"]})' if g['reason'] else '')
            + (f'; the graph\'s steps in one process (run_graph_semantics): '
               f'{"solved" if t["success"] else "failed"} in {t["steps"]} steps' if t else ''))


def twin_markdown(T: dict) -> str:
    if 'skipped' in T:
        return f'Skipped: {T["skipped"]}'
    head = ('The same runs in-process and through the node graph (the real launcher, four '
            'processes over DDS, `--json --exit-on-complete`, a ROS domain each). given: '
            f'`Agent(maze).run("{GIVEN_POLICY}")`; explore: `explore_policies` with '
            f'{" then ".join(repr(p) for p in EXPLORE_POLICIES)}, view radius {T["radius"]}; '
            'minigrid: `run_cml_episode` (full view) against `-p world:=minigrid:ENV`. '
            f'Section {T["seconds"]:.0f} s.')
    rows = []
    for mode in T['order']:
        S = T['modes'][mode]
        if 'skipped' in S:
            rows.append([mode, '-', '-', '-', 'skipped: ' + S['skipped'], '-'])
        else:
            rows.append([mode, S['cases'], S['exact'], _rate(S), _COMPARED[mode],
                         f'{S["seconds"]:.0f}'])
    out = [head, '', md_table(['mode', 'cases', 'exact matches', 'rate', 'compared', 's'], rows), '']
    for mode in T['order']:
        S = T['modes'][mode]
        if 'skipped' in S:
            continue
        bad = [r for r in S['rows'] if not r['exact'] and not r.get('refused')]
        what = _mg_mismatch if mode == 'minigrid' else _maze_mismatch
        if bad:
            out += [f'Mismatches, {mode}:', ''] + [f'- {what(r)}' for r in bad] + ['']
        else:
            out += [f'{mode}: no mismatch ({S["cases"]} case{"" if S["cases"] == 1 else "s"}: '
                    + ', '.join(r['case'] for r in S['rows'] if not r.get('refused')) + ').', '']
        if S.get('refused'):
            out += [f'{mode}: refused by both sides, not counted: {", ".join(S["refused"])}.', '']
    return '\n'.join(out).rstrip()
