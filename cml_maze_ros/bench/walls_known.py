"""The searcher that is given every wall: the explore sections' bound on what learning the
walls can be worth.

Its belief starts with every wall and free cell known; only what stands on a cell is
learned, by the same view as the exploring agent's. While its goal has not been seen it
walks a shortest path over the free cells to the cell ranked best by the frontier ranking
of core/explore_choice (moves less ``weight`` per cell its view would newly observe, that
view now exact), choosing again when that cell has nothing left to show; once the goal is
seen it walks there. What it still walks beyond the optimum is the search for the
objects, which no exploring strategy can remove.
"""
from __future__ import annotations

import numpy as np

from ..core.belief import FREE, WALL, Belief, Grid, Sensors, view_rays
from ..core.explore_choice import gain_map


def _to_see(belief, free, radius) -> np.ndarray:
    """For every free cell: the cells not yet observed that standing there shows."""
    return np.where(free, gain_map(belief, radius) + (free & ~belief.observed), 0)


def _shows(belief, free, radius, cell) -> bool:
    """Whether standing on ``cell`` shows a cell not yet observed (one cell of _to_see)."""
    r, c = cell
    if not belief.observed[r, c]:
        return True
    rows, cols = free.shape

    def clear(a, b):
        return 0 <= a < rows and 0 <= b < cols and free[a, b]

    return any(clear(r + dr, c + dc) and not belief.observed[r + dr, c + dc]
               and all(clear(r + br, c + bc) for br, bc in between)
               for dr, dc, between in view_rays(max(int(radius), 0)))


class WallsKnownSearcher:
    """The robot that knows every wall: where it is, its moves, what it has seen."""

    def __init__(self, maze, radius: int, weight: float, start=None):
        self.sensors, self.free = Sensors(maze, radius), ~np.asarray(maze.walls, dtype=bool)
        self.belief, self.grid = Belief(*maze.shape), Grid(self.free)
        self.belief.known[:] = np.where(self.free, FREE, WALL)
        self.radius, self.weight = radius, weight
        self.pos, self.moves = tuple(start or maze.objects['h']), 0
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
                        not _shows(self.belief, self.free, self.radius, target):
                    break

    def walk_to(self, goal) -> None:
        path = self.grid.path(self.pos, self.belief.objects[goal])
        for cell in path[1:]:
            self.belief.update(self.sensors.sense(tuple(cell)))
        self.pos, self.moves = tuple(self.belief.objects[goal]), self.moves + len(path) - 1


def walls_known_moves(maze, goals, radius: int, weight: float) -> int:
    """Moves of the searcher that knows the walls on ``goals`` (names, in turn) from home."""
    robot = WallsKnownSearcher(maze, radius, weight)
    for goal in goals:
        robot.search(goal)
        robot.walk_to(goal)
    return robot.moves
