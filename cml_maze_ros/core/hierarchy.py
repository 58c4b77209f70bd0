"""The hierarchy of Algorithm A.2: policy -> object CML -> map -> grid CML -> touch sensors.

Paper section 3.5 (Fig. 6). The modules live in their own files so the ROS node graph can
run each in its own process: ``ObjectPlanner`` (C_O, object_planner.py), ``GridCML`` and
its ``GridPlannerModule`` (C_P, grid.py and grid_planner.py), ``Executive`` (policy + map,
the decision logic of Algorithm A.2, executive.py). Here: the configuration and symbols
they share, and ``Agent`` holding them for one maze; ``Agent.run`` wires them by direct
calls (core/episode.py).
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from . import hdc
from .cml import PlanningError  # noqa: F401  (re-exported: the public core API)
from .episode import Episode, World
from .executive import Event, Executive  # noqa: F401
from .grid import GridCML, shared_grid, tracker_inhibit  # noqa: F401
from .landmarks import ObjectGraph, derive_graph, line_of_sight_graph
from .mapping import (ENCODINGS, ObjectMap, SymbolError, encode_policy, map_capacity,
                      position_keys)
from .object_planner import ObjectPlanner, as_graph  # noqa: F401
from .world import MOVES, Maze, MazeError, object_long_name


@dataclass(frozen=True)
class AgentConfig:
    """Parameters shared by every module (the ROS params file holds the same names)."""

    d: int = 1000
    seed: int = 0
    theta: float = 0.1
    encoding: str = 'ours'
    max_leg_moves: int = 0        # 0: 2 x cells of the grid

    def __post_init__(self):
        hdc.check_dim(self.d)
        hdc.check_threshold(self.theta, 'theta')
        if self.encoding not in ENCODINGS:
            raise ValueError(f'unknown encoding {self.encoding!r}: expected one of {ENCODINGS}')

    @property
    def paper(self) -> bool:
        """Paper mode: lattice map keys, unweighted object graph, no trackers."""
        return self.encoding == 'paper'


def object_symbol(name: str, d: int, seed: int) -> np.ndarray:
    """The bipolar hypervector of an object (or landmark) name: stable across processes
    and mazes."""
    return _object_symbol(name, d, seed).copy()


@lru_cache(maxsize=16384)
def _object_symbol(name: str, d: int, seed: int) -> np.ndarray:
    """object_symbol, generated once per (name, d, seed) and kept read-only; the seed
    holds the name's code points (one for a letter, as it always was)."""
    v = hdc.random_bipolar(np.random.default_rng([seed, 7919, *map(ord, name)]), None, d)
    v.flags.writeable = False
    return v


END_OF_POLICY = '\x00'    # the symbol's "letter": no object letter has code point 0


def policy_end_symbol(d: int, seed: int) -> np.ndarray:
    """The end-of-policy symbol that ``PolicyEncoder`` bundles after the last goal: drawn
    like an object symbol but for a letter no object can have, so it is quasi-orthogonal
    to every object symbol and the same in every process."""
    return object_symbol(END_OF_POLICY, d, seed)


def policy_tokens(text: str) -> list[str]:
    """The object names of a policy text ('k t h', 'key, treasure -> home'); SymbolError
    when it names none."""
    tokens = str(text).replace(',', ' ').replace('->', ' ').split()
    if not tokens:
        raise SymbolError('policy is empty: name at least one object, e.g. "k t h"')
    return tokens


def parse_policy_names(text: str, names) -> list[str]:
    """'k t h' or 'key treasure home' or 'door_a' -> object letters; unknown names raise."""
    known = {n: n for n in names}
    known.update({object_long_name(n): n for n in names})
    known.update({f'door {n}': n for n in names})
    out = []
    for tok in policy_tokens(text):
        key = tok.strip().lower()
        if key not in known:
            raise SymbolError(f'unknown object {tok!r} in policy: known are '
                              + ', '.join(f'{n} ({object_long_name(n)})' for n in names))
        out.append(known[key])
    return out


def world_graph(maze: Maze, grid: GridCML, landmarks: bool = True, anchors=None) -> ObjectGraph:
    """C_O's graph for a maze as it is: line of sight plus landmarks (``landmarks``), or
    the line-of-sight graph alone. ``anchors``: landmarks to keep (derive_graph)."""
    if not landmarks:
        return line_of_sight_graph(maze)
    return derive_graph(maze, grid, anchors)


# --- the whole system in one process -----------------------------------------------

@dataclass
class EpisodeResult:
    success: bool
    goals_reached: list
    moves: int
    path: list
    reason: str
    object_path: list
    optimal_moves: int | None = None
    goals: list = field(default_factory=list)

    @property
    def ratio(self) -> float | None:
        if not self.optimal_moves:
            return None
        return self.moves / self.optimal_moves

    def to_json(self) -> dict:
        return {'success': self.success, 'goals': self.goals,
                'goals_reached': self.goals_reached, 'moves': self.moves,
                'optimal_moves': self.optimal_moves, 'path': [list(p) for p in self.path],
                'reason': self.reason, 'object_path': self.object_path}


def build_symbols(names, config: AgentConfig) -> np.ndarray:
    """The object codebook O, one stable bipolar row per object letter."""
    return np.stack([_object_symbol(n, config.d, config.seed) for n in names])


def build_map(names, symbols, grid: GridCML, positions, config: AgentConfig,
              map_seed=None) -> ObjectMap:
    """The map of Eq. 16-17 with keys of ``config.encoding`` (same seeds in every process):
    one bundle in paper mode, as many as map_capacity asks for in ours. In ours a map that
    does not answer both ways for every entry (ObjectMap.consistent: a bundle filled near
    its capacity misses now and then) is rebuilt with one bundle more."""
    seed = [config.seed, 104729] if map_seed is None else map_seed
    capacity = None if config.paper else map_capacity(config.d, config.theta)
    while True:
        rng = np.random.default_rng(seed)
        keys = _cached_position_keys(config.encoding, grid, seed, rng)
        out = ObjectMap(names, symbols, keys, grid.cols, positions, rng, config.theta, capacity)
        if capacity is None or capacity <= 1 or out.consistent():
            return out
        bundles = out.vectors.shape[0] + 1          # one bundle more, entries spread evenly
        # (fewer entries per bundle every round: spreading evenly can give the same count)
        capacity = max(1, min(capacity - 1, -(-len(out.names) // bundles)))


# Random position keys depend only on (encoding, grid size, d, rng seed): most runs build
# the same keys for every maze, so the keys and the rng state after drawing them are kept.
_KEYS_CACHE: OrderedDict = OrderedDict()
_KEYS_CACHE_SIZE = 8
_KEYS_CACHE_MAX_BYTES = 16 << 20       # a 101 x 101 grid's keys at d = 1000 are 10 MB


def _cached_position_keys(encoding: str, grid: GridCML, seed, rng: np.random.Generator):
    """position_keys(encoding, grid, rng), advancing ``rng`` exactly as drawing them does."""
    if encoding == 'paper':                   # the grid's own states: no randomness
        return position_keys(encoding, grid, rng)
    seq = isinstance(seed, (list, tuple))
    items = list(seed) if seq else [seed]
    if not all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in items):
        return position_keys(encoding, grid, rng)    # e.g. a Generator passed as the seed
    key = (encoding, grid.rows, grid.cols, grid.d, seq, tuple(int(x) for x in items))
    hit = _KEYS_CACHE.get(key)
    if hit is not None:
        _KEYS_CACHE.move_to_end(key)
        keys, state = hit
        rng.bit_generator.state = state
        return keys.copy()
    keys = position_keys(encoding, grid, rng)
    if keys.nbytes <= _KEYS_CACHE_MAX_BYTES:
        _KEYS_CACHE[key] = (keys.copy(), rng.bit_generator.state)
        while len(_KEYS_CACHE) > _KEYS_CACHE_SIZE:
            _KEYS_CACHE.popitem(last=False)
    return keys


def build_executive(names, symbols, object_map, maze: Maze, config: AgentConfig,
                    n_goals: int | None = None) -> Executive:
    budget = config.max_leg_moves or 2 * maze.rows * maze.cols
    return Executive(names, symbols, object_map, config.theta, leg_budget=budget,
                     fail_on_revisit=config.paper,
                     end_symbol=policy_end_symbol(config.d, config.seed), n_goals=n_goals)


class PolicyEncoder:
    """Names ('k t h', ['k', 't']) -> policy hypervector (Eq. 13) ending in the end-of-policy
    symbol, seeded per config."""

    def __init__(self, names, symbols, config: AgentConfig):
        self.names, self.symbols = list(names), symbols
        self.end = policy_end_symbol(config.d, config.seed)
        self.rng = np.random.default_rng([config.seed, 15485863])

    def __call__(self, goals) -> np.ndarray:
        if isinstance(goals, str):
            goals = parse_policy_names(goals, self.names)
        for g in goals:
            if g not in self.names:
                raise SymbolError(f'unknown object {g!r}: known are {self.names}')
        return encode_policy([self.symbols[self.names.index(g)] for g in goals], self.rng,
                             end=self.end)


class Agent:
    """Everything for one maze: symbols, map, C_O, C_P and the executive."""

    def __init__(self, maze: Maze, config: AgentConfig = AgentConfig(), grid: GridCML | None = None,
                 map_seed: int | None = None, landmarks: bool = True):
        self.maze = maze
        self.landmarks = landmarks and not config.paper
        self.config = config
        self.grid = grid or shared_grid(maze.rows, maze.cols, config.d, config.seed)
        if (self.grid.rows, self.grid.cols) != maze.shape:
            raise MazeError(f'maze is {maze.shape[0]}x{maze.shape[1]} but the grid CML is '
                            f'{self.grid.rows}x{self.grid.cols}')
        self.map_seed = map_seed
        self.goal_names = maze.object_names            # what a policy may name
        self.graph = self.derive_graph()
        self.names = self.graph.names
        self.symbols = build_symbols(self.names, config)
        self.map = build_map(self.names, self.symbols, self.grid, self.graph.cells, config, map_seed)
        self.planner = ObjectPlanner(self.graph, self.symbols, config.theta,
                                     distance_aware=not config.paper, closed=maze.closed_doors)
        self.executive = build_executive(self.names, self.symbols, self.map, maze, config,
                                         n_goals=len(self.goal_names))
        self.policy_encoder = PolicyEncoder(self.goal_names, self.goal_symbols, config)

    @property
    def goal_symbols(self) -> np.ndarray:
        return self.symbols[:len(self.goal_names)]

    def derive_graph(self, anchors=None) -> ObjectGraph:
        """C_O's graph for the world as it is: line of sight plus landmarks (ours), or the
        line-of-sight graph alone (paper mode, or a world that brings its own object graph
        in ``maze.edges``, as Minigrid's rooms and doors do: ``landmarks=False``)."""
        return world_graph(self.maze, self.grid, self.landmarks, anchors)

    def encode_policy(self, goals) -> np.ndarray:
        return self.policy_encoder(goals)

    def close_door(self, name: str):
        """Close a door in the world and in C_O's gating (paper section 4.2). A door does
        not close on the robot: the one it stands in (or starts in, at home) is refused."""
        robot = self.executive.cell or self.maze.objects['h']
        if name in self.maze.objects and tuple(self.maze.objects[name]) == tuple(robot):
            raise MazeError(f'cannot close {object_long_name(name)}: the robot stands in it')
        self.maze.close_door(name)
        self.planner.close(name)
        ex = self.executive
        if ex.subgoal is not None and self.names[ex.subgoal] == name:
            ex.drop_subgoal()                     # replan from the last object
        self.world_edited()

    def open_door(self, name: str):
        self.maze.open_door(name)
        self.planner.open(name)
        self.world_edited()

    def move_object(self, name: str, cell):
        """Move an object: update its map entry and the object graph around it."""
        self.maze.move_object(name, cell)
        if not self.world_edited():
            self.map.set_position(name, self.maze.objects[name])
            self.planner.rebuild(self.graph)
        ex = self.executive
        if ex.subgoal is not None and self.names[ex.subgoal] == name:
            ex.refresh_subgoal()

    def world_edited(self) -> bool:
        """Re-derive the object graph after a world edit. The same nodes and edges: the edit
        was pure gating (the paper's door closing), and C_O plans on from where the robot
        stands with no edge inhibited (as object_planner does on each new layout). Otherwise the
        new graph is installed (C_O, symbols, map), the run carried over by name (every
        landmark stays a node). Returns whether the graph changed."""
        ex = self.executive
        graph = self.derive_graph(self.graph.landmark_cells())
        if graph.structure() == self.graph.structure():
            self.graph = graph
            self.planner.forget_traversed()
            return False
        self.graph, self.names = graph, graph.names
        self.symbols = build_symbols(self.names, self.config)
        self.map = build_map(self.names, self.symbols, self.grid, graph.cells, self.config,
                             self.map_seed)
        self.planner = ObjectPlanner(graph, self.symbols, self.config.theta,
                                     distance_aware=not self.config.paper,
                                     closed=self.maze.closed_doors)
        ex.retarget(self.names, self.symbols, self.map)
        return True

    def run(self, goals='k t h', start=None, max_moves: int | None = None,
            on_move=None, world=None, lookahead: bool = False) -> EpisodeResult:
        """Run Algorithm A.2 (core.episode) from ``start`` (home by default) until the
        policy is done. ``world``: the episode's World (default: this maze, cell by cell);
        ``lookahead``: C_P imagines its route on before each move, with the pocket-aware
        path tracker (core.episode.lookahead_step)."""
        goal_letters = (parse_policy_names(goals, self.goal_names) if isinstance(goals, str)
                        else list(goals))
        pos = tuple(start or self.maze.objects['h'])
        tracker = None if self.config.paper else ('pockets' if lookahead else 'visited')
        episode = Episode(self, world or World(self.maze), tracker=tracker,
                          lookahead=lookahead and not self.config.paper, on_move=on_move)
        walk = episode.run(goal_letters, pos, max_moves)
        ex = self.executive
        goal_cells = [self.maze.objects[g] for g in goal_letters]
        optimal = self.maze.optimal_moves(walk.path[0], goal_cells)
        reason = ex.reason
        if reason.startswith('unreachable') and optimal is not None:
            reason += ('; yet a BFS over the grid reaches every goal: the line-of-sight object '
                       'graph has no route there (landmarks are derived in ours mode only)')
        return EpisodeResult(ex.state == 'complete', list(ex.goals_reached), walk.moves,
                             walk.path, reason, list(ex.object_path), optimal, goal_letters)


def grid_only_walk(maze: Maze, grid: GridCML, start, goal, max_moves: int | None = None,
                   tracker: bool = False):
    """C_P + touch sensors alone from ``start`` to ``goal`` (paper section 4.1, Fig. 7).

    Returns (success, moves, reason). Without a tracker a revisited cell means the greedy
    policy is in a cycle: the paper's dithering.
    """
    pos, p_t, p_star = tuple(start), grid.state(start), grid.state(goal)
    seen, moves = {pos}, 0
    budget = max_moves or 2 * maze.rows * maze.cols
    while not grid.arrived(p_star, p_t):
        inhibit = tracker_inhibit(pos, seen) if tracker else None
        step = grid.step(p_star, p_t, maze.touch(pos), inhibit)
        if step is None:
            return False, moves, 'boxed in'
        pos = maze.move(pos, MOVES[step.move])
        p_t = step.next_state
        moves += 1
        if (not tracker and pos in seen) or moves > budget:
            return False, moves, 'dithering'
        seen.add(pos)
    return True, moves, ''
