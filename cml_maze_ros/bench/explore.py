"""Section explore: ``knowledge: explore`` on every maze kind, against frontier + BFS.

Per kind and size, on maze seeds none of the development runs used: the exploring CML
agent (core/explore.py) and the classic baseline (core/frontier.py: nearest frontier,
BFS over what has been seen), same sensors, same view radius, same start (home), each
running POLICY and then SECOND with what it learned; beside them the searcher that is given
every wall (bench/walls_known.py, the ranking of core/explore_choice at GAIN_WEIGHT) on
POLICY. Reported: success, total moves of POLICY (exploring included) for ours / the
baseline / the walls-known searcher / the full-knowledge BFS optimum, ours over the
baseline and over the walls-known searcher (total moves of the row), the second policy
over its optimum (and whether it explored), and what the learned C_O looks like: nodes,
edges, and its routes between the objects over the BFS optimum.
An exception is a failed episode with its reason, never a crash of the bench.
"""
from __future__ import annotations

import time
from itertools import combinations

import numpy as np

from ..core.explore import explore_policies, policy_goals
from ..core.explore_choice import GAIN_WEIGHT
from ..core.frontier import frontier_policies
from ..core.kinds import KINDS, generate_maze
from .common import fmt, mark, md_table, pool_map, progress, stats
from .walls_known import walls_known_moves

EXPLORE_SIZES = ((10, 20), (21, 41), (41, 81))
EXPLORE_SEED0 = 5000            # development used seeds 0..9, 1000 on and 7000 on
# Mazes per kind at each size. One maze's ours / baseline ranges from 0.14 to 5 (which way
# the robot turns first decides much): a row of n mazes carries about +-0.45 / sqrt(n)
# (docs/explore_rows.md), hence the "less 2 SE" target. 10x20 has 60 (cheap), 21x41 40; a
# 41x81 maze costs ours about 4 s and the walls-known searcher as much, so that size has 10.
EXPLORE_MAZES = (60, 40, 10)
VIEW_RADIUS = 3
POLICY, SECOND = 'k t h', 't k h'
TARGETS = {'success': 1.0, 'of_optimal': 2.0, 'of_baseline': 1.0, 'of_bound': 1.05, 'second': 1.10}


def learned_routes(agent, maze) -> list:
    """For each pair of real objects C_O has learned: its route length over BFS (None when
    the learned graph has no route between them)."""
    out = []
    objects = [n for n in agent.learned.names if n in maze.objects]
    for a, b in combinations(objects, 2):
        bfs = maze.optimal_moves(maze.objects[a], [maze.objects[b]])
        if bfs:
            got = agent.learned.route_length(a, b)
            out.append(got / bfs if np.isfinite(got) else None)
    return out


def explore_episode(kind: str, rows: int, cols: int, seed: int, radius: int) -> dict:
    rec = {'seed': seed, 'success': False, 'base_success': False}
    try:
        maze = generate_maze(kind, rows, cols, seed)
        t0 = time.perf_counter()
        agent, (ours, second) = explore_policies(maze, [POLICY, SECOND], radius)
        rec['ours_s'] = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, (base, base2) = frontier_policies(maze, [POLICY, SECOND], radius)
        rec['base_s'] = time.perf_counter() - t0
        rec['bound'] = walls_known_moves(maze, policy_goals(POLICY, maze), radius, GAIN_WEIGHT)
    except Exception as err:
        rec['reason'] = f'{type(err).__name__}: {err}'[:200]
        return rec
    routes = learned_routes(agent, maze)
    rec.update(success=ours.success and second.success, base_success=base.success and base2.success,
               moves=ours.moves, explore=ours.explore_moves, optimal=ours.optimal_moves,
               base=base.moves, second=second.moves, second_optimal=second.optimal_moves,
               second_explore=second.explore_moves, base_second=base2.moves,
               nodes=len(agent.learned.names), edges=len(agent.learned.edges),
               routes=[r for r in routes if r is not None], missing=sum(r is None for r in routes),
               reason=ours.reason or second.reason)
    return rec


def _episode(job) -> dict:
    return explore_episode(*job)


def explore_row(kind: str, rows: int, cols: int, n: int, radius: int, seed0: int,
                jobs: int = 1) -> dict:
    t0 = time.perf_counter()
    seeds = range(seed0, seed0 + n)
    recs = pool_map(_episode, [(kind, rows, cols, s, radius) for s in
                               progress(seeds, f'explore {kind} {rows}x{cols}')], jobs)
    ok = [r for r in recs if r['success'] and r['base_success']]

    def mean(key, over=None):
        return stats((r[key] / r[over]) if over else r[key] for r in ok if not over or r[over])

    fails = [f'{r["seed"]}: {r.get("reason", "")}' for r in recs if not r['success']]
    return {'kind': kind, 'rows': rows, 'cols': cols, 'n': n, 'seconds': time.perf_counter() - t0,
            'success': sum(r['success'] for r in recs) / max(1, n),
            'base_success': sum(r['base_success'] for r in recs) / max(1, n),
            'moves': mean('moves'), 'base': mean('base'), 'bound': mean('bound'),
            'optimal': mean('optimal'), 'of_optimal': mean('moves', 'optimal'),
            'base_of_optimal': mean('base', 'optimal'), 'bound_of_optimal': mean('bound', 'optimal'),
            'of_baseline': (sum(r['moves'] for r in ok) / sum(r['base'] for r in ok)) if ok else None,
            'of_bound': (sum(r['moves'] for r in ok) / sum(r['bound'] for r in ok)) if ok else None,
            'of_baseline_se': ratio_se([r['moves'] for r in ok], [r['base'] for r in ok]),
            'explore_share': (sum(r['explore'] for r in ok) / max(1, sum(r['moves'] for r in ok))),
            'second': mean('second', 'second_optimal'),
            'base_second': mean('base_second', 'second_optimal'),
            'second_explore': sum(r['second_explore'] for r in ok),
            'nodes': mean('nodes'), 'edges': mean('edges'),
            'routes': stats(x for r in ok for x in r['routes']),
            'missing_routes': sum(r['missing'] for r in ok), 'failures': fails[:3],
            'ours_s': mean('ours_s'), 'base_s': mean('base_s')}


def ratio_se(a, b) -> float | None:
    """The standard error of sum(a) / sum(b) over paired mazes (the delta method: the
    spread of a_i - R b_i); None under two mazes."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or not b.sum():
        return None
    ratio = a.sum() / b.sum()
    return float(np.sqrt(len(a) / (len(a) - 1) * ((a - ratio * b) ** 2).sum()) / b.sum())


def explore_bench(sizes=EXPLORE_SIZES, n_mazes=EXPLORE_MAZES, radius: int = VIEW_RADIUS,
                  seed0: int = EXPLORE_SEED0, kind_names=KINDS, jobs: int = 1) -> dict:
    t0 = time.perf_counter()
    rows = [explore_row(kind, r, c, n, radius, seed0, jobs)
            for (r, c), n in zip(sizes, n_mazes) for kind in kind_names]
    return {'rows': rows, 'radius': radius, 'seed0': seed0, 'seconds': time.perf_counter() - t0,
            'counts': {f'{r}x{c}': n for (r, c), n in zip(sizes, n_mazes)}}


def _overall(X: dict) -> dict:
    rows = [r for r in X['rows'] if r['of_optimal']['mean'] is not None]
    return {'of_optimal': float(np.mean([r['of_optimal']['mean'] for r in rows])) if rows else None,
            'of_baseline': float(np.mean([r['of_baseline'] for r in rows])) if rows else None,
            'of_baseline_max': max((r['of_baseline'] for r in rows), default=None),
            'of_bound': float(np.mean([r['of_bound'] for r in rows])) if rows else None,
            'of_baseline_low': max((_low(r) for r in rows), default=None),
            'second': float(np.mean([r['second']['mean'] for r in rows])) if rows else None,
            'second_max': max((r['second']['max'] for r in rows), default=None),
            'success': min((r['success'] for r in X['rows']), default=None)}


def _low(row: dict) -> float:
    """A row's ours / baseline less two of its standard errors: above 1.00, the row is
    worse than the baseline by more than the spread of its mazes explains."""
    return row['of_baseline'] - 2 * (row.get('of_baseline_se') or 0.0)


def explore_markdown(X: dict) -> str:
    counts = ', '.join(f'{n} per kind at {s}' for s, n in X['counts'].items())
    head = (f'`generate_maze(kind, rows, cols, seed)`, maze seeds {X["seed0"]} on ({counts}; '
            f'development used seeds 0..9, 1000 on and 7000 on), view radius {X["radius"]}, start '
            f'at home. Ours: `explore_policies(maze, ["{POLICY}", "{SECOND}"], {X["radius"]})`; '
            f'baseline: `frontier_policies` on the same; walls known: the searcher given every '
            f'wall (bench/walls_known.py, ranking weight {GAIN_WEIGHT}) on "{POLICY}". Moves of '
            f'"{POLICY}" include exploring; the optimum is the full-knowledge BFS from home. "2nd" is "{SECOND}" run next by the same '
            f'agent, over its own optimum. Ours / baseline: total moves of the row over the '
            f'baseline\'s, ± its standard error over the paired mazes (delta method). Learned C_O '
            f'routes: Dijkstra over the learned edges between every two objects found, over their '
            f'BFS distance. Section {X["seconds"]:.0f} s.')
    rows = [[f'`{r["kind"]}`', f'{r["rows"]}x{r["cols"]}', r['n'],
             f'{r["success"] * 100:.0f} % / {r["base_success"] * 100:.0f} %',
             f'{fmt(r["moves"]["mean"], ".1f")} / {fmt(r["base"]["mean"], ".1f")} / '
             f'{fmt(r["bound"]["mean"], ".1f")} / {fmt(r["optimal"]["mean"], ".1f")}',
             f'{fmt(r["of_optimal"]["mean"], ".2f")} / {fmt(r["base_of_optimal"]["mean"], ".2f")}'
             f' / {fmt(r["bound_of_optimal"]["mean"], ".2f")}',
             f'{fmt(r["of_baseline"], ".3f")} ± {fmt(r.get("of_baseline_se"), ".3f")}',
             fmt(r['of_bound'], '.3f'),
             f'{r["explore_share"] * 100:.0f} %',
             f'{fmt(r["second"]["mean"], ".3f")} / {fmt(r["second"]["max"], ".2f")}',
             fmt(r['base_second']['mean'], '.3f'), r['second_explore'],
             f'{fmt(r["nodes"]["mean"], ".1f")} / {fmt(r["edges"]["mean"], ".1f")}',
             f'{fmt(r["routes"]["mean"], ".3f")} / {fmt(r["routes"]["max"], ".2f")} '
             f'({r["missing_routes"]} none)',
             f'{fmt(r["ours_s"]["mean"], ".2f")} / {fmt(r["base_s"]["mean"], ".2f")}',
             '; '.join(r['failures']) or '-'] for r in X['rows']]
    table = md_table(['kind', 'grid', 'mazes', 'success ours / baseline',
                      f'moves "{POLICY}" ours / baseline / walls known / optimum (mean)',
                      'ours, baseline, walls known / optimum', 'ours / baseline (total moves ± SE)',
                      'ours / walls known (total moves)',
                      'exploring share', '2nd / optimum mean / max', 'baseline 2nd / optimum',
                      '2nd exploring moves', 'learned C_O nodes / edges',
                      'learned routes / BFS mean / max', 's per maze ours / baseline', 'failures'], rows)
    return head + '\n\n' + table


def explore_targets(X: dict) -> list:
    o = _overall(X)
    if o['success'] is None:
        return []
    return [
        ['explore: success, every kind at every size', '100 %', f'lowest {o["success"] * 100:.1f} %',
         mark(o['success'] >= TARGETS['success'])],
        [f'explore: moves of "{POLICY}" / full-knowledge optimum, mean over the rows',
         f'<= {TARGETS["of_optimal"]}', fmt(o['of_optimal'], '.3f'),
         mark(o['of_optimal'] is not None and o['of_optimal'] <= TARGETS['of_optimal'])],
        ['explore: ours / frontier+BFS moves, every row (mean over the rows)',
         f'<= {TARGETS["of_baseline"]}',
         f'highest {fmt(o["of_baseline_max"], ".3f")} ({fmt(o["of_baseline"], ".3f")})',
         mark(o['of_baseline_max'] is not None and o['of_baseline_max'] <= TARGETS['of_baseline'])],
        ['explore: ours / frontier+BFS moves less 2 SE (its spread over the mazes), every row',
         f'<= {TARGETS["of_baseline"]}', f'highest {fmt(o["of_baseline_low"], ".3f")}',
         mark(o['of_baseline_low'] is not None and o['of_baseline_low'] <= TARGETS['of_baseline'])],
        ['explore: ours / walls-known searcher moves, mean over the rows',
         f'<= {TARGETS["of_bound"]}', fmt(o['of_bound'], '.3f'),
         mark(o['of_bound'] is not None and o['of_bound'] <= TARGETS['of_bound'])],
        ['explore: second policy / its optimum, mean (max)', f'<= {TARGETS["second"]}',
         f'{fmt(o["second"], ".3f")} ({fmt(o["second_max"], ".2f")})',
         mark(o['second'] is not None and o['second'] <= TARGETS['second'])]]


def paper_explore_rows(mazes: int = 100, seed: int = 0, radius: int = VIEW_RADIUS) -> list:
    """The paper's full system (h -> k -> t -> h, Fig. 1a mazes) in ``knowledge: explore``:
    ``mazes`` paper mazes (the ones `reproduce` draws for row 4), the exploring agent and the
    frontier+BFS baseline from home with view ``radius``, then the second policy; rows as
    `reproduce` prints them (experiments.Row)."""
    from ..core.experiments import Row, mean_sd
    from ..core.world import generate_paper_maze
    ours, base, second, ok = [], [], [], 0
    for i in progress(range(mazes), 'reproduce explore'):
        maze = generate_paper_maze(seed * 7919 + i)
        _, (first, again) = explore_policies(maze, [POLICY, SECOND], radius)
        _, (b, _b2) = frontier_policies(maze, [POLICY, SECOND], radius)
        ok += first.success and again.success
        if first.success and b.success:
            ours.append(first.moves / first.optimal_moves)
            base.append(b.moves / b.optimal_moves)
            second.append(again.moves / again.optimal_moves)
    cond = f'{mazes} paper mazes, view radius {radius}, start at home, nothing known'
    return [Row('(4) full system h -> k -> t -> h, knowledge explore: success', '-',
                f'{ok / max(1, mazes):.3f}', cond, 'ours', value=ok / max(1, mazes)),
            Row('(4) explore: moves / full-knowledge optimum', '-', mean_sd(ours),
                f'{cond}; frontier+BFS: {mean_sd(base)}', 'ours',
                value=float(np.mean(ours)) if ours else None),
            Row(f'(4) explore: second policy "{SECOND}" / its optimum', '-', mean_sd(second),
                'the same agent, next, on what it learned', 'ours',
                value=float(np.mean(second)) if second else None)]
