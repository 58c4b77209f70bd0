"""``knowledge: explore``: an agent in a maze it does not know learns its cognitive maps online.

The agent starts with its grid CML C_P only (the shared N/E/S/W actions: the instinct)
and its sensors (core/belief.py: touch, the object on its cell, an optional view). It has
no object graph and no map. Everything else is learned as it goes:

* **Nodes.** Each object it sees becomes a node state of C_O (its stable symbol) and an
  entry of the map (Eq. 16-17, rebuilt when a node is added); so does each landmark it
  cuts on its own routes.
* **Edges.** Each traversal between two nodes trains the pair of edge actions by the delta
  rule (Eq. 1-3, node states fixed: core/cml.train_delta_rule), with the measured number
  of moves as the edge's weight (G = 1/w); a shorter traversal later lowers the weight.
* **Routes.** To go to a cell it plans on what it knows. When it stands on a node and the
  target is a node that C_O reaches no longer than the shortest route it knows on its
  belief, C_O plans (ObjectPlanner: resistance-weighted A⁺ and the lookahead) and the map
  gives each subgoal's cell. Otherwise it takes the shortest route over sensed cells and
  cuts it, as landmarks.derive_graph does on a known maze, into stretches C_P walks
  exactly (landmarks.cut_points, simulated on the belief's touch sensors, which are exact
  on sensed cells); the cut points are the new landmarks and each stretch walked is a
  traversal that trains its edge. A route that C_P walks in one stretch needs no node.
* **Exploring.** While the current goal has not been seen, it goes to a frontier (a known
  free cell with an unknown neighbour: core/belief.py) by C_P steps, ranked by its way
  over sensed cells less a small weight per cell its view would newly take in, that
  weight set from how open the maze seen so far is (core/explore_choice.py: in open
  space the nearest first, and among frontiers about as near the one that looks into the
  most unobserved space; in corridors the nearest frontier); once the goal has been
  seen but is not yet reachable over known cells, the frontier that minimises the way
  there plus the optimistic way on to the goal (unknown cells counted free). A leg
  toward a frontier ends early, at the next step or cut, when the frontier is seen into
  or the goal is found. Goal-directed: as soon as the goal's cell is known and reachable,
  it goes there, unless an optimistic way through unknown cells is shorter and the known
  maze has loops or open space (a tree of corridors bets on no unknown passage).

What was learned stays: the next policy of the same agent plans on the learned C_O and
map, and explores only for a goal it has never seen. ``core/frontier.py`` is the classic
baseline with the same sensors (nearest frontier, BFS over what has been seen).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import explore_choice as choice
from .belief import UNKNOWN, WALL, Belief, Grid, Sensors, check_view_radius
from .cml import PlanningError, train_delta_rule
from .grid import shared_grid
from .grid_planner import GridPlannerModule, SensedWorld
from .hierarchy import (AgentConfig, PolicyEncoder, build_map, build_symbols,
                        parse_policy_names)
from .landmarks import Follower, ObjectGraph, cut_points, landmark_name
from .mapping import decode_policy
from .object_planner import ObjectPlannerModule
from .paths import dijkstra
from .world import MOVES, Maze, object_long_name

KNOWLEDGE = ('given', 'explore')
UNKNOWN_COST = 1.5        # an unknown cell on an optimistic way: one move, and the risk of a wall


def check_knowledge(knowledge: str) -> str:
    if knowledge not in KNOWLEDGE:
        raise ValueError(f'unknown knowledge {knowledge!r}: expected one of {", ".join(KNOWLEDGE)}')
    return knowledge


class ExploreFailed(RuntimeError):
    """The policy cannot be completed (a goal never found, or the move budget spent)."""


@dataclass
class ExploreResult:
    """One policy of an exploring agent (or of the baseline)."""
    success: bool
    goals: list
    goals_reached: list
    moves: int
    explore_moves: int
    optimal_moves: int | None
    reason: str = ''
    path: list = field(default_factory=list)
    nodes: int = 0
    edges: int = 0

    @property
    def ratio(self) -> float | None:
        return self.moves / self.optimal_moves if self.optimal_moves else None

    def to_json(self) -> dict:
        return {'success': self.success, 'goals': self.goals, 'goals_reached': self.goals_reached,
                'moves': self.moves, 'optimal_moves': self.optimal_moves,
                'explore_moves': self.explore_moves, 'reason': self.reason,
                'learned_nodes': self.nodes, 'learned_edges': self.edges}


# --- C_O, learned ------------------------------------------------------------------------

class LearnedGraph:
    """C_O as it is learned: nodes (objects and landmarks, in the order found), undirected
    edges with their measured lengths, and the edge actions A (d x 2 per edge, in
    ``directed_edges`` order) trained by the delta rule."""

    def __init__(self, config: AgentConfig):
        self.config = config
        self.names: list = []
        self.cells: dict = {}
        self.at: dict = {}
        self.edges: list = []
        self.weights: list = []
        self.actions = np.zeros((config.d, 0))
        self.rng = np.random.default_rng([config.seed, 3571])
        self.renamed: dict = {}           # landmark -> the object found on its cell
        self.version = 0                  # bumps on every change C_O or the map must see
        self.delta_epochs = 0

    def add(self, name: str, cell) -> bool:
        """A node for ``name`` at ``cell``; False when it is one already."""
        if name in self.cells:
            return False
        cell = (int(cell[0]), int(cell[1]))
        if cell in self.at:                 # an object found where a landmark was cut
            self._rename(self.at[cell], name)
            return True
        self.names.append(name)
        self.cells[name] = cell
        self.at[cell] = name
        self.version += 1
        return True

    def landmark(self, cell) -> str:
        """The node at ``cell``, a new landmark if there is none."""
        cell = (int(cell[0]), int(cell[1]))
        if cell not in self.at:
            self.add(landmark_name(cell), cell)
        return self.at[cell]

    def _rename(self, old: str, new: str):
        """A landmark becomes the object found on its cell: same node, the object's symbol;
        the actions of its edges are learned again for that symbol."""
        self.names[self.names.index(old)] = new
        self.renamed[old] = new
        self.cells[new] = self.cells.pop(old)
        self.at[self.cells[new]] = new
        for k, (a, b) in enumerate(self.edges):
            if old in (a, b):
                self.edges[k] = (new if a == old else a, new if b == old else b)
                self.actions[:, 2 * k:2 * k + 2] = self._train(*self.edges[k])
        self.version += 1

    def _train(self, a: str, b: str) -> np.ndarray:
        """The actions a -> b and b -> a by the delta rule (Eq. 1-3) on the fixed node
        states, from random actions."""
        S = build_symbols([a, b], self.config).T.astype(float)
        A0 = self.rng.normal(0.0, 1.0, size=(self.config.d, 2))
        _, A, epochs, _ = train_delta_rule(2, [(0, 1), (1, 0)], self.config.d, self.rng, lr=0.5,
                                           S0=S, A0=A0, learn_states=False)
        self.delta_epochs += epochs
        return A

    def symbols(self) -> np.ndarray:
        return build_symbols(self.names, self.config)

    def learn(self, a: str, b: str, moves: int):
        """A traversal a -> b of ``moves`` moves: a new edge gets its two actions by the delta
        rule (Eq. 1-3 on the fixed node states, from random actions); a known edge keeps the
        shortest length measured."""
        a, b = self.renamed.get(a, a), self.renamed.get(b, b)
        if a == b or moves <= 0:
            return
        for k, edge in enumerate(self.edges):
            if set(edge) == {a, b}:
                if moves < self.weights[k]:
                    self.weights[k] = float(moves)
                    self.version += 1
                return
        self.actions = np.hstack([self.actions, self._train(a, b)])
        self.edges.append((a, b))
        self.weights.append(float(moves))
        self.version += 1

    def graph(self) -> ObjectGraph:
        return ObjectGraph(list(self.names), dict(self.cells), list(self.edges), list(self.weights))

    def route_length(self, a: str, b: str) -> float:
        """Dijkstra over the learned edges (inf without a route)."""
        adj: dict = {}
        for (x, y), w in zip(self.edges, self.weights):
            adj.setdefault(x, []).append((y, w))
            adj.setdefault(y, []).append((x, w))
        return dijkstra([a], lambda u: adj.get(u, ()), target=b).get(b, float('inf'))


# --- the agent -------------------------------------------------------------------------

class ExploringAgent:
    """One robot with its sensors in one maze, learning as it runs policy after policy."""

    def __init__(self, sensors: Sensors, start, config: AgentConfig = AgentConfig(), grid=None,
                 optimistic: bool = True):
        self.sensors, self.config = sensors, config
        rows, cols = sensors.rows, sensors.cols
        self.grid = grid or shared_grid(rows, cols, config.d, config.seed)
        self.belief = Belief(rows, cols)
        self.co = ObjectPlannerModule(theta=config.theta)        # C_O, learned online
        self.learned = LearnedGraph(config)
        self.pos = (int(start[0]), int(start[1]))
        self.moves = self.explore_moves = 0
        self.path = [self.pos]
        self.exploring = False
        self._built = None                # (version, the map built at it)
        self.cp = GridPlannerModule(self.grid, 'visited')        # C_P, as in every mode
        self.sensed = SensedWorld()                              # its touch sensors
        self.max_moves = 0
        self.optimism = self.optimistic = optimistic
        self._sense()

    # --- sensing and moving ----------------------------------------------------------
    def _sense(self):
        self.touch = self.sensors.sense(self.pos)
        for name in self.belief.update(self.touch):
            self.learned.add(name, self.belief.objects[name])
        self.touch = self.touch.touch

    def _move(self, move: str):
        """One move: asked for (yielded), the cell it led to sent back (see drive)."""
        self.pos = tuple((yield move))
        self.moves += 1
        self.explore_moves += self.exploring
        self.path.append(self.pos)
        if self.moves > self.max_moves:
            raise ExploreFailed(f'dithering: more than {self.max_moves} moves for this policy')
        self._sense()

    @property
    def learned(self):
        """What the agent learned: C_O's nodes, edges and actions (a LearnedGraph)."""
        return self._learned

    @learned.setter
    def learned(self, graph):
        self._learned = graph
        self.co.learn_from(graph)

    # --- the learned map, built when asked for ----------------------------------------
    @property
    def object_map(self):
        version = self.learned.version
        if self._built is None or self._built[0] != version:
            learned = self.learned
            self._built = (version, build_map(learned.names, learned.symbols(), self.grid,
                                              learned.cells, self.config))
        return self._built[1]

    # --- C_P legs -------------------------------------------------------------------
    def _leg(self, target, expected: int, stop=None) -> bool:
        """C_P from here to ``target`` with the touch sensors as gating and the path tracker.
        False when ``stop()`` says so, or when the walk runs past twice the moves expected
        (it left the route simulated on the belief): the caller plans again from here."""
        cp, target, n = self.cp, tuple(target), 0
        cp.start_leg(self.pos, self.grid.state(target), target)
        while self.pos != target:
            self.sensed.reading = self.touch
            step = cp.choose(self.pos, self.sensed)
            if step is None:
                raise ExploreFailed(f'robot at {self.pos} is boxed in: every touch sensor reads a wall')
            yield from self._move(MOVES[step.move])
            cp.moved(self.pos, step.next_state)         # path integration s_t + a
            n += 1
            if (stop is not None and stop()) or n > 2 * expected + 4:
                return self.pos == target
        return True

    def _follow_chain(self, path, stop=None) -> bool:
        """Walk a route over sensed cells, cut into stretches C_P walks exactly; each cut is
        a node, each stretch walked a traversal that trains its edge."""
        cuts = cut_points(Follower(self.belief, self.grid), path, self.learned.at)
        if len(cuts) == 2 and not (path[0] in self.learned.at and path[-1] in self.learned.at):
            return (yield from self._leg(path[-1], len(path) - 1, stop))
        for i, j in zip(cuts, cuts[1:]):
            before = self.moves
            if not (yield from self._leg(path[j], j - i, stop)):
                return False                        # an interrupted stretch learns nothing
            # Its cells are all sensed now: is it an edge C_P walks both ways in the world?
            if Follower(self.belief, self.grid).follows(path, i, j):
                self.learned.learn(self.learned.landmark(path[i]),
                                   self.learned.landmark(path[j]), self.moves - before)
            if j < cuts[-1] and stop is not None and stop():
                return False                        # told to stop on a cut: no next stretch
        return True

    def _follow_co(self, a: str, b: str, stop=None):
        """C_O plans from node a to node b, the map gives each subgoal's cell, C_P walks
        there; every edge walked is re-measured. None when C_O or the map cannot serve the
        request (the caller cuts a route instead)."""
        planner, object_map = self.co.current(), self.object_map
        planner.forget_traversed()
        symbols = planner.symbols
        current = a
        while current != b:
            try:
                nxt, hv, _ = planner.plan(symbols[planner.index(b)], symbols[planner.index(current)])
            except PlanningError:
                return None
            found = object_map.query_position(hv)
            if found is None or found[0] != planner.names[nxt]:
                return None
            before, weight = self.moves, self.learned.route_length(current, found[0])
            if not (yield from self._leg(found[1], int(weight), stop)):
                return False
            if object_map.object_at(self.pos) != found[0]:      # o_t = map ⊙ p_t
                return None
            self.learned.learn(current, found[0], self.moves - before)
            current = found[0]
            if current != b and stop is not None and stop():
                return False
        return True

    def go_to(self, target, stop=None) -> bool:
        """Go to a known cell by CML steps (C_O's plan or a cut route). False when ``stop``
        interrupted the way, or when no way over known cells leads there."""
        target = tuple(target)
        for _ in range(8 * self.belief.rows * self.belief.cols):
            if self.pos == target:
                return True
            path = Grid(self.belief.sensed_mask()).path(self.pos, target)
            if path is None:
                return False
            a, b = self.learned.at.get(self.pos), self.learned.at.get(target)
            done = None
            if a and b and len(self.learned.edges) and \
                    self.learned.route_length(a, b) <= len(path) - 1 + 1e-9:
                done = yield from self._follow_co(a, b, stop)
            if done is None:
                done = yield from self._follow_chain(path, stop)
            if not done and stop is not None and stop():
                return False
        raise ExploreFailed(f'no arrival at {target}: every way planned was left')

    # --- exploring ----------------------------------------------------------------
    def frontier(self, goal_cell=None):
        """The frontier to explore next: by its way over sensed cells less a small weight
        per cell its view would newly observe (explore_choice.rank, the weight from
        explore_choice.gain_weight: none in corridors); with the goal's cell known, the one
        with the shortest way there plus the optimistic way on."""
        frontier = np.argwhere(self.belief.frontier_mask())
        if not len(frontier):
            return None
        sensed = Grid(self.belief.sensed_mask())
        dist = sensed.distances(self.pos)
        onward = None if goal_cell is None else self._onward(goal_cell)
        weight = 0.0 if goal_cell is not None else choice.gain_weight(self.belief)
        gain = choice.gain_map(self.belief, self.sensors.view_radius) if weight else None
        best, best_key = None, None
        for r, c in frontier.tolist():
            d = sensed.reach(dist, (r, c))
            if d < 0:
                continue
            extra = 0 if onward is None else onward[sensed.flat((r, c))]
            if extra < 0:
                continue
            key = (d + extra, d) if gain is None else choice.rank(d, int(gain[r, c]), weight)
            if best_key is None or key < best_key:
                best, best_key = (r, c), key
        return best

    def _shortcut(self, cell, frontier) -> bool:
        """Optimism (while the policy still explores and the known maze says it pays,
        explore_choice.optimism_pays): does the way to the goal's ``cell`` through
        ``frontier``, unknown cells costed as in _onward, beat the known way there?"""
        if frontier is None or not self.optimistic or not choice.optimism_pays(self.belief):
            return False
        sensed = Grid(self.belief.sensed_mask())
        dist = sensed.distances(self.pos)
        onward = self._onward(cell)
        return sensed.reach(dist, frontier) + onward[sensed.flat(frontier)] < sensed.reach(dist, cell)

    def _onward(self, cell) -> list:
        """The optimistic way from every cell to ``cell`` (flat): known free cells cost one
        move, unknown ones UNKNOWN_COST (a guess that may turn out a wall)."""
        grid = Grid(self.belief.known != WALL)
        unknown = Grid(self.belief.known == UNKNOWN).free
        guess = self.detour()
        cost = [guess if u else 1.0 for u in unknown]
        return grid.weighted_distances(cell, cost)

    def detour(self) -> float:
        """What an unknown cell on an optimistic way costs: the maze's detour factor as
        measured on what is known (shortest way over sensed cells from the robot over the
        Manhattan distance, mean over those cells; at least UNKNOWN_COST): unknown space is
        guessed as winding as the known space."""
        sensed = Grid(self.belief.sensed_mask())
        dist = np.array(sensed.distances(self.pos)).reshape(self.belief.rows + 2, -1)[1:-1, 1:-1]
        r, c = np.nonzero(dist > 0)
        if not len(r):
            return UNKNOWN_COST
        manhattan = np.abs(r - self.pos[0]) + np.abs(c - self.pos[1])
        return max(UNKNOWN_COST, float(np.mean(dist[r, c] / manhattan)))

    def reachable(self, cell) -> bool:
        sensed = Grid(self.belief.sensed_mask())
        return sensed.reach(sensed.distances(self.pos), cell) >= 0

    def find(self, goal: str):
        """Explore until ``goal`` has been seen and is reachable, then go there."""
        while True:
            cell = self.belief.objects.get(goal)
            target = self.frontier(cell)
            if cell is not None and self.reachable(cell) and not self._shortcut(cell, target):
                self.exploring = False
                if (yield from self.go_to(cell)):
                    return
                continue
            if target is None:
                raise ExploreFailed(f'unreachable: {object_long_name(goal)} was not found: every '
                                    'cell the robot can reach is explored')
            self.exploring = True
            known = cell is not None
            yield from self.go_to(target, stop=lambda: (self.belief.objects.get(goal) is not None) != known
                       or not self.belief.frontier_mask()[target])

    # --- policies ----------------------------------------------------------------
    def run(self, goals) -> ExploreResult:
        """One policy (names in order, or a policy text) from where the robot stands, its
        moves made on the agent's sensors (:func:`drive`)."""
        return drive(self.policy(goals), self.sensors, self)

    def policy(self, goals):
        """One policy as a run of moves: yields each move, takes the cell it led to, and
        returns the ExploreResult. The policy hypervector (Eq. 13) is decoded goal by goal
        and each goal found. In-process :meth:`run` makes the moves; the node graph's
        executive publishes each one and sends back the observation that answers it."""
        names = sorted(set(goals))
        encoder = PolicyEncoder(names, build_symbols(names, self.config), self.config)
        order = [names[i] for i in decode_policy(encoder(list(goals)), encoder.symbols,
                                                 self.config.theta, end=encoder.end)]
        start, moves0, explore0 = self.pos, self.moves, self.explore_moves
        # a policy whose goals were all seen plans on what was learned and explores nothing;
        # one that must explore anyway is optimistic toward goals it has seen
        self.optimistic = self.optimism and any(g not in self.belief.objects for g in order)
        reached, reason = yield from find_in_turn(self, order)
        optimal = optimal_moves(self.sensors.maze, start, order)
        return ExploreResult(reached == order and bool(order), order, reached, self.moves - moves0,
                             self.explore_moves - explore0, optimal, reason,
                             self.path[len(self.path) - 1 - (self.moves - moves0):],
                             len(self.learned.names), len(self.learned.edges))


def drive(steps, sensors, robot):
    """Make the moves a run of moves asks for (``steps``: a generator yielding moves and
    taking the cell each led to) on ``sensors`` from ``robot.pos``; returns its value."""
    try:
        move = next(steps)
        while True:
            move = steps.send(sensors.move(robot.pos, move))
    except StopIteration as done:
        return done.value


def find_in_turn(robot, goals):
    """Find ``goals`` one after the other (``robot.find``, a run of moves), with a move
    budget for the policy; returns the goals reached and why it stopped ('' when all
    were)."""
    belief = robot.belief
    robot.max_moves = robot.moves + 4 * belief.rows * belief.cols * (len(goals) + 1)
    reached, reason = [], ''
    try:
        for goal in goals:
            yield from robot.find(goal)
            reached.append(goal)
    except ExploreFailed as err:
        reason = str(err)
    robot.exploring = False
    return reached, reason


def optimal_moves(maze: Maze, start, goals):
    """The full-knowledge BFS optimum of a policy from ``start`` (None when a goal is not in
    the maze or not reachable)."""
    if any(g not in maze.objects for g in goals):
        return None
    return maze.optimal_moves(start, [maze.objects[g] for g in goals])


def policy_goals(text, maze: Maze) -> list:
    """A policy text ('k t h') as object names of ``maze`` (unknown names raise)."""
    return parse_policy_names(text, maze.object_names) if isinstance(text, str) else list(text)


def explore_policies(maze: Maze, policies, view_radius: int = 0,
                     config: AgentConfig = AgentConfig(), start=None):
    """Run ``policies`` one after the other with one exploring agent that starts at home
    (or ``start``) knowing nothing; returns (agent, [ExploreResult])."""
    check_view_radius(view_radius)
    if maze.closed_doors:
        raise ValueError('knowledge explore takes a maze with every door open')
    agent = ExploringAgent(Sensors(maze, view_radius), start or maze.objects['h'], config)
    return agent, [agent.run(policy_goals(p, maze)) for p in policies]
