"""Section kinds: the planner on every maze kind of core/kinds.py at several sizes.

Per kind and size: success, moves / BFS-optimal moves, the object graph C_O plans over
(landmarks, nodes, edges) and the map bundles, the time to build them (``Agent()``, and
``derive_graph`` alone), the run time per move; and, on labyrinths and fields, the time
from a goal change to the first grid move against a networkx A* replan on the same maze.
An exception inside the planner is a failure with its reason, never a crash of the bench.
"""
from __future__ import annotations

import re
import time
from collections import Counter

import numpy as np

from ..core.grid import shared_grid, tracker_inhibit
from ..core.hierarchy import Agent, AgentConfig, build_executive
from ..core.kinds import KINDS, generate_maze
from ..core.landmarks import derive_graph
from ..core.world import MOVES
from .common import TARGETS, fmt, grid_graph, manhattan, mark, md_table, per_call_us, progress, stats

KIND_SIZES = ((10, 20), (21, 41), (51, 101), (101, 101))
SEED0 = 1000                             # maze seeds SEED0, SEED0 + 1, ...
GOAL_CHANGE_KINDS = ('labyrinth', 'field')
GOAL_CHANGE_SIZES = ((51, 101), (101, 101))
TARGET_SIZE = (101, 101)                 # the build and goal-change targets are set here
POLICY = 'k t h'
_CELL = re.compile(r'\(\s*-?\d+\s*,\s*-?\d+\s*\)|-?\d+')


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def reason_key(text: str) -> str:
    """A failure reason without its cells and counts, so like failures count together."""
    return _CELL.sub('#', text.split(':')[0]).strip() or 'no reason given'


def kind_episode(kind: str, rows: int, cols: int, seed: int) -> dict:
    """One maze: build the agent (landmarks + C_O, timed), ``derive_graph`` alone (timed),
    run POLICY from home (timed). An exception is returned as the failure reason."""
    rec, stage = {'seed': seed, 'success': False}, 'generate_maze'
    try:
        maze = generate_maze(kind, rows, cols, seed)
        stage = 'Agent()'
        agent, rec['build_s'] = _timed(lambda: Agent(maze, AgentConfig()))
        graph = agent.graph
        rec.update(landmarks=len(graph.landmarks), nodes=len(graph.names), edges=len(graph.edges),
                   bundles=int(agent.map.vectors.shape[0]))
        stage = 'derive_graph'
        rec['derive_s'] = _timed(lambda: derive_graph(maze, agent.grid))[1]
        stage = 'Agent.run'
        result, rec['run_s'] = _timed(lambda: agent.run(POLICY))
    except Exception as err:                     # the planner may be mid-change: a failure
        rec['reason'] = f'{stage} raised {type(err).__name__}'
        rec['error'] = f'{type(err).__name__}: {err}'[:300]
        return rec
    rec.update(success=bool(result.success), moves=result.moves, optimal=result.optimal_moves,
               ratio=result.ratio)
    if not result.success:
        rec['reason'], rec['error'] = reason_key(result.reason), result.reason[:300]
    return rec


def _mean_max(recs, key) -> dict:
    s = stats(r[key] for r in recs if key in r)
    return {'mean': s['mean'], 'max': s['max']}


def summarise_kind(recs: list, kind: str, rows: int, cols: int, seconds: float) -> dict:
    """One table row from the episodes of one kind and size."""
    n = len(recs)
    ok = [r for r in recs if r['success']]
    ran = [r for r in recs if 'run_s' in r]
    moves = sum(r['moves'] for r in ran)
    errors = {}
    for r in recs:
        if not r['success']:
            errors.setdefault(r['reason'], (r['seed'], r['error']))
    worst = max(ok, key=lambda r: r['ratio'] or 0.0, default=None)
    seeds = [recs[0]['seed'], recs[-1]['seed']] if recs else []
    return {'kind': kind, 'rows': rows, 'cols': cols, 'n': n, 'seeds': seeds,
            'success': len(ok) / max(1, n), 'ratio': stats(r['ratio'] for r in ok),
            'landmarks': _mean_max(recs, 'landmarks'), 'nodes': _mean_max(recs, 'nodes'),
            'edges': _mean_max(recs, 'edges'), 'bundles': _mean_max(recs, 'bundles'),
            'build_s': _mean_max(recs, 'build_s'), 'derive_s': _mean_max(recs, 'derive_s'),
            'us_per_move': sum(r['run_s'] for r in ran) / moves * 1e6 if moves else None,
            'reasons': dict(Counter(r['reason'] for r in recs if not r['success'])),
            'errors': errors, 'seconds': seconds,
            'worst': None if worst is None else [worst['seed'], worst['ratio'], worst['moves'],
                                                 worst['optimal']]}


def kind_row(kind: str, rows: int, cols: int, n: int, seed0: int = SEED0) -> dict:
    t0 = time.perf_counter()
    recs = [kind_episode(kind, rows, cols, s)
            for s in progress(range(seed0, seed0 + n), f'kinds {kind} {rows}x{cols}')]
    return summarise_kind(recs, kind, rows, cols, time.perf_counter() - t0)


# --- goal change: time to the first move, CML vs A* ------------------------------------

def _fresh_executive(agent: Agent, cell):
    """A new executive standing at ``cell`` (no policy yet), C_O's inhibition cleared."""
    ex = build_executive(agent.names, agent.symbols, agent.map, agent.maze, agent.config,
                         n_goals=len(agent.goal_names))
    ex.observe(cell)
    agent.executive = ex
    agent.planner.forget_traversed()
    return ex


FIRST_MOVE_STAGES = ('policy', 'plan', 'map', 'step')


def first_move(agent: Agent, pos, goals=('t',), marks=None):
    """Agent.run's steps from a new policy to the first grid move: encode + set_policy, C_O's
    subgoal, its cell from the map, one C_P step with touch and the path tracker.
    ``marks`` (a list) gets perf_counter() at the start and after each FIRST_MOVE_STAGES."""
    tick = (lambda: marks.append(time.perf_counter())) if marks is not None else (lambda: None)
    tick()
    ex = agent.executive
    ex.set_policy(agent.encode_policy(list(goals)))
    tick()
    hv = agent.planner.plan(*ex.subgoal_request())[1] if ex.needs_subgoal else None
    tick()
    if hv is not None:
        ex.accept_subgoal(hv)
    tick()
    grid, tracker = agent.grid, not agent.config.paper
    p_star = np.ascontiguousarray(grid.state(ex.target_cell))
    step = grid.step(p_star, grid.state(pos), agent.maze.touch(pos),
                     tracker_inhibit(pos, ex.leg_cells) if tracker else None, bounded=tracker)
    tick()
    return step


def first_move_stages(agent: Agent, pos, number: int) -> dict:
    """Median µs of each stage of first_move over ``number`` goal changes."""
    per = []
    for _ in range(number):
        _fresh_executive(agent, pos)
        marks = []
        first_move(agent, pos, marks=marks)
        per.append(np.diff(marks))
    return {f'{s}_us': float(v) * 1e6 for s, v in zip(FIRST_MOVE_STAGES, np.median(per, axis=0))}


def goal_change_maze(kind: str, rows: int, cols: int, seed: int, number: int, repeat: int,
                     astar_number: int) -> dict:
    """CML first move vs networkx A* home -> t on one maze (µs, median of repeats)."""
    import networkx as nx
    maze = generate_maze(kind, rows, cols, seed)
    agent = Agent(maze, AgentConfig())
    home, goal = maze.objects['h'], maze.objects['t']
    _fresh_executive(agent, home)
    step = first_move(agent, home)
    cml = per_call_us(lambda: first_move(agent, home), number, repeat,
                      setup=lambda: _fresh_executive(agent, home))
    stages = first_move_stages(agent, home, number)
    G = grid_graph(maze)
    path = nx.astar_path(G, home, goal, heuristic=manhattan)
    astar = per_call_us(lambda: nx.astar_path(G, home, goal, heuristic=manhattan), astar_number, repeat)
    rebuilt = per_call_us(lambda: nx.astar_path(grid_graph(maze), home, goal, heuristic=manhattan),
                          astar_number, repeat)
    _fresh_executive(agent, home)
    run = agent.run('t')
    same = len(run.path) > 1 and step is not None and \
        tuple(run.path[1]) == maze.move(home, MOVES[step.move])
    return {'cml_us': cml, 'astar_us': astar, 'astar_rebuild_us': rebuilt, 'same_first_move': float(same),
            'success': float(run.success), 'cml_moves': run.moves, 'bfs_moves': len(path) - 1, **stages}


def goal_change(kind: str, rows: int, cols: int, n: int, seed0: int = SEED0, number: int = 20,
                repeat: int = 5, astar_number: int = 5) -> dict:
    """Medians over ``n`` mazes of goal_change_maze; exceptions counted, not raised."""
    acc, errors = {}, Counter()
    for seed in progress(range(seed0, seed0 + n), f'goal change {kind} {rows}x{cols}'):
        try:
            m = goal_change_maze(kind, rows, cols, seed, number, repeat, astar_number)
        except Exception as err:
            errors[f'{type(err).__name__}: {err}'[:200]] += 1
            continue
        for k, v in m.items():
            acc.setdefault(k, []).append(v)
    out = {k: float(np.median(v)) for k, v in acc.items()}
    for k in ('same_first_move', 'success', 'cml_moves', 'bfs_moves'):
        if k in acc:
            out[k] = float(np.mean(acc[k]))
    if 'cml_us' in out:
        out['of_astar'] = out['cml_us'] / out['astar_us']
        out['of_astar_rebuild'] = out['cml_us'] / out['astar_rebuild_us']
    out.update({'kind': kind, 'rows': rows, 'cols': cols, 'n': n, 'measured': len(acc.get('cml_us', ())),
                'errors': dict(errors)})
    return out


def kinds(sizes=KIND_SIZES, n_mazes=(500, 500, 500, 100), gc_sizes=GOAL_CHANGE_SIZES, gc_mazes: int = 10,
          gc_number: int = 20, gc_repeat: int = 5, gc_astar_number: int = 5, seed0: int = SEED0,
          kind_names=KINDS, gc_kinds=GOAL_CHANGE_KINDS) -> dict:
    """Every kind at every size (``n_mazes`` per size), then the goal-change rows."""
    t0 = time.perf_counter()
    config = AgentConfig()
    rows, size_s = [], {}
    for (r, c), n in zip(sizes, n_mazes):
        shared_grid(r, c, config.d, config.seed)          # the grid CML, once per size
        t = time.perf_counter()
        rows += [kind_row(kind, r, c, n, seed0) for kind in kind_names]
        size_s[f'{r}x{c}'] = time.perf_counter() - t
    gc, t = [], time.perf_counter()
    for r, c in gc_sizes:
        shared_grid(r, c, config.d, config.seed)
        gc += [goal_change(kind, r, c, gc_mazes, seed0, gc_number, gc_repeat, gc_astar_number)
               for kind in gc_kinds]
    return {'rows': rows, 'goal_change': gc, 'seed0': seed0, 'size_seconds': size_s,
            'counts': {f'{r}x{c}': n for (r, c), n in zip(sizes, n_mazes)},
            'goal_change_seconds': time.perf_counter() - t, 'seconds': time.perf_counter() - t0}


# --- report ------------------------------------------------------------------------------

def _mm(m: dict, spec: str) -> str:
    return f'{fmt(m["mean"], spec)} / {fmt(m["max"], spec)}'


def _failures(r: dict) -> str:
    return ', '.join(f'{k} x{v}' for k, v in Counter(r['reasons']).most_common()) or '-'


def kinds_table(K: dict) -> str:
    rows = [[f'`{r["kind"]}`', f'{r["rows"]}x{r["cols"]}', r['n'], f'{r["success"]:.4f}',
             fmt(r['ratio']['mean'], '.4f'), fmt(r['ratio']['p95'], '.3f'), fmt(r['ratio']['max'], '.3f'),
             _mm(r['landmarks'], '.1f'), _mm(r['nodes'], '.1f'), _mm(r['edges'], '.1f'),
             _mm(r['bundles'], '.1f'), _mm(r['build_s'], '.3f'), _mm(r['derive_s'], '.3f'),
             fmt(r['us_per_move'], '.1f'), f'{r["seconds"]:.1f}', _failures(r)] for r in K['rows']]
    return md_table(['kind', 'grid', 'mazes', 'success', 'moves/BFS mean', 'p95', 'max',
                     'landmarks mean / max', 'C_O nodes mean / max', 'C_O edges mean / max',
                     'map bundles mean / max', '`Agent()` s mean / max', '`derive_graph` s mean / max',
                     'µs/move (whole run)', 'row s', 'failures'], rows)


def _at_target_size(r: dict) -> bool:
    return (r['rows'], r['cols']) == TARGET_SIZE


def goal_change_table(K: dict) -> str:
    want = TARGETS['first_move_of_astar']
    rows = []
    for g in K['goal_change']:
        if not g['measured']:
            rows.append([f'`{g["kind"]}`', f'{g["rows"]}x{g["cols"]}', 0, 'failed: ' + '; '.join(g['errors'])]
                        + [''] * 10)
            continue
        rows.append([f'`{g["kind"]}`', f'{g["rows"]}x{g["cols"]}', g['measured'], f'{g["cml_us"]:.0f}',
                     ' / '.join(f'{g[s + "_us"]:.0f}' for s in FIRST_MOVE_STAGES),
                     f'{g["astar_us"]:.0f}', f'{g["astar_rebuild_us"]:.0f}', f'{g["of_astar"]:.3f}x',
                     f'{g["of_astar_rebuild"]:.3f}x', f'{g["same_first_move"]:.2f}',
                     f'{g["cml_moves"]:.0f} / {g["bfs_moves"]:.0f}', f'{g["success"]:.2f}',
                     mark(g['of_astar'] <= want) if _at_target_size(g) else '',
                     ', '.join(g['errors']) or '-'])
    stages = 'of which ' + ' / '.join(FIRST_MOVE_STAGES) + ' µs'
    return md_table(['kind', 'grid', 'mazes', 'CML first move µs', stages, 'A* µs (graph prebuilt)',
                     'A* µs (graph rebuilt)', 'CML / A*', 'CML / A* rebuilt', 'same first move as run',
                     'moves to t: CML / BFS (mean)', 'reached t', f'<= {want}x A*', 'errors'], rows)


def _notes(K: dict) -> list:
    notes = []
    for r in K['rows']:
        for reason, (seed, text) in r['errors'].items():
            notes.append(f'* `{r["kind"]}` {r["rows"]}x{r["cols"]}, {reason}: first at maze seed '
                         f'{seed}: {text}')
    worst = max((r for r in K['rows'] if r['worst']), key=lambda r: r['worst'][1], default=None)
    if worst:
        s, ratio, moves, opt = worst['worst']
        notes.append(f'* worst episode: `{worst["kind"]}` {worst["rows"]}x{worst["cols"]} maze seed {s}, '
                     f'{moves} moves vs {opt} optimal (ratio {ratio:.3f})')
    return notes


GOAL_CHANGE_NOTE = (
    '**Goal change** (robot at home, new policy "t"): CML = encode + `Executive.set_policy` + '
    '`ObjectPlanner.plan` + `accept_subgoal` + one `GridCML.step`, the steps of `Agent.run` up to '
    'its first move; A* = networkx `astar_path` home → t with the Manhattan heuristic on the grid '
    'graph, prebuilt, or rebuilt from the maze (a world that changed). Medians over the mazes of '
    'per-call medians; "same first move as run" checks the timed step against `Agent.run("t")`. '
    'Stages, timed apart (medians): policy = encode + `set_policy`, plan = `ObjectPlanner.plan`, '
    'map = `accept_subgoal` (the map query of the subgoal\'s cell), step = touch, path tracker '
    'and `GridCML.step`.')


def _counts_text(K: dict) -> str:
    n_kinds = len({r['kind'] for r in K['rows']})
    text = ', '.join(f'{n} per kind at {size} ({K["size_seconds"][size]:.0f} s, '
                     f'{K["size_seconds"][size] / n:.2f} s per seed over the {n_kinds} kinds)'
                     for size, n in K['counts'].items())
    if len(set(K['counts'].values())) > 1:
        text += (' (fewer where a seed costs the most, to keep the section within about half an '
                 'hour on two cores)')
    return text


def kinds_markdown(K: dict) -> str:
    last = max(K['seed0'] + n - 1 for n in K['counts'].values())
    head = (f'`generate_maze(kind, rows, cols, seed)` with maze seeds {K["seed0"]}..{last} (not the '
            f'seeds of the other sections), policy h → k → t → h (`Agent(maze, AgentConfig())'
            f'.run("{POLICY}")`), d = {AgentConfig().d}. Mazes: {_counts_text(K)}; the goal-change '
            f'rows {K["goal_change_seconds"]:.0f} s; the section {K["seconds"]:.0f} s. "moves/BFS" is '
            'over successful episodes; `Agent()` is the landmarks + C_O + map build (the grid CML of '
            'each size is built once before timing); `derive_graph` is the landmark derivation alone '
            'on the same maze; µs/move is run time over moves, failed runs included.')
    parts = [head, kinds_table(K), '\n'.join(_notes(K))]
    if K['goal_change']:
        parts.append(GOAL_CHANGE_NOTE + '\n\n' + goal_change_table(K))
    return '\n\n'.join(p for p in parts if p)


def kinds_targets(K: dict) -> list:
    """Rows of the targets table: [target, wanted, measured, met]."""
    rows, out = K['rows'], []
    if not rows:
        return out
    low = min(rows, key=lambda r: r['success'])
    met = all(r['success'] >= TARGETS['kinds_success'] for r in rows)
    alike = all(r['success'] == low['success'] for r in rows)
    out.append(['maze kinds: success, every kind and size', f'{TARGETS["kinds_success"] * 100:.0f} %',
                f'{low["success"] * 100:.2f} % in all {len(rows)} rows' if alike
                else f'lowest {low["success"] * 100:.2f} % ({_name(low)})', mark(met)])
    for key, stat, label in (('kinds_ratio_mean', 'mean', 'mean'), ('kinds_ratio_max', 'max', 'max')):
        got = [r for r in rows if r['ratio'][stat] is not None]
        top = max(got, key=lambda r: r['ratio'][stat], default=None)
        out.append([f'maze kinds: moves / BFS-optimal, {label}, every kind and size', f'<= {TARGETS[key]}',
                    f'highest {top["ratio"][stat]:.3f} ({_name(top)})' if top else 'n/a',
                    mark(top is not None and top['ratio'][stat] <= TARGETS[key])])
    return out + _target_size_rows(K)


def _name(r: dict) -> str:
    return f'{r["kind"]} {r["rows"]}x{r["cols"]}'


def _target_size_rows(K: dict) -> list:
    """The targets set at TARGET_SIZE: build time and first move vs A*."""
    size = f'{TARGET_SIZE[0]}x{TARGET_SIZE[1]}'
    built = [r for r in K['rows'] if _at_target_size(r) and r['build_s']['max'] is not None]
    gcs = [g for g in K['goal_change'] if _at_target_size(g)]
    top = max(built, key=lambda r: r['build_s']['max'], default=None)
    out = [[f'landmarks + C_O build (`Agent()`), max, at {size}', f'<= {TARGETS["kinds_build_s"]} s',
            f'{top["build_s"]["max"]:.2f} s ({_name(top)})' if top else 'not run',
            mark(top['build_s']['max'] <= TARGETS['kinds_build_s']) if top else '-']]
    ok = [g for g in gcs if g['measured']]
    worst = max(ok, key=lambda g: g['of_astar'], default=None)
    want = TARGETS['first_move_of_astar']
    out.append([f'first move after a goal change / A* replan (graph prebuilt), at {size}', f'<= {want}x',
                f'highest {worst["of_astar"]:.3f}x ({_name(worst)})' if worst else 'not run',
                mark(len(ok) == len(gcs) and all(g['of_astar'] <= want for g in ok)) if worst else '-'])
    return out
