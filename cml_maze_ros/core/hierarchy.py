"""The hierarchy of Algorithm A.2: policy -> object CML -> map -> grid CML -> touch sensors.

Paper section 3.5 (Fig. 6). The pieces are kept separate so the ROS node graph can run
each in its own process: ``ObjectPlanner`` (C_O), ``GridCML`` (C_P, in grid.py),
``Executive`` (policy + map, the decision logic of Algorithm A.2), and ``Agent``
holding them for one maze; ``Agent.run`` runs the one episode loop (core/episode.py).
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from . import hdc
from .cml import CML, PlanningError, directed_edges, gating_matrix
from .episode import Episode, World
from .grid import GridCML, shared_grid, tracker_inhibit
from .landmarks import ObjectGraph, derive_graph, line_of_sight_graph
from .mapping import (ENCODINGS, ObjectMap, SymbolError, decode_next, encode_policy, map_capacity,
                      position_keys)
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


def as_graph(source) -> ObjectGraph:
    """An ObjectGraph as it is, or the line-of-sight graph of a Maze."""
    return source if isinstance(source, ObjectGraph) else line_of_sight_graph(source)


class ObjectPlanner:
    """C_O: the object CML over the object-level graph (section 3.3): the maze's
    line-of-sight object graph, plus landmarks where objects are too sparse
    (landmarks.derive_graph).

    ``distance_aware`` (ours): edge weights are grid distances (the room distance, or a
    landmark segment's length), utilities use the resistance-weighted pseudo-inverse, and
    edges already traversed toward the current target are inhibited (the paper's remedy
    for weighted-graph dithering). Paper mode: unweighted, plain A⁺, no inhibition.
    ``source`` is an ObjectGraph or a Maze (its line-of-sight graph); ``closed`` the closed
    doors (default: the maze's). ``goal_only``: nodes C_O plans to but never through (a
    spot to put something down on): closed in the gating but while one is the target or
    the current node of a plan.
    """

    def __init__(self, source, symbols: np.ndarray, theta: float = 0.1,
                 distance_aware: bool = True, closed=None, actions=None):
        graph = as_graph(source)
        self.names = graph.names
        self.symbols = np.asarray(symbols)
        self.theta = theta
        self.distance_aware = distance_aware
        if closed is None:
            closed = getattr(source, 'closed_doors', ())
        self.closed: set[str] = set(closed)
        self.goal_only: set[str] = set()
        self._closed_goal_only: set[str] = set()   # the goal-only nodes closed now
        self.rebuild(graph, actions)

    def rebuild(self, source, actions=None):
        """(Re)derive edges and weights from the graph (or maze); states O never change
        (Eq. 4). ``actions``: edge actions A (d x e, in ``directed_edges`` order) learned
        elsewhere (the delta rule of an exploring agent) instead of computed by Eq. 4."""
        graph = as_graph(source)
        idx = {n: i for i, n in enumerate(self.names)}
        self.edges = directed_edges([(idx[a], idx[b]) for a, b in graph.edges])
        if self.distance_aware:
            self.weights = np.repeat(np.asarray(graph.weights, dtype=float), 2)
        else:
            self.weights = np.ones(len(self.edges))
        S = self.symbols.T.astype(float)
        self._incidence = self._chol = None
        if actions is None:
            self.cml = CML.computed(S, self.edges, None, self.theta)
            # A = S B (Eq. 4, B the node-edge incidence): A⁺ and U = A⁺ S follow from SᵀS
            self._incidence = np.zeros((S.shape[1], len(self.edges)))
            for k, (i, j) in enumerate(self.edges):
                self._incidence[j, k] += 1.0
                self._incidence[i, k] -= 1.0
            try:                                    # S = Q R, R from SᵀS = RᵀR
                self._chol = np.linalg.cholesky(S.T @ S).T
            except np.linalg.LinAlgError:           # dependent symbols: the direct way
                self._incidence = None
        else:
            self.cml = CML(S, actions, gating_matrix(self.edges, S.shape[1]), self.edges, self.theta)
        for name in self.closed | self._closed_goal_only:
            self.cml.close_node(idx[name])
        self._weigh_utilities()
        self.forget_traversed()

    def _gate_goal_only(self, i: int, j: int):
        """Close the goal-only nodes but the current one ``i`` and the target ``j``."""
        want = {n for n in self.goal_only if n in self.names} - {self.names[i], self.names[j]}
        if want == self._closed_goal_only:
            return
        for name in self._closed_goal_only - want - self.closed:
            self.cml.open_node(self.index(name))
        for name in want - self._closed_goal_only:
            self.cml.close_node(self.index(name))
        self._closed_goal_only = want
        self._weigh_utilities()

    def forget_traversed(self):
        """Clear the inhibition of edges traversed toward the current target (a fresh start,
        as after a rebuild)."""
        self._inhibited: set[int] = set()
        self._inhibit_key = None

    def _weigh_utilities(self):
        """Resistance-weighted A⁺ (ours): u minimises Σ w_k u_k² subject to A u = s* − s_t,
        so the largest utility follows the short (low-resistance) routes. The resistance of
        an edge is 1/G (weights as G = 1/w, section 2.1): a closed door's edges have G = 0,
        infinite resistance, so they drop out and utilities route around the door instead of
        pointing at it (and at the detours that lead back to it)."""
        if not self.distance_aware:
            return
        open_ = self.cml.G.sum(axis=1) > 0
        root = np.sqrt(self.weights[open_])
        if self._incidence is not None and open_.any():
            self._weigh_by_gram(open_, root)
            return
        A_pinv = np.zeros((len(self.edges), self.cml.A.shape[0]))
        if open_.any():
            A_pinv[open_] = (CML.pseudo_inverse(self.cml.A[:, open_] / root,
                                                self.cml.rcond).T / root).T
        self.cml.set_pseudo_inverse(A_pinv)

    def _weigh_by_gram(self, open_, root):
        """The same weighted A⁺ for A = S B (B the incidence), in the n-dimensional space
        of the states: with S = Q R, A_w = Q C for C = R B_w (B_w = B / √w over the open
        edges), so A_w⁺ = Cᵀ (C Cᵀ)⁺ Qᵀ (same singular values, the same rcond cut) and
        U = A⁺ S = Cᵀ (C Cᵀ)⁺ R: an n x n eigensolve and no product of length d. A⁺ itself
        is made only when asked for."""
        cml, S, R = self.cml, self.cml.S, self._chol
        C = R @ (self._incidence[:, open_] / root)
        lam, W = np.linalg.eigh(C @ C.T)
        sv = np.sqrt(np.clip(lam, 0.0, None))
        keep = sv > cml.rcond * sv.max() if sv.max() > 0 else np.zeros(len(sv), dtype=bool)
        core = (C.T @ ((W[:, keep] / lam[keep]) @ W[:, keep].T)) / root[:, None]
        U = np.zeros((len(self.edges), S.shape[1]))
        U[open_] = core @ R
        n_edges, d = len(self.edges), S.shape[0]

        def pinv():
            A_pinv = np.zeros((n_edges, d))
            A_pinv[open_] = core @ np.linalg.solve(R.T, S.T)     # core Qᵀ
            return A_pinv

        cml.set_utilities(U, pinv)

    def index(self, name: str) -> int:
        if name not in self.names:
            raise SymbolError(f'unknown object {name!r}: known are {self.names}')
        return self.names.index(name)

    def close(self, name: str):
        self.closed.add(name)
        self.cml.close_node(self.index(name))
        self._weigh_utilities()

    def close_all(self, names):
        """Close several nodes at once (one re-weighing of the utilities)."""
        for name in names:
            self.closed.add(name)
            self.cml.close_node(self.index(name))
        self._weigh_utilities()

    def open_all(self, names):
        """Open several nodes at once (one re-weighing of the utilities)."""
        for name in names:
            self.closed.discard(name)
            if name not in self._closed_goal_only:
                self.cml.open_node(self.index(name))
        self._weigh_utilities()

    def open(self, name: str):
        self.closed.discard(name)
        if name not in self._closed_goal_only:
            self.cml.open_node(self.index(name))
        self._weigh_utilities()

    def reachable(self, source: int, target: int) -> bool:
        """Is ``target`` reachable from ``source`` over edges whose gating is open?"""
        seen, frontier = {source}, [source]
        while frontier:
            i = frontier.pop()
            for k, _g in self.cml.leaving(i):
                j = self.edges[k][1]
                if j not in seen:
                    seen.add(j)
                    frontier.append(j)
        return target in seen

    def plan(self, target_hv: np.ndarray, current_hv: np.ndarray):
        """ô_{t+1} <- C_O(o*, o_t): the next subgoal's (index, hypervector, edge action k).

        Raises PlanningError with 'unreachable' when the gating leaves no way to o*.
        """
        j = self.cml.recover(target_hv)
        i = self.cml.recover(current_hv)
        if i is None or j is None:
            raise PlanningError('object planner: target or current object is not a known object')
        self._gate_goal_only(i, j)
        if j in self.cml.closed_nodes or not self.reachable(i, j):
            raise PlanningError(f'unreachable: {object_long_name(self.names[j])} cannot be '
                                f'reached from {object_long_name(self.names[i])} with the doors open now')
        if self.distance_aware and self._inhibit_key != j:
            self._inhibited, self._inhibit_key = set(), j
        if i == j:
            raise PlanningError('object planner: already at the target')
        if not self.distance_aware:
            step = self.cml.step(target_hv, current_hv)
            return step.next_node, self.symbols[step.next_node], step.action
        k = self.lookahead(i, j)
        if k is None and self._inhibited:
            self._inhibited = set()           # boxed in by its own inhibition: start afresh
            k = self.lookahead(i, j)
        if k is None:
            k = self.cml.best_action(i, j)
        if k is None:
            raise PlanningError(f'unreachable: no untraversed way on from '
                                f'{object_long_name(self.names[i])}')
        self._inhibited.update((k, k ^ 1))   # k ^ 1 is the reverse edge (directed_edges pairs)
        nxt = self.edges[k][1]
        return nxt, self.symbols[nxt], k

    def lookahead(self, i: int, j: int) -> int | None:
        """Choose the first edge by imagining, for each legal edge, the CML's own route on
        from its far end (Fig. 3b feedback) and committing to the shortest total length.
        Ties keep the CML's utility order."""
        g = self.cml.G[:, i].copy()
        g[list(self._inhibited)] = 0.0
        legal = np.flatnonzero(g > 0)
        if legal.size == 0:
            return None
        u = self.cml._U[:, j] - self.cml._U[:, i]
        best, best_cost = None, np.inf
        for k in legal[np.argsort(-u[legal], kind='stable')]:
            nxt = self.edges[k][1]
            route = self.cml.rollout(nxt, j, self._inhibited | {k, k ^ 1})
            if route is None:
                continue
            cost = self.weights[k] + self.weights[route].sum()
            if cost < best_cost - 1e-9:
                best, best_cost = int(k), cost
        return best


@dataclass
class Event:
    kind: str                 # subgoal_reached, goal_reached, complete, failed, new_policy
    detail: dict = field(default_factory=dict)


class Executive:
    """The policy/map executive: the decision logic of Algorithm A.2, without the planners.

    The caller asks ``needs_subgoal``; if true it runs C_O on ``subgoal_request()`` and
    hands the answer to ``accept_subgoal``, then drives C_P toward ``target_cell`` and
    reports every new position with ``observe``.
    """

    def __init__(self, names, symbols, object_map: ObjectMap, theta: float = 0.1,
                 leg_budget: int = 400, fail_on_revisit: bool = False,
                 end_symbol: np.ndarray | None = None, n_goals: int | None = None):
        self.end_symbol = end_symbol           # stops decoding; None: θ alone (the paper)
        # names[:n_goals] are the real objects a policy may name; the rest are landmarks,
        # waypoints of C_O and entries of the map, never goals.
        self.n_goals = len(names) if n_goals is None else int(n_goals)
        self.leg_budget = leg_budget
        self.fail_on_revisit = fail_on_revisit   # paper mode: a revisited cell is dithering
        self.leg_cells: set = set()
        self.leg_moves = 0
        self.names = list(names)
        self.symbols = np.asarray(symbols)
        self.map = object_map
        self.theta = theta
        self.state = 'idle'
        self.reason = ''
        self.policy = None
        self.goal: int | None = None
        self.current: int | None = None        # o_t, the last object the robot stood on
        self.subgoal: int | None = None        # ô_{t+1}
        self.target_cell = None
        self.cell = None
        self.goals_reached: list[str] = []
        self.object_path: list[str] = []

    @property
    def symbols(self) -> np.ndarray:
        return self._symbols

    @symbols.setter
    def symbols(self, value):
        self._symbols = np.asarray(value)
        self._codebook = hdc.Codebook(self._symbols)     # recovers subgoals over every node
        self.goal_codebook = hdc.Codebook(self._symbols[:self.n_goals])   # decodes policies

    def retarget(self, names, symbols, object_map: ObjectMap):
        """Take a new object-level graph's nodes and map (landmarks re-derived after a world
        edit), keeping the run: goal, last object and subgoal are carried over by name; a
        subgoal that is no longer a node sends the robot back to its last object first."""
        index = {n: i for i, n in enumerate(names)}
        goal, current, subgoal = (None if i is None else index.get(self.names[i])
                                  for i in (self.goal, self.current, self.subgoal))
        self.names, self.symbols, self.map = list(names), np.asarray(symbols), object_map
        self.goal, self.current = goal, current
        if self.subgoal is not None and subgoal is None:
            subgoal = current
        self.subgoal = None
        if subgoal is not None:
            self._set_subgoal(subgoal)
        elif self.target_cell is not None:
            self.target_cell = None

    # --- policy -------------------------------------------------------------------
    def set_policy(self, policy_hv: np.ndarray):
        """Accept a policy hypervector (Eq. 13) and start its first goal from here."""
        policy_hv = hdc.validate(policy_hv, self.symbols.shape[1], bipolar=True, name='policy')
        decoded = decode_next(policy_hv, self.goal_codebook, self.theta, self.end_symbol)
        if decoded[1] is None:
            raise SymbolError('policy names no known object: its first goal matches nothing')
        self.policy = policy_hv
        self.goals_reached = []
        self.state = 'running'
        self.reason = ''
        self._advance_goal(decoded)
        if self.subgoal is not None and self.cell is not None and self.subgoal != self.goal:
            self._reanchor()

    def _reanchor(self):
        """New policy mid-leg: head for the nearer of the two objects the robot is between."""
        cands = [c for c in (self.current, self.subgoal) if c is not None]
        dist = [sum(abs(a - b) for a, b in zip(self.map.positions[self.names[c]], self.cell))
                for c in cands]
        anchor = cands[int(np.argmin(dist))]
        if self.map.positions[self.names[anchor]] == self.cell:
            self.subgoal, self.target_cell = None, None
            self.current = anchor
        else:
            self._set_subgoal(anchor)

    def _advance_goal(self, decoded=None):
        """ρ_-1(policy) -> next goal o*, or complete when no object matches (Alg. A.2).
        ``decoded``: that decode_next already made of the current policy."""
        self.policy, idx = decoded or decode_next(self.policy, self.goal_codebook, self.theta,
                                                  self.end_symbol)
        self.goal = idx
        if idx is None:
            self.state = 'complete'
            self.subgoal, self.target_cell = None, None
        elif self.current == idx and self.subgoal is None:
            self._goal_done()

    def _goal_done(self):
        self.goals_reached.append(self.names[self.goal])
        self._advance_goal()

    # --- planning requests --------------------------------------------------------
    @property
    def needs_subgoal(self) -> bool:
        return self.state == 'running' and self.subgoal is None

    def subgoal_request(self):
        """(o*, o_t) for the object planner."""
        if self.current is None:
            raise PlanningError('map miss: the robot is not on any object the map knows')
        return self.symbols[self.goal], self.symbols[self.current]

    def next_request(self):
        """The (o*, o_t) that ``subgoal_request()`` will return once the robot reaches the
        current subgoal, if nothing changes on the way (no new policy, door or object edit),
        or None when no object query follows that arrival (no subgoal, or the policy ends
        there). Lets a caller ask C_O one leg ahead: C_O is deterministic, so its answer to
        the same (o*, o_t) on the same graph is the one it would give at the arrival."""
        if self.state != 'running' or self.subgoal is None:
            return None
        goal, policy = self.goal, self.policy
        while goal == self.subgoal:             # arriving completes this goal: peek the next
            policy, goal = decode_next(policy, self.goal_codebook, self.theta, self.end_symbol)
            if goal is None:
                return None
        return self.symbols[goal], self.symbols[self.subgoal]

    def accept_subgoal(self, subgoal_hv: np.ndarray):
        """Take C_O's ô_{t+1}; its position p* = rec(ô ⊙ map, P_O) becomes the grid target."""
        idx = self._codebook.recover(subgoal_hv, self.theta)
        if idx is None:
            raise PlanningError('subgoal hypervector matches no known object')
        self._set_subgoal(idx)

    def _set_subgoal(self, idx: int):
        found = self.map.query_position(self.symbols[idx])
        if found is None or found[0] != self.names[idx]:
            self.fail(f'map miss: the map does not recover the position of '
                      f'{object_long_name(self.names[idx])}')
            return
        self.subgoal, self.target_cell = idx, found[1]
        self.leg_cells, self.leg_moves = ({self.cell} if self.cell else set()), 0

    def fail(self, reason: str):
        self.state, self.reason = 'failed', reason
        self.subgoal = self.target_cell = None

    def world_ended(self, success: bool, reason: str = '') -> list[Event]:
        """The world ended the episode before the policy did (a Minigrid mission met on
        the way there, a time limit): complete when it says the task succeeded, else fail
        with its ``reason``."""
        if self.state != 'running':
            return []
        if not success:
            self.fail(reason or 'the world ended the episode')
            return [Event('failed', {'reason': self.reason})]
        self.state, self.subgoal, self.target_cell = 'complete', None, None
        return [Event('complete', {'by': 'world'})]

    # --- observations -------------------------------------------------------------
    def arrival(self, cell, seen, moved: bool = False) -> list[Event]:
        """The world acted at the subgoal (picked up a key, opened a door, stepped through):
        the robot stands at ``cell`` (reached by a move of the leg when ``moved``) and the
        map is queried at ``seen``, the subgoal's cell, then where the robot is."""
        cell, seen = tuple(cell), tuple(seen)
        events = []
        if moved and cell != self.cell:
            events += self.observe(cell, moved=True)
        events += self.observe(seen)
        if seen != cell:
            self.observe(cell)                 # the robot is where it is, next to it
        return events

    def observe(self, cell, moved: bool = False) -> list[Event]:
        """A new robot position p_t: query the map for an object here (o_t = map ⊙ p_t).

        ``moved`` marks a position reached by a move of the current leg, which is checked
        for dithering (a revisit in paper mode, or the leg's move budget running out).
        """
        self.cell = (int(cell[0]), int(cell[1]))
        events = []
        if self.state not in ('running', 'idle'):
            return events
        if moved and self.target_cell is not None and self.cell != tuple(self.target_cell):
            self.leg_moves += 1
            if self.fail_on_revisit and self.cell in self.leg_cells:
                self.fail(f'dithering: robot revisits {self.cell} on its way to {self.target_cell}')
            elif self.leg_moves > self.leg_budget:
                self.fail(f'dithering: no arrival at {self.target_cell} within '
                          f'{self.leg_budget} moves')
            self.leg_cells.add(self.cell)
            if self.state == 'failed':
                return [Event('failed', {'reason': self.reason})]
        if self.current is None and self.subgoal is None:
            found = self.map.object_at(self.cell)
            if found is not None:
                self.current = self.names.index(found)
                self.object_path.append(found)
        if self.target_cell is None or self.cell != tuple(self.target_cell):
            return events
        # Arrived at p*: the map tells which object is here.
        found = self.map.object_at(self.cell)
        if found is None or found != self.names[self.subgoal]:
            self.fail(f'map miss: at {self.cell} the map returns {found!r}, expected '
                      f'{self.names[self.subgoal]!r}')
            return [Event('failed', {'reason': self.reason})]
        self.current, self.subgoal, self.target_cell = self.subgoal, None, None
        self.object_path.append(found)
        events.append(Event('subgoal_reached', {'object': found}))
        if self.state == 'running' and self.current == self.goal:
            self._goal_done()
            events.append(Event('goal_reached', {'goal': self.goals_reached[-1]}))
            if self.state == 'complete':
                events.append(Event('complete', {}))
        return events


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
_KEYS_CACHE_MAX_BYTES = 8 << 20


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
            ex.subgoal = ex.target_cell = None    # replan from the last object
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
            ex._set_subgoal(ex.subgoal)

    def world_edited(self) -> bool:
        """Re-derive the object graph after a world edit. The same nodes and edges: the edit
        was pure gating (the paper's door closing) and nothing else changes. Otherwise the
        new graph is installed (C_O, symbols, map), the run carried over by name (every
        landmark stays a node). Returns whether the graph changed."""
        ex = self.executive
        graph = self.derive_graph(self.graph.landmark_cells())
        if graph.structure() == self.graph.structure():
            self.graph = graph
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
