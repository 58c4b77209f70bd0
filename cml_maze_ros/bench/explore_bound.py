"""Section explore_bound: what knowing the walls is worth.

The explore section's mazes, policy and sensors (kinds x sizes, maze seeds 5000 on,
"k t h" from home, the view radius of the bench) searched by a robot that is given every
wall in advance and not where the objects are. Its belief starts with every wall and free
cell known; only what stands on a cell is learned, by the same view. While its goal has
not been seen it walks a shortest path over the free cells to the cell ranked best by the
frontier ranking of core/explore_choice (moves less ``weight`` per cell its view would
newly observe, that view now exact), choosing again when that cell has nothing left to
show; once the goal is seen it walks there. Reported per weight: the mean over the rows
(kind x size) of moves / full-knowledge optimum, with its standard error (rows
independent): the part of the gap to the optimum that is the search for the objects,
which no exploring strategy can remove.
"""
from __future__ import annotations

import time

import numpy as np

from ..core.belief import FREE, WALL, Belief, Grid, Sensors
from ..core.explore import optimal_moves, policy_goals
from ..core.explore_choice import gain_map
from ..core.kinds import KINDS, generate_maze
from .common import fmt, md_table, pool_map, rows_mean_se
from .explore import EXPLORE_MAZES, EXPLORE_SEED0, EXPLORE_SIZES, POLICY, VIEW_RADIUS

WEIGHTS = (0.05, 0.5)


def _to_see(belief, free, radius) -> np.ndarray:
    """For every free cell: the cells not yet observed that standing there shows."""
    return np.where(free, gain_map(belief, radius) + (free & ~belief.observed), 0)


class _Searcher:
    """The robot that knows every wall: where it is, its moves, what it has seen."""

    def __init__(self, maze, radius: int, weight: float):
        self.sensors, self.free = Sensors(maze, radius), ~np.asarray(maze.walls, dtype=bool)
        self.belief, self.grid = Belief(*maze.shape), Grid(self.free)
        self.belief.known[:] = np.where(self.free, FREE, WALL)
        self.radius, self.weight = radius, weight
        self.pos, self.moves = tuple(maze.objects['h']), 0
        self.belief.update(self.sensors.sense(self.pos))

    def _target(self):
        """The cell ranked best: moves to it less ``weight`` per cell it would show."""
        show, dist = _to_see(self.belief, self.free, self.radius), self.grid.distances(self.pos)
        ranked = [(self.grid.reach(dist, c) - self.weight * show[c], self.grid.reach(dist, c), c)
                  for c in map(tuple, np.argwhere(show > 0).tolist())]
        return min(r for r in ranked if r[1] >= 0)[2]

    def search(self, goal) -> None:
        """Walk to the best-ranked cells until ``goal`` has been seen."""
        while goal not in self.belief.objects:
            target = self._target()
            for cell in self.grid.path(self.pos, target)[1:]:
                self.pos, self.moves = tuple(cell), self.moves + 1
                self.belief.update(self.sensors.sense(self.pos))
                if goal in self.belief.objects or \
                        not _to_see(self.belief, self.free, self.radius)[target]:
                    break

    def walk_to(self, goal) -> None:
        path = self.grid.path(self.pos, self.belief.objects[goal])
        for cell in path[1:]:
            self.belief.update(self.sensors.sense(tuple(cell)))
        self.pos, self.moves = tuple(self.belief.objects[goal]), self.moves + len(path) - 1


def walls_known_search(maze, radius: int, weight: float) -> float:
    """Moves / optimum of POLICY for the searcher that knows the walls."""
    robot = _Searcher(maze, radius, weight)
    goals = policy_goals(POLICY, maze)
    for goal in goals:
        robot.search(goal)
        robot.walk_to(goal)
    return robot.moves / optimal_moves(maze, maze.objects['h'], goals)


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
