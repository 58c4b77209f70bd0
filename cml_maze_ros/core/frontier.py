"""The classic baseline of ``knowledge: explore``: frontier exploration with BFS.

Yamauchi's nearest-frontier exploration on the same sensors as the exploring CML agent
(core/belief.py: touch, the object on the robot's cell, the same view): while the current
goal is not reachable over known free cells, walk a BFS shortest path over known free
cells to the nearest frontier (a known free cell with an unknown neighbour, or whose
object is not known yet), choosing again when that cell stops being a frontier or the
goal is found on the way; once the goal's cell is reachable over known free cells, walk a
BFS shortest path there. Every move is a real move of the world and senses again.
"""
from __future__ import annotations

import numpy as np

from .belief import Belief, Grid, Sensors, check_view_radius
from .explore import (ExploreFailed, ExploreResult, drive, find_in_turn, optimal_moves,
                      policy_goals)
from .world import DELTAS, Maze, object_long_name

_MOVE_OF = {v: k for k, v in DELTAS.items()}


class FrontierBFS:
    """One robot with a belief, BFS and nearest frontiers, running policy after policy."""

    def __init__(self, sensors: Sensors, start):
        self.sensors = sensors
        self.belief = Belief(sensors.rows, sensors.cols)
        self.pos = (int(start[0]), int(start[1]))
        self.moves = self.explore_moves = 0
        self.exploring = False
        self.max_moves = 0
        self.belief.update(sensors.sense(self.pos))

    def _walk(self, path, stop=None):
        for cell in path[1:]:
            move = _MOVE_OF[(cell[0] - self.pos[0], cell[1] - self.pos[1])]
            self.pos = tuple((yield move))
            self.moves += 1
            self.explore_moves += self.exploring
            if self.moves > self.max_moves:
                raise ExploreFailed(f'more than {self.max_moves} moves for this policy')
            self.belief.update(self.sensors.sense(self.pos))
            if stop is not None and stop():
                return

    def nearest_frontier(self, grid: Grid, dist):
        best, best_d = None, None
        for r, c in np.argwhere(self.belief.frontier_mask()).tolist():
            d = grid.reach(dist, (r, c))
            if d >= 0 and (best_d is None or d < best_d):
                best, best_d = (r, c), d
        return best

    def find(self, goal: str):
        while True:
            grid = Grid(self.belief.free_mask())
            cell = self.belief.objects.get(goal)
            if cell is not None and grid.reach(grid.distances(self.pos), cell) >= 0:
                self.exploring = False
                yield from self._walk(grid.path(self.pos, cell))
                return
            target = self.nearest_frontier(grid, grid.distances(self.pos))
            if target is None:
                raise ExploreFailed(f'unreachable: {object_long_name(goal)} was not found: every '
                                    'cell the robot can reach is explored')
            self.exploring = True
            known = cell is not None
            yield from self._walk(grid.path(self.pos, target),
                       stop=lambda: (self.belief.objects.get(goal) is not None) != known
                       or not self.belief.frontier_mask()[target])

    def run(self, goals) -> ExploreResult:
        return drive(self.policy(goals), self.sensors, self)

    def policy(self, goals):
        """One policy as a run of moves (as ExploringAgent.policy)."""
        goals = list(goals)
        start, moves0, explore0 = self.pos, self.moves, self.explore_moves
        reached, reason = yield from find_in_turn(self, goals)
        return ExploreResult(reached == goals and bool(goals), goals, reached, self.moves - moves0,
                             self.explore_moves - explore0,
                             optimal_moves(self.sensors.maze, start, goals), reason)


def frontier_policies(maze: Maze, policies, view_radius: int = 0, start=None):
    """The baseline on ``policies`` one after the other from home (or ``start``)."""
    check_view_radius(view_radius)
    robot = FrontierBFS(Sensors(maze, view_radius), start or maze.objects['h'])
    return robot, [robot.run(policy_goals(p, maze)) for p in policies]
