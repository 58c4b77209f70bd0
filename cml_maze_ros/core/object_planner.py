"""C_O, the object CML over the object-level graph (section 3.3), and the module that
answers object queries with it for both buses."""
from __future__ import annotations

import numpy as np

from .cml import CML, PlanningError, directed_edges, gating_matrix
from .landmarks import ObjectGraph, line_of_sight_graph
from .mapping import SymbolError
from .world import object_long_name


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
        u = self.cml.edge_utilities(i, j)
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


class ObjectPlannerModule:
    """C_O for one robot as both buses wire it: object graphs and door edits in, each
    object query (o*, o_t) answered with the next subgoal ô_{t+1} (:meth:`answer`).

    Given knowledge, the graph comes with each layout (:meth:`take_graph`). Learning
    (``knowledge: explore``), C_O is that of a learned graph (core/explore.LearnedGraph,
    :meth:`learn_from`): its edges with their measured lengths and delta-rule actions,
    rebuilt whenever the graph's ``version`` moved on (a node found, an edge trained: by
    the exploring executive itself, or merged from its discoveries).
    """

    def __init__(self, symbols_for=None, theta: float = 0.1, distance_aware: bool = True):
        self.symbols_for = symbols_for        # names -> their symbols (seeded by name)
        self.theta, self.distance_aware = theta, distance_aware
        self.learned = None
        self.planner: ObjectPlanner | None = None
        self._version = None                  # the learned graph's version C_O was built at

    def take_graph(self, graph: ObjectGraph, closed=(), goal_only=()):
        """A layout's object graph: the same nodes keep C_O's states O and actions A (its
        edges and weights re-derived, closures re-applied); new nodes make a new C_O."""
        if self.planner is None or self.planner.names != graph.names:
            self.planner = ObjectPlanner(graph, self.symbols_for(graph.names), self.theta,
                                         distance_aware=self.distance_aware, closed=closed)
            self.planner.goal_only = set(goal_only)
        else:
            self.planner.closed = set(closed)
            self.planner.goal_only = set(goal_only)
            self.planner.rebuild(graph)

    def learn_from(self, graph):
        """Plan on a learned graph from now on (it may grow between queries)."""
        self.learned, self.planner, self._version = graph, None, None

    @property
    def ready(self) -> bool:
        return self.planner is not None or self.learned is not None

    def current(self) -> ObjectPlanner:
        """C_O as it stands: the layout's, or the learned graph's."""
        graph = self.learned
        if graph is not None and self._version != graph.version:
            if not graph.edges:
                raise PlanningError('object planner: no edge learned yet')
            self.planner = ObjectPlanner(graph.graph(), graph.symbols(), self.theta,
                                         distance_aware=True, closed=(), actions=graph.actions)
            self._version = graph.version
        if self.planner is None:
            raise PlanningError('object planner: no object graph yet')
        return self.planner

    def door(self, name: str, closing: bool):
        """Close (zero its edges in G) or open a door of C_O's graph."""
        planner = self.current()
        (planner.close if closing else planner.open)(name)

    def answer(self, target_hv, current_hv):
        """(index, ô_{t+1}) for the query (o*, o_t); raises PlanningError."""
        index, subgoal, _edge = self.current().plan(target_hv, current_hv)
        return index, subgoal

    def edge_utilities(self, target_hv, current_hv) -> np.ndarray:
        """C_O's utilities u over its edges for the query (the edge_action topic)."""
        cml = self.current().cml
        return cml.edge_utilities(cml.recover(current_hv), cml.recover(target_hv))
