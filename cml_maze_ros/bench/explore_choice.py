"""Section explore_choice: the frontier ranking against the nearest frontier, on a large
sample of development mazes.

For each maze (kinds x sizes; seeds 1000-1119 at 10x20, 1000-1059 at 21x41 in full, none
of the explore section's 5000 on) the exploring agent runs "k t h" at the bench's view
radius twice: with the ranking of core/explore_choice (GAIN_WEIGHT as it is, scaled by
the openness of the known maze) and with the nearest frontier (GAIN_WEIGHT 0). Reported: the mean over the rows (kind x size) of moves /
full-knowledge optimum for each, with its standard error (rows independent:
sqrt(sum of row variances of the mean) / rows), and the paired difference. A failed
episode counts as NaN (the means then read n/a) and is listed with its reason.
"""
from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from ..core import explore_choice
from ..core.explore import explore_policies
from ..core.kinds import KINDS, generate_maze
from .common import fmt, md_table, pool_map, rows_mean_se
from .explore import POLICY, VIEW_RADIUS

CHOICE_SIZES = ((10, 20), (21, 41))
CHOICE_MAZES = (120, 60)          # mazes per kind at each size
CHOICE_SEED0 = 1000               # development seeds; the explore section's start at 5000


@contextmanager
def gain_weight(weight: float):
    """core/explore_choice.GAIN_WEIGHT set to ``weight`` for the block, then restored."""
    old = explore_choice.GAIN_WEIGHT
    explore_choice.GAIN_WEIGHT = weight
    try:
        yield
    finally:
        explore_choice.GAIN_WEIGHT = old


def _row(job) -> tuple:
    """Moves / optimum of every maze of one (kind, size) at one gain weight, and the
    failures (kind, size, seed, reason)."""
    kind, (rows, cols), seeds, weight, radius = job
    out, failed = [], []
    with gain_weight(weight):
        for seed in seeds:
            _, (res,) = explore_policies(generate_maze(kind, rows, cols, seed), [POLICY], radius)
            out.append(res.moves / res.optimal_moves if res.success else float('nan'))
            if not res.success:
                failed.append(f'{kind} {rows}x{cols} seed {seed}: {res.reason}')
    return np.array(out), failed


def _summary(rows) -> dict:
    mean, se = rows_mean_se(rows)
    return {'mean': mean, 'se': se, 'rows': [float(r.mean()) for r in rows]}


def explore_choice_bench(sizes=CHOICE_SIZES, n_mazes=CHOICE_MAZES, radius: int = VIEW_RADIUS,
                         seed0: int = CHOICE_SEED0, jobs: int = 1, kind_names=KINDS) -> dict:
    t0 = time.perf_counter()
    cells = [(kind, size, range(seed0, seed0 + n)) for size, n in zip(sizes, n_mazes)
             for kind in kind_names]
    weight = explore_choice.GAIN_WEIGHT
    ranked = pool_map(_row, [c + (weight, radius) for c in cells], jobs)
    nearest = pool_map(_row, [c + (0.0, radius) for c in cells], jobs)
    r_rows, n_rows = [r for r, _ in ranked], [r for r, _ in nearest]
    return {'weight': weight, 'radius': radius, 'seed0': seed0,
            'cells': [{'kind': k, 'rows': s[0], 'cols': s[1], 'n': len(sd)} for k, s, sd in cells],
            'n': sum(len(r) for r in r_rows), 'ranked': _summary(r_rows),
            'nearest': _summary(n_rows),
            'paired': _summary([a - b for a, b in zip(r_rows, n_rows)]),
            'failures': [f for _, fs in ranked + nearest for f in fs],
            'counts': {f'{r}x{c}': n for (r, c), n in zip(sizes, n_mazes)},
            'seconds': time.perf_counter() - t0}


def explore_choice_markdown(X: dict) -> str:
    counts = ', '.join(f'{n} per kind at {s}' for s, n in X['counts'].items())
    head = (f'`explore_policies(maze, ["{POLICY}"], {X["radius"]})` on development mazes (seeds '
            f'{X["seed0"]} on, {counts}; {X["n"]} mazes), once with the frontier ranking of '
            f'core/explore_choice (GAIN_WEIGHT {X["weight"]}) and once with the nearest '
            'frontier (weight 0). Moves / full-knowledge optimum, mean per row; the last row '
            'is the mean over the rows ± its standard error (rows independent). '
            f'Section {X["seconds"]:.0f} s.')
    R, N, P = X['ranked'], X['nearest'], X['paired']
    rows = [[f'`{c["kind"]}`', f'{c["rows"]}x{c["cols"]}', c['n'], fmt(a, '.3f'), fmt(b, '.3f'),
             fmt(d, '+.3f')] for c, a, b, d in zip(X['cells'], R['rows'], N['rows'], P['rows'])]
    rows.append(['**mean of the rows**', '', X['n'], f'**{fmt(R["mean"])} ± {fmt(R["se"])}**',
                 f'**{fmt(N["mean"])} ± {fmt(N["se"])}**',
                 f'**{fmt(P["mean"], "+.3f")} ± {fmt(P["se"])}**'])
    table = md_table(['kind', 'grid', 'mazes', f'ranked (gain weight {X["weight"]})',
                      'nearest frontier', 'paired difference'], rows)
    fails = ('\n\nFailed episodes: ' + '; '.join(X['failures'])) if X['failures'] else ''
    return head + '\n\n' + table + fails
