"""C_P as a module: the grid CML's move choice, one home for both buses.

``GridPlannerModule`` holds what C_P keeps over one leg (p_t by path integration, the
cells the leg visited and its dead ends for the path tracker, how far a route is
imagined) and chooses each move toward the leg's p*. The in-process episode
(core/episode.py) calls it directly; the ``grid_planner`` node forwards grid_target,
touch and move_result to the very same object and publishes the move it returns.

A move is chosen from the touch sensors at the robot's cell and a :class:`World` that
says what moves cost and (for the lookahead) what the maze looks like elsewhere: the
episode's own world in-process, :class:`SensedWorld` or a TurningWorld over the layout in
the graph.
"""
from __future__ import annotations

import numpy as np

from .grid import heading_gating, next_cell, tracker_inhibit
from .world import MOVES


class SensedWorld:
    """What the graph's grid_planner knows of a maze it does not imagine routes in: the
    touch sensors as last read at the robot's cell; in a world where the robot turns
    (``turning``) they gate as Minigrid's heading does."""

    moving = False

    def __init__(self, turning: bool = False):
        self.turning = turning
        self.reading = None

    def touch(self, cell):
        return self.reading

    def gating(self, touch, heading):
        return heading_gating(touch, heading) if self.turning else touch


def path_tracker(cell, touch, visited: set, dead: set) -> list[bool]:
    """The path tracker's inhibition of the moves [E, S, N, W] (no move back into a cell
    visited on this leg), with one addition for pockets: when every open move leads into
    visited cells, this cell is a dead end for the leg -- it joins ``dead`` and from then
    on only dead cells are inhibited, so the walk backs out instead of shuttling between
    the pocket and its mouth."""
    nexts = [next_cell(cell, m) for m in MOVES]
    inhibit = [n in visited or n in dead for n in nexts]
    if any(t and not i for t, i in zip(touch, inhibit)):
        return inhibit
    dead.add(tuple(cell))
    return [n in dead for n in nexts]


def imagined_leg(grid, world, cell, heading, visited, dead, target,
                 limit: int, memo: dict | None = None) -> float:
    """The cost of C_P's own route to ``target`` in imagination (Fig. 3b): feed
    p̂_{t+1} = p_t + a back, read the touch sensors of the imagined cell from the world,
    keep the path tracker; every move costs what the world says, as does the arrival.
    inf when it does not arrive within ``limit`` moves. p_t stays a cell's lattice state
    and p* is that of ``target``, so each step is GridCML.lattice_step; ``memo`` keeps what the
    world said of a cell for the other routes imagined from the same state."""
    memo = {} if memo is None else memo
    visited, dead, cost = set(visited), set(dead), 0
    tr, tc = target
    for _ in range(limit):
        key = ('arrived', cell, heading)
        if key not in memo:
            memo[key] = (world.arrival_cost(cell, heading, target)
                         if world.arrived(cell, target) else None)
        if memo[key] is not None:
            return float(cost + memo[key])
        key = ('touch', cell, heading)
        if key not in memo:
            touch = world.touch(cell)
            memo[key] = (touch, world.gating(touch, heading))
        touch, gating = memo[key]
        move = grid.lattice_step(tr - cell[0], tc - cell[1], gating,
                                 path_tracker(cell, touch, visited, dead))
        if move is None:
            return float('inf')
        c, heading = world.move_cost(heading, MOVES[move])
        cost += c
        cell = next_cell(cell, MOVES[move])
        visited.add(cell)
    return float('inf')


def lookahead_step(grid, world, p_star, p_t, pos, heading, visited, dead, target,
                   limit: int):
    """C_P's next move with the object planner's lookahead (ObjectPlanner.lookahead,
    applied to the grid CML): for each legal move, imagine C_P's own route on from the
    cell it leads to (:func:`imagined_leg`) and commit to the cheapest total; ties keep
    the CML's utility order. The chosen move is then taken by GridCML.step itself."""
    touch = world.touch(pos)
    gating = world.gating(touch, heading)
    inhibit = path_tracker(pos, touch, visited, dead)
    greedy = grid.step(p_star, p_t, gating, inhibit, bounded=True)
    if greedy is None:
        return None
    legal = [m for m in range(4) if greedy.g[m] > 0]
    if len(legal) == 1:
        return greedy
    score = {m: greedy.g[m] * greedy.u[m] for m in legal}
    order = [greedy.move] + sorted((m for m in legal if m != greedy.move), key=lambda m: -score[m])
    best, best_cost, memo = greedy.move, float('inf'), {}
    for m in order:
        nxt = next_cell(pos, MOVES[m])
        c, h = world.move_cost(heading, MOVES[m])
        cost = c + imagined_leg(grid, world, nxt, h, set(visited) | {nxt}, dead, target,
                                limit, memo)
        if cost < best_cost - 1e-9:
            best, best_cost = m, cost
    if best == greedy.move:
        return greedy
    only = [k != best for k in range(4)]
    return grid.step(p_star, p_t, gating, only, bounded=True)


def imagination_limit(maze, cell, target, budget: int) -> int:
    """How far C_P's route is imagined (the lookahead): twice the grid distance to the
    target (or to a cell next to it) plus the maze's half perimeter, at most ``budget``
    moves. A route that has not arrived by then loses to any that has."""
    dist = maze.bfs_distances(cell)
    near = [dist[n] for n in [tuple(target)] + list(maze.neighbours(target))
            if maze.in_bounds(*n) and dist[n] >= 0]
    if not near:
        return budget
    return int(min(budget, 2 * min(near) + maze.rows + maze.cols))


class GridPlannerModule:
    """C_P for one robot: a leg's target in (:meth:`start_leg`), one move out
    (:meth:`choose`), the move's outcome back in (:meth:`moved`).

    ``tracker``: None (the paper: plain greedy C_P), 'visited' (no move back into a cell
    of this leg) or 'pockets' (:func:`path_tracker`: also backs out of dead ends);
    ``lookahead``: each move chosen by imagining C_P's route on (:func:`lookahead_step`,
    with the pocket tracker). ``budget``: the most moves a leg may take (the imagination
    limit's cap).
    """

    def __init__(self, grid, tracker: str | None = 'visited', lookahead: bool = False,
                 budget: int | None = None):
        if tracker not in (None, 'visited', 'pockets'):
            raise ValueError(f'unknown tracker {tracker!r}')
        self.grid, self.tracker, self.lookahead = grid, tracker, lookahead
        self.budget = budget or 2 * grid.rows * grid.cols
        self._target = None         # the leg's target cell (see target)
        self.p_star = None
        self.p_t = None
        self.visited: set = set()
        self.dead: set = set()
        self.start = None           # where the leg began
        self.limit = None           # how far a route is imagined (measured once a leg)

    def start_leg(self, cell, p_star, target=None):
        """A new leg from ``cell`` toward p* (its cell ``target``: the grid's cleanup of
        p* when None)."""
        self.start = cell = tuple(cell)
        self.p_star = np.ascontiguousarray(p_star)
        self._target = None if target is None else tuple(target)
        self.p_t = self.grid.state(cell)
        self.visited, self.dead = {cell}, set()
        self.limit = None

    @property
    def target(self):
        """The leg's target cell (the cleanup of p* over the lattice, made once a leg and
        only when asked for: the lookahead and its limit need it, greedy C_P does not)."""
        if self._target is None and self.p_star is not None:
            self._target = self.grid.cell_of(self.p_star)
        return self._target

    def leg_limit(self, maze) -> int:
        """How far this leg's routes are imagined (:func:`imagination_limit` from the leg's
        start on ``maze``), measured once a leg; it may be capped by setting ``limit``."""
        if self.limit is None:
            self.limit = imagination_limit(maze, self.start, self.target, self.budget)
        return self.limit

    def arrived(self) -> bool:
        """p_t is p*: the leg is walked (C_P's own test, Alg. A.1)."""
        return self.grid.arrived(self.p_star, self.p_t)

    def choose(self, cell, world, heading=None):
        """C_P's move toward p* from ``cell`` (a grid.Step), or None when every move is
        gated off: greedy with the tracker, or the lookahead."""
        cell = tuple(cell)
        if world.moving:            # obstacles that move: plan afresh each step
            self.visited, self.dead = {cell}, set()
        if self.lookahead:
            return lookahead_step(self.grid, world, self.p_star, self.p_t, cell, heading,
                                  self.visited, self.dead, self.target,
                                  limit=self.leg_limit(world.maze))
        touch = world.touch(cell)
        if self.tracker == 'pockets':
            inhibit = path_tracker(cell, touch, self.visited, self.dead)
        elif self.tracker == 'visited':
            inhibit = tracker_inhibit(cell, self.visited)
        else:
            inhibit = None
        return self.grid.step(self.p_star, self.p_t, world.gating(touch, heading), inhibit,
                              bounded=self.tracker is not None)

    def moved(self, cell, next_state=None):
        """The robot now stands at ``cell``: p_t = the predicted s_t + a of the move
        (``next_state``; the cell's state when None: a move the world did otherwise)."""
        cell = tuple(cell)
        self.visited.add(cell)
        self.p_t = self.grid.state(cell) if next_state is None else next_state
