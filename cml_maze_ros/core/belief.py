"""What an exploring robot senses of a maze it does not know, and what it remembers.

``Sensors`` is the only place that reads the true maze in ``knowledge: explore``: the
touch sensors g = [E, S, N, W] at the robot's cell (Eq. 15), the object standing on that
cell, and optionally a view: every cell within ``view_radius`` (Euclidean) whose line of
sight from the robot crosses no wall, with the object on it. ``Belief`` is the robot's
memory of those readings: each cell unknown, free or wall, and the objects seen.

Two kinds of known free cell matter for planning. A **sensed** cell has all its in-bound
neighbours known, so its touch sensors are known exactly (every cell the robot stood on,
and cells whose surroundings it has seen); a known free cell that is not sensed is a
**frontier**: standing on it reveals something. A route whose every cell but the last is
sensed is walked by C_P in the world exactly as it is simulated on the belief.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .paths import flat_bfs, flat_cell, flat_descend, flat_dijkstra, flat_index
from .world import DELTAS, MOVES, _padded

UNKNOWN, FREE, WALL = -1, 0, 1
STEPS = tuple(DELTAS[m] for m in MOVES)


def check_view_radius(radius) -> int:
    """A view radius: a whole number >= 0 (0: touch and the own cell only)."""
    try:
        r = int(radius)
    except (TypeError, ValueError):
        r = -1
    if isinstance(radius, bool) or r != radius or r < 0:
        raise ValueError(f'view radius must be a whole number >= 0, got {radius!r}')
    return r


@lru_cache(maxsize=16)
def view_rays(radius: int) -> tuple:
    """The cells of a view of ``radius``: (dr, dc, cells in between) for every offset with
    dr² + dc² <= r², nearest first. The cells in between are sampled along the segment
    between the two cell centres (as Maze._sees does for objects)."""
    out = []
    for dr in range(-radius, radius + 1):
        for dc in range(-radius, radius + 1):
            if (dr, dc) == (0, 0) or dr * dr + dc * dc > radius * radius:
                continue
            steps, between = 2 * max(abs(dr), abs(dc)), []
            for i in range(1, steps):
                cell = (int(round(dr * i / steps)), int(round(dc * i / steps)))
                if cell not in ((0, 0), (dr, dc)) and cell not in between:
                    between.append(cell)
            out.append((dr * dr + dc * dc, dr, dc, tuple(between)))
    return tuple((dr, dc, between) for _, dr, dc, between in sorted(out))


@dataclass
class Observation:
    """One reading of the sensors at ``cell``."""
    cell: tuple
    touch: tuple                # [E, S, N, W], 1 open
    here: str | None            # the object on the robot's cell
    seen: list                  # [(cell, free, object or None)] in view


class Sensors:
    """The robot's sensors in a maze (the maze itself stays hidden behind them)."""

    def __init__(self, maze, view_radius: int = 0):
        self.maze = maze
        self.view_radius = check_view_radius(view_radius)
        self.rays = view_rays(self.view_radius)
        self.rows, self.cols = maze.shape
        self._free = ~np.asarray(maze.walls, dtype=bool)
        for name in maze.closed_doors:
            self._free[maze.objects[name]] = False
        self._free = self._free.tolist()
        self._objects = {tuple(c): n for n, c in maze.objects.items()}

    def free(self, r: int, c: int) -> bool:
        return 0 <= r < self.rows and 0 <= c < self.cols and self._free[r][c]

    def sense(self, cell) -> Observation:
        r, c = int(cell[0]), int(cell[1])
        touch = tuple(int(self.free(r + dr, c + dc)) for dr, dc in STEPS)
        seen = []
        for dr, dc, between in self.rays:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < self.rows and 0 <= cc < self.cols):
                continue
            if all(self.free(r + br, c + bc) for br, bc in between):
                free = self._free[rr][cc]
                seen.append(((rr, cc), free, self._objects.get((rr, cc)) if free else None))
        return Observation((r, c), touch, self._objects.get((r, c)), seen)

    def move(self, cell, move: str):
        """The world's move (refused at a wall, as Maze.move)."""
        return self.maze.move(cell, move)


class Belief:
    """The robot's memory of the maze: ``known`` (rows x cols: UNKNOWN, FREE, WALL), the
    cells it stood on, and the objects seen (name -> cell)."""

    def __init__(self, rows: int, cols: int):
        self.rows, self.cols = int(rows), int(cols)
        self.known = np.full((self.rows, self.cols), UNKNOWN, dtype=np.int8)
        self.visited: set = set()
        self.objects: dict = {}
        # cells whose object (or its absence) is known: stood on, or seen in the view;
        # touch tells a neighbour is free, not what stands on it
        self.observed = np.zeros((self.rows, self.cols), dtype=bool)

    def in_bounds(self, r, c) -> bool:
        return 0 <= r < self.rows and 0 <= c < self.cols

    def update(self, obs: Observation) -> list:
        """Take one reading; returns the names of objects seen for the first time."""
        r, c = obs.cell
        self.known[r, c] = FREE
        self.visited.add((r, c))
        for (dr, dc), open_ in zip(STEPS, obs.touch):
            if self.in_bounds(r + dr, c + dc):
                self.known[r + dr, c + dc] = FREE if open_ else WALL
        new = []
        for cell, free, name in [((r, c), True, obs.here)] + list(obs.seen):
            self.known[cell] = FREE if free else WALL
            self.observed[cell] = True
            if name is not None and name not in self.objects:
                self.objects[name] = tuple(cell)
                new.append(name)
        return new

    # --- masks ------------------------------------------------------------------
    def free_mask(self) -> np.ndarray:
        return self.known == FREE

    def sensed_mask(self) -> np.ndarray:
        """Known free cells whose in-bound neighbours are all known (touch known exactly)."""
        unknown = np.zeros((self.rows + 2, self.cols + 2), dtype=bool)
        unknown[1:-1, 1:-1] = self.known == UNKNOWN
        near = (unknown[1:-1, 2:] | unknown[2:, 1:-1] | unknown[:-2, 1:-1] | unknown[1:-1, :-2])
        return (self.known == FREE) & ~near

    def frontier_mask(self) -> np.ndarray:
        """Known free cells with an unknown neighbour, or whose object is not known yet:
        standing there reveals something."""
        return (self.known == FREE) & ~(self.sensed_mask() & self.observed)

    def touch_all(self) -> np.ndarray:
        """Touch sensors as the belief has them, (rows, cols, 4): a move is open when the
        cell it leads to is known free (exact at sensed cells)."""
        free = np.zeros((self.rows + 2, self.cols + 2), dtype=bool)
        free[1:-1, 1:-1] = self.known == FREE
        out = np.zeros((self.rows, self.cols, 4), dtype=np.int8)
        for i, (dr, dc) in enumerate(STEPS):
            out[..., i] = free[1 + dr:1 + dr + self.rows, 1 + dc:1 + dc + self.cols]
        return out


class Grid:
    """Breadth-first search on a mask of passable cells (a padded flat grid)."""

    def __init__(self, mask: np.ndarray):
        self.rows, self.cols = mask.shape
        self.width = self.cols + 2
        self.free = _padded(mask)

    def flat(self, cell) -> int:
        return flat_index(cell, self.width)

    def cell(self, i: int):
        return flat_cell(i, self.width)

    def distances(self, cell) -> list:
        """BFS distances (flat, -1 unreached) from ``cell`` over the passable cells."""
        return flat_bfs(self.free, self.flat(cell), self.width)

    def weighted_distances(self, cell, cost: list) -> list:
        """Dijkstra from ``cell`` over the passable cells, entering flat cell i costing
        ``cost[i]`` (flat, padded like the mask); unreached cells are -1."""
        return flat_dijkstra(self.free, self.flat(cell), self.width, cost)

    def reach(self, dist: list, cell) -> int:
        """The distance to ``cell`` when it is entered from a reached passable neighbour
        (the cell itself need not be passable: a frontier), or -1."""
        i = self.flat(cell)
        if dist[i] >= 0:
            return dist[i]
        near = [dist[i + o] for o in (1, self.width, -self.width, -1)
                if dist[i + o] >= 0 and self.free[i + o]]
        return min(near) + 1 if near else -1

    def path(self, start, goal):
        """A shortest path start -> goal over passable cells (``goal`` need not be
        passable); among equal steps the first in E, S, N, W order, the grid CML's tie
        order. None when there is none."""
        free = list(self.free)
        free[self.flat(goal)] = True
        i = self.flat(start)
        dist = flat_bfs(free, self.flat(goal), self.width, i)
        if dist[i] < 0:
            return None
        return [tuple(start)] + [self.cell(j) for j in flat_descend(dist, i, self.width)[1:]]
