"""Section explore_graph: ``knowledge: explore`` in the node graph against the in-process
agent, moves and time.

For each case (kind, size, seed, view radius) it runs ``explore_policies`` in-process on
the maze ("k t h", then "t k h") and the graph (``python -m cml_maze_ros.ros.launcher
--knowledge explore ...`` with a fresh state_dir, then ``cml-maze policy t k h`` after the
first "complete"), and reports success / moves / exploring moves of both policies on both
sides, whether they match, and the graph's seconds from policy_accepted to complete. The
cases named in ``nostate`` run the graph once more without a state_dir (maze_sim then saves
nothing each move). Each run has its own ROS domain. Needs rclpy (skipped with a note
otherwise).
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time

from ..core.explore import explore_policies
from ..core.hierarchy import AgentConfig
from ..core.kinds import generate_maze
from ..ros.supervisor import stop_process
from .common import REPO_ROOT, md_table
from .ros_runs import graph_env, ros_available

CASES = (('paper', '10x20', 0, 0), ('paper', '10x20', 1, 2), ('paper', '10x20', 2, 3),
         ('rooms', '10x20', 4, 3), ('braid', '10x20', 5, 2), ('labyrinth', '21x41', 3, 3),
         ('rooms', '21x41', 1, 3), ('braid', '21x41', 2, 0))
NOSTATE = (0, 5)                  # the cases also run without a state_dir
POLICIES = ('k t h', 't k h')
LAUNCH_TIMEOUT = 300


def _body(line: str) -> dict:
    """The JSON of a '[status] STATE {...}' line (when it does not parse: the line itself,
    under 'unparsed', so that a row that does not match shows what was printed)."""
    try:
        return json.loads(line.split(' ', 2)[2])
    except (IndexError, ValueError):
        return {'unparsed': line[:300]}


def _launch(kind, size, seed, radius, state: str) -> tuple:
    """One launcher run, the second policy sent after the first ends; returns
    (policy_accepted statuses, [(state, status)] of complete/failed)."""
    env = graph_env()
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cml_maze_ros.ros.launcher', '--knowledge', 'explore',
         '--view-radius', str(radius), '--kind', kind, '--size', size, '--seed', str(seed),
         '--view', 'none', '--timeout', str(LAUNCH_TIMEOUT), '-p', f'state_dir:={state}',
         '-p', 'wait_for_listener:=0.0'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
        env=env, cwd=REPO_ROOT, start_new_session=True)
    accepted, done, policy = [], [], None
    try:
        for line in proc.stdout:
            if line.startswith('[status] policy_accepted'):
                accepted.append(_body(line))
            elif line.startswith(('[status] complete', '[status] failed')):
                done.append((line.split()[1], _body(line)))
                if len(done) == len(POLICIES):
                    break
                policy = subprocess.Popen(
                    [sys.executable, '-m', 'cml_maze_ros.cli', 'policy', *POLICIES[1].split(),
                     '--wait', '15'], env=env, cwd=REPO_ROOT,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    finally:
        stop_process(proc)
        if policy is not None:
            policy.wait(timeout=30)
    return accepted, done


def _graph_run(kind, size, seed, radius, with_state: bool) -> dict:
    if not with_state:
        accepted, done = _launch(kind, size, seed, radius, "''")
    else:
        with tempfile.TemporaryDirectory(prefix='cml-explore-state-') as state:
            accepted, done = _launch(kind, size, seed, radius, state)
    out = {'runs': [(s == 'complete', d.get('policy_moves'), d.get('explore_moves')) for s, d in done],
            'policy_s': [round(d['stamp'] - a['stamp'], 2) for (_, d), a in zip(done, accepted)
                         if 'stamp' in d and 'stamp' in a]}
    unparsed = [d['unparsed'] for _, d in done if 'unparsed' in d]
    if unparsed:
        out['unparsed'] = unparsed
    return out


def explore_graph_case(kind: str, size: str, seed: int, radius: int, nostate: bool = False) -> dict:
    maze = generate_maze(kind, *map(int, size.split('x')), seed, None)
    t = time.perf_counter()
    _, expected = explore_policies(maze, list(POLICIES), radius, AgentConfig())
    core_s = time.perf_counter() - t
    core = [(r.success, r.moves, r.explore_moves) for r in expected]
    graph = _graph_run(kind, size, seed, radius, True)
    out = {'maze': f'{kind} {size} seed {seed}', 'view_radius': radius, 'core': core,
           'graph': graph['runs'], 'match': core == graph['runs'], 'core_s': round(core_s, 2),
           'graph_policy_s': graph['policy_s'], **({'unparsed': graph['unparsed']}
                                                   if 'unparsed' in graph else {})}
    if nostate:
        bare = _graph_run(kind, size, seed, radius, False)
        out.update(nostate_graph=bare['runs'], nostate_match=core == bare['runs'],
                   nostate_policy_s=bare['policy_s'])
    return out


def explore_graph_bench(cases=CASES, nostate=NOSTATE) -> dict:
    why = ros_available()
    if why:
        return {'skipped': why}
    t0 = time.perf_counter()
    rows = [explore_graph_case(*case, nostate=i in nostate) for i, case in enumerate(cases)]
    return {'rows': rows, 'seconds': time.perf_counter() - t0}


def _moves(run) -> str:
    ok, moves, explore = run
    return f'{moves} ({explore})' + ('' if ok else ' failed')


def _times(r) -> str:
    s = ' / '.join(f'{x:.1f}' for x in r['graph_policy_s'])
    if 'nostate_policy_s' in r:
        s += ' (' + ' / '.join(f'{x:.1f}' for x in r['nostate_policy_s']) + ' without state_dir)'
    return s


def explore_graph_markdown(X: dict) -> str:
    if 'skipped' in X:
        return f'Skipped: {X["skipped"]}'
    head = ('`cml-maze launch --knowledge explore --kind K --size S --seed N --view-radius R` '
            'with a `state_dir`, then `cml-maze policy t k h`, against `explore_policies` '
            'in-process on the same maze; graph times from the `policy_accepted` to the '
            f'`complete` status. Section {X["seconds"]:.0f} s.')
    rows = []
    for r in X['rows']:
        core = r['core'] + [(False, None, None)] * (len(POLICIES) - len(r['core']))
        same = r['match'] and r.get('nostate_match', True)
        graph = '; '.join(_moves(g) for g in r['graph'])
        rows.append([r['maze'], r['view_radius'], _moves(core[0]), _moves(core[1]),
                     'yes' if same else f'**NO** (graph: {graph or "nothing"})', _times(r),
                     f'{r["core_s"]:.2f}'])
    return head + '\n\n' + md_table(
        ['maze', 'view radius', 'k t h: moves (exploring)', 't k h after it', 'graph = in-process',
         'graph k t h / t k h (s)', 'in-process, both (s)'], rows)
