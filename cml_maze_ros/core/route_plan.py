"""The route the CMLs would take, imagined: C_O's object route and C_P's walk along it,
made on copies of the planners without moving the robot (the get_plan service and the
RunPolicy action's moves-remaining estimate).

C_O is a fresh ``ObjectPlanner`` over the layout's graph with the maze's closed doors,
built with the symbols every node uses (``build_symbols``), so its subgoals are those the
object_planner node answers; C_P is a ``GridPlannerModule`` with the graph's tracker
('visited'; none in paper mode) walked over the maze's own touch sensors, so its cells are
those the robot would stand on.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .cml import PlanningError
from .episode import MazeWorld
from .grid import next_cell
from .grid_planner import GridPlannerModule
from .hierarchy import build_symbols
from .object_planner import ObjectPlanner
from .world import MOVES


@dataclass
class Route:
    """An imagined route: the C_O nodes in order (the start node first) and every cell
    C_P would stand on (the start cell first)."""
    nodes: list = field(default_factory=list)
    cells: list = field(default_factory=list)

    @property
    def moves(self) -> int:
        return max(0, len(self.cells) - 1)


class RoutePlanner:
    """Imagined routes on one layout (``maze`` with its closed doors, C_O's ``graph``)."""

    def __init__(self, maze, graph, grid, config):
        self.maze, self.graph, self.grid, self.config = maze, graph, grid, config
        self.names = graph.names
        self.symbols = build_symbols(self.names, config)
        self.node_at = {tuple(c): n for n, c in graph.cells.items()}
        self.budget = config.max_leg_moves or 2 * maze.rows * maze.cols

    def planner(self) -> ObjectPlanner:
        """A C_O as object_planner holds it for this layout (a fresh one per route: its
        inhibition of traversed edges belongs to one route)."""
        return ObjectPlanner(self.graph, self.symbols, self.config.theta,
                             distance_aware=not self.config.paper,
                             closed=self.maze.closed_doors)

    def nearest_node(self, cell) -> str:
        """The node at ``cell``, else the one nearest by the maze's BFS (C_P's first leg)."""
        cell = tuple(cell)
        if cell in self.node_at:
            return self.node_at[cell]
        dist = self.maze.bfs_distances(cell)
        reach = [(int(dist[c]), n) for n, c in self.graph.cells.items()
                 if dist[tuple(c)] >= 0 and n not in self.maze.closed_doors]
        if not reach:
            raise PlanningError(f'no node of the object graph can be reached from {cell}')
        return min(reach)[1]

    def object_route(self, start: str, goals, co: ObjectPlanner | None = None) -> list:
        """C_O's subgoals from node ``start`` through each of ``goals`` in turn (start
        first); raises PlanningError (e.g. unreachable) as the object planner would."""
        co = co or self.planner()
        route, here = [start], self.names.index(start)
        for goal in goals:
            j = self.names.index(goal)
            for _ in range(4 * len(self.names) + 4):
                if here == j:
                    break
                here = int(co.plan(self.symbols[j], self.symbols[here])[0])
                route.append(self.names[here])
            else:
                raise PlanningError(f'object planner: no route to {goal} within '
                                    f'{4 * len(self.names) + 4} subgoals')
        return route

    def walk(self, cell, target) -> list:
        """The cells C_P would stand on from ``cell`` to ``target`` (``cell`` excluded),
        over the maze's touch sensors; raises PlanningError when it boxes in or runs past
        the leg budget."""
        cp = GridPlannerModule(self.grid, None if self.config.paper else 'visited',
                               budget=self.budget)
        world = MazeWorld(self.maze)
        cell, target = tuple(cell), tuple(target)
        cp.start_leg(cell, self.grid.state(target), target)
        cells = []
        while cell != target:
            if len(cells) >= self.budget:
                raise PlanningError(f'C_P does not arrive at {target} within {self.budget} moves')
            step = cp.choose(cell, world)
            if step is None:
                raise PlanningError(f'C_P is boxed in at {cell} on its way to {target}')
            new = tuple(self.maze.move(cell, MOVES[step.move]))
            if new != next_cell(cell, MOVES[step.move]):
                raise PlanningError(f'C_P walks into a wall at {cell}')
            cell = new
            cp.moved(cell, step.next_state)
            cells.append(cell)
        return cells

    def route(self, start_cell, goals) -> Route:
        """The whole imagined route from ``start_cell`` through the nodes ``goals`` (names
        of C_O's graph): to the nearest node first when the start is on none."""
        if not (self.maze.in_bounds(*start_cell) and self.maze.is_free(*start_cell)):
            raise PlanningError(f'the start {tuple(start_cell)} is not a free cell of the maze')
        first = self.nearest_node(start_cell)
        nodes = self.object_route(first, goals)
        cells = [tuple(start_cell)]
        for node in nodes:
            target = tuple(self.graph.cells[node])
            if target != cells[-1]:
                cells += self.walk(cells[-1], target)
        return Route(nodes=nodes, cells=cells)

    def route_to_cell(self, start_cell, goal_cell) -> Route:
        """get_plan's question: the route to the node at ``goal_cell``."""
        goal = self.node_at.get(tuple(goal_cell))
        if goal is None:
            raise PlanningError(f'no object or landmark at {tuple(goal_cell)}: C_O plans '
                                'only to the nodes of its graph')
        return self.route(start_cell, [goal])

    def remaining_length(self, subgoal: str | None, cell, goals) -> float:
        """The C_O route length still ahead (the moves-remaining estimate): the maze
        distance to the subgoal, then the graph's edge lengths along C_O's route on
        through ``goals``."""
        node = subgoal if subgoal is not None else self.nearest_node(cell)
        dist = self.maze.bfs_distances(tuple(cell))[tuple(self.graph.cells[node])]
        if dist < 0:
            raise PlanningError(f'{node} cannot be reached from {tuple(cell)}')
        weight = {frozenset(e): w for e, w in zip(self.graph.edges, self.graph.weights)}
        nodes = self.object_route(node, goals)
        return float(dist) + sum(weight.get(frozenset(p), 0.0) for p in zip(nodes, nodes[1:]))
