"""Section explore_bound: what knowing the walls is worth.

The explore section's mazes, policy and sensors (kinds x sizes, maze seeds 5000 on,
"k t h" from home, the view radius of the bench) searched by a robot that is given every
wall in advance and not where the objects are (bench/walls_known.py: the frontier ranking
of core/explore_choice at a fixed ``weight`` per cell its view would newly observe, that
view now exact). Reported per weight: the mean over the rows (kind x size) of moves /
full-knowledge optimum, with its standard error (rows independent): the part of the gap
to the optimum that is the search for the objects, which no exploring strategy can
remove. The explore section reports the same searcher per row, at GAIN_WEIGHT.
"""
from __future__ import annotations

import time

import numpy as np

from ..core.explore import optimal_moves, policy_goals
from ..core.kinds import KINDS, generate_maze
from .common import fmt, md_table, pool_map, rows_mean_se
from .explore import EXPLORE_MAZES, EXPLORE_SEED0, EXPLORE_SIZES, POLICY, VIEW_RADIUS
from .walls_known import walls_known_moves

WEIGHTS = (0.05, 0.5)


def walls_known_search(maze, radius: int, weight: float) -> float:
    """Moves / optimum of POLICY for the searcher that knows the walls."""
    goals = policy_goals(POLICY, maze)
    return walls_known_moves(maze, goals, radius, weight) / optimal_moves(maze, maze.objects['h'], goals)


def _row(job) -> np.ndarray:
    kind, (rows, cols), seeds, weight, radius = job
    return np.array([walls_known_search(generate_maze(kind, rows, cols, s), radius, weight)
                     for s in seeds])


def explore_bound(sizes=EXPLORE_SIZES, n_mazes=EXPLORE_MAZES, weights=WEIGHTS,
                  radius: int = VIEW_RADIUS, seed0: int = EXPLORE_SEED0, jobs: int = 1,
                  kind_names=KINDS) -> dict:
    """Per weight: moves / optimum of every row (kind x size) and their mean ± SE."""
    t0 = time.perf_counter()
    cells = [(kind, size, range(seed0, seed0 + n)) for size, n in zip(sizes, n_mazes)
             for kind in kind_names]
    out = []
    for weight in weights:
        rows = pool_map(_row, [c + (weight, radius) for c in cells], jobs)
        mean, se = rows_mean_se(rows)
        out.append({'weight': weight, 'mean': mean, 'se': se,
                    'rows': [{'kind': k, 'rows': s[0], 'cols': s[1], 'n': len(r),
                              'mean': float(r.mean()), 'ratios': r.tolist()}
                             for (k, s, _), r in zip(cells, rows)]})
    return {'weights': out, 'radius': radius, 'seed0': seed0, 'seconds': time.perf_counter() - t0,
            'counts': {f'{r}x{c}': n for (r, c), n in zip(sizes, n_mazes)}}


def explore_bound_markdown(X: dict) -> str:
    counts = ', '.join(f'{n} per kind at {s}' for s, n in X['counts'].items())
    head = (f'The explore section\'s mazes (maze seeds {X["seed0"]} on, {counts}), "{POLICY}" '
            f'from home, view radius {X["radius"]}, searched by a robot given every wall and '
            'not where the objects are (core/explore_choice\'s ranking, its view exact). '
            'Moves / full-knowledge optimum, mean per row; the last row is the mean over the '
            f'rows ± its standard error. Section {X["seconds"]:.0f} s.')
    W = X['weights']
    if not W:
        return head
    rows = [[f'`{r["kind"]}`', f'{r["rows"]}x{r["cols"]}', r['n']] +
            [fmt(w['rows'][i]['mean'], '.2f') for w in W] for i, r in enumerate(W[0]['rows'])]
    rows.append(['**mean of the rows**', '', sum(r['n'] for r in W[0]['rows'])] +
                [f'**{fmt(w["mean"])} ± {fmt(w["se"])}**' for w in W])
    return head + '\n\n' + md_table(['kind', 'grid', 'mazes'] + [f'weight {w["weight"]}' for w in W],
                                    rows)
