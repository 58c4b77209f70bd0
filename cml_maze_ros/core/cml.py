"""Cognitive map learner (CML): node states S, edge actions A, gating G.

Paper section 2.1 and Algorithm A.1. A CML over a graph of n nodes and e directed edges
holds S (d x n), A (d x e) and G (e x n). It is built by the delta rule (Eq. 1-3) or
computed directly (Eq. 4), and plans one step at a time (Eq. 5-6).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import hdc


# Largest edge count for which CML.pseudo_inverse works on the e x e Gram matrix.
_GRAM_MAX = 256


class PlanningError(ValueError):
    """A planning request cannot be served (unknown state, no legal action...)."""


@dataclass
class Step:
    """One CML step C(s*, s_t) -> (a_t, ŝ_{t+1}) (Eq. 14)."""

    action: int            # index of the chosen edge action (column of A)
    action_vector: np.ndarray
    next_state: np.ndarray  # ŝ_{t+1} = s_t + a_t (Eq. 6)
    source: int            # recovered current node i
    target: int            # recovered target node j
    next_node: int         # node the chosen edge leads to
    utilities: np.ndarray  # u = A⁺(s* − s_t) (Eq. 5)
    gating: np.ndarray     # g_i = G[:, i]


def directed_edges(undirected):
    """Both directions of every undirected edge: [(i, j), (j, i), ...] — e = 2 x edges."""
    out = []
    for i, j in undirected:
        out.append((i, j))
        out.append((j, i))
    return out


def gating_matrix(edges, n: int, weights=None) -> np.ndarray:
    """G (e x n): G[k, i] = 1/w_k if edge k leaves node i, else 0 (unweighted: w = 1)."""
    G = np.zeros((len(edges), n))
    for k, (i, _j) in enumerate(edges):
        w = 1.0 if weights is None else float(weights[k])
        if w <= 0:
            raise PlanningError(f'edge weight must be positive, got {w} for edge {k}')
        G[k, i] = 1.0 / w
    return G


def compute_actions(S: np.ndarray, edges) -> np.ndarray:
    """Edge actions computed directly, a_ij = s_j − s_i for the edge i → j (Eq. 4).

    (The paper writes a_ij = s_i − s_j with its own index order; the sign is fixed by
    Eq. 1, s_{t+1} = s_t + a_t.)
    """
    src = np.array([i for i, _ in edges], dtype=int)
    dst = np.array([j for _, j in edges], dtype=int)
    return S[:, dst] - S[:, src]


def train_delta_rule(n: int, edges, d: int, rng: np.random.Generator, lr: float = 0.1,
                     tol: float = 1e-9, max_epochs: int = 20000,
                     S0: np.ndarray | None = None, A0: np.ndarray | None = None,
                     learn_states: bool = True, learn_actions: bool = True):
    """Train S and A by the local delta rule (Eq. 1-3), updates summed per epoch.

    For every edge i -(k)-> j: prediction ŝ = s_i + a_k (Eq. 1); Δa_k = l (s_j − ŝ) (Eq. 2);
    Δs_j = l (ŝ − s_j) (Eq. 3, applied to the arriving state as in Stöckl et al.: moving
    s_t instead would grow the error). S starts N(0, 0.1²) and A N(0, 1) unless given.
    Stops when the largest prediction error changes by less than ``tol`` (relative).
    Returns (S, A, epochs, final max error).
    """
    S = rng.normal(0.0, 0.1, size=(d, n)) if S0 is None else np.array(S0, dtype=float)
    A = rng.normal(0.0, 1.0, size=(d, len(edges))) if A0 is None else np.array(A0, dtype=float)
    src = np.array([i for i, _ in edges])
    dst = np.array([j for _, j in edges])
    # Scatter-add of per-edge errors into their arrival node, as a dense (e x n) matrix.
    into = np.zeros((len(edges), n))
    into[np.arange(len(edges)), dst] = 1.0
    scale = max(np.abs(A).max(), 1e-12)
    err_max = np.inf
    for epoch in range(1, max_epochs + 1):
        predicted = S[:, src] + A                      # Eq. 1
        error = S[:, dst] - predicted                  # s_{t+1} − ŝ_{t+1}
        if learn_actions:
            A = A + lr * error                         # Eq. 2
        if learn_states:
            S = S - lr * (error @ into)                # Eq. 3 (summed over the epoch)
        new_max = float(np.abs(error).max())
        if abs(err_max - new_max) < tol * scale and new_max < np.sqrt(tol) * scale:
            return S, A, epoch, new_max
        err_max = new_max
    return S, A, max_epochs, err_max


def winner_take_all(scores: np.ndarray, rel_tol: float = 1e-6) -> int:
    """Index of the largest score (WTA of Eq. 6); near-exact ties (symmetric graphs give
    exactly equal utilities) go to the lowest index, so float noise cannot decide them."""
    top = scores.max()
    return int(np.flatnonzero(scores >= top - rel_tol * max(abs(top), 1e-12))[0])


class CML:
    """A cognitive map learner over an explicit directed graph.

    S: (d, n) node states; A: (d, e) edge actions; G: (e, n) gating; ``edges[k] = (i, j)``.
    """

    def __init__(self, S: np.ndarray, A: np.ndarray, G: np.ndarray, edges, theta: float = 0.1,
                 rcond: float = 1e-3):
        self.S = np.asarray(S, dtype=float)
        self.A = np.asarray(A, dtype=float)
        self.G = np.asarray(G, dtype=float)
        self.edges = [tuple(map(int, e)) for e in edges]
        self.theta = hdc.check_threshold(theta)
        self.d, self.n = self.S.shape
        if self.A.shape != (self.d, len(self.edges)) or self.G.shape != (len(self.edges), self.n):
            raise PlanningError(f'inconsistent CML shapes S{self.S.shape} A{self.A.shape} '
                                f'G{self.G.shape} for {len(self.edges)} edges')
        self.G_base = self.G.copy()
        self._leaving = None                  # per node: its open leaving edges (leaving())
        self._ranked: dict = {}               # target -> (U, ranked(target)), with _leaving
        self._rank_index = None               # (_leaving, its edges, their nodes, gating)
        self.closed_nodes: set[int] = set()
        self.rcond = rcond
        # A⁺ and U = A⁺ S are computed from A on first use (ObjectPlanner installs its own
        # weighted A⁺ right away, so the plain one is often never needed).
        self._A_pinv = self._U_cache = None
        self._pinv_factory = None
        self._next = np.array([j for _, j in self.edges])
        self._codebook = hdc.Codebook(self.S.T)

    @staticmethod
    def pseudo_inverse(A: np.ndarray, rcond: float) -> np.ndarray:
        """A⁺ (Eq. 5). A is rank-deficient for a graph (rank <= n − 1: the differences
        s_j − s_i span at most n − 1 directions), so singular values below ``rcond`` x the
        largest are dropped instead of being inverted into noise.

        For the usual tall, narrow A (d x e with e small) the singular values and right
        singular vectors come from the small e x e Gram matrix AᵀA (s² = its eigenvalues),
        so A⁺ = V diag(1/s²) Vᵀ Aᵀ costs two matrix products and an e x e eigensolve
        instead of an SVD of the whole d x e matrix (a multithreaded LAPACK call that is
        slow and erratic on small matrices); the result agrees with np.linalg.pinv to
        ~1e-13 relative. Other shapes and non-finite input go to np.linalg.pinv.
        """
        A = np.asarray(A)
        if (A.ndim != 2 or not 0 < A.shape[1] <= min(_GRAM_MAX, A.shape[0])
                or not np.isrealobj(A) or not np.isscalar(rcond) or not np.isfinite(A).all()):
            return np.linalg.pinv(A, rcond=rcond)
        A = A.astype(float, copy=False)
        lam, V = np.linalg.eigh(A.T @ A)
        s = np.sqrt(np.clip(lam, 0.0, None))
        keep = s > rcond * s.max()
        Vk = V[:, keep]
        return (Vk / lam[keep]) @ (Vk.T @ A.T)

    def set_pseudo_inverse(self, A_pinv: np.ndarray):
        """Install A⁺ and cache U = A⁺ S, so that for recovered states
        u = A⁺(s_j − s_i) = U[:, j] − U[:, i] (Eq. 5 by linearity) costs e subtractions."""
        self._A_pinv = A_pinv
        self._U_cache = A_pinv @ self.S
        self._pinv_factory = None

    def set_utilities(self, U: np.ndarray, pinv_factory):
        """Install U = A⁺ S as computed elsewhere (without A⁺: for A = S B, U follows from
        the small Gram matrix SᵀS), with A⁺ itself made by ``pinv_factory()`` on first use."""
        self._U_cache = U
        self._A_pinv = None
        self._pinv_factory = pinv_factory

    def _default_pseudo_inverse(self):
        """The plain A⁺ of A (and U = A⁺ S) for whichever of the two is not installed yet."""
        A_pinv = self.pseudo_inverse(self.A, self.rcond)
        if self._A_pinv is None:
            self._A_pinv = A_pinv
        if self._U_cache is None:
            self._U_cache = A_pinv @ self.S

    @property
    def A_pinv(self) -> np.ndarray:
        if self._A_pinv is None and self._pinv_factory is not None:
            self._A_pinv = self._pinv_factory()
        elif self._A_pinv is None:
            self._default_pseudo_inverse()
        return self._A_pinv

    @A_pinv.setter
    def A_pinv(self, value):
        self._A_pinv = value

    @property
    def _U(self) -> np.ndarray:
        if self._U_cache is None:
            self._default_pseudo_inverse()
        return self._U_cache

    @_U.setter
    def _U(self, value):
        self._U_cache = value

    @classmethod
    def computed(cls, S, edges, weights=None, theta=0.1) -> 'CML':
        """CML with A computed directly from S (Eq. 4) and G from the edge weights."""
        S = np.asarray(S, dtype=float)
        return cls(S, compute_actions(S, edges), gating_matrix(edges, S.shape[1], weights),
                   edges, theta)

    @classmethod
    def trained(cls, n, edges, d, rng, weights=None, theta=0.1, **kw) -> 'CML':
        """CML with S and A learned by the delta rule (Eq. 1-3)."""
        S, A, _epochs, _err = train_delta_rule(n, edges, d, rng, **kw)
        return cls(S, A, gating_matrix(edges, n, weights), edges, theta)

    # --- recovery and one step -------------------------------------------------
    def recover(self, x) -> int | None:
        """rec(x, S, θ) (Eq. 11) over the node states."""
        return self._codebook.recover(x, self.theta)

    def edge_utilities(self, i: int, j: int) -> np.ndarray:
        """u = A⁺ (s_j − s_i) over every edge, from node i toward node j (Eq. 5)."""
        return self._U[:, j] - self._U[:, i]

    def utilities(self, s_target: np.ndarray, s_current: np.ndarray) -> np.ndarray:
        """u = A⁺ (s* − s_t) (Eq. 5)."""
        return self.A_pinv @ (s_target - s_current)

    def step(self, s_target, s_current, inhibited=()) -> Step | None:
        """One step of Algorithm A.1: C(s*, s_t) -> (a_t, ŝ_{t+1}).

        Both inputs are recovered over S first (None when either is not a state — the
        paper's "return 0"). Winner-take-all runs among legal actions only (gating > 0 and
        not ``inhibited``), taking the largest legal utility even when it is negative.
        Returns None when s* equals s_t; raises PlanningError when no action is legal.
        """
        j = self.recover(s_target)
        i = self.recover(s_current)
        if i is None or j is None:
            return None
        if i == j:
            return None
        k = self.best_action(i, j, inhibited)
        if k is None:
            raise PlanningError(f'no legal action from node {i} toward node {j}')
        a = self.A[:, k]
        u = self._U[:, j] - self._U[:, i]
        return Step(k, a, self.S[:, i] + a, i, j, int(self._next[k]), u, self.G[:, i].copy())  # Eq. 6

    def best_action(self, i: int, j: int, inhibited=()) -> int | None:
        """The WTA edge from node i toward node j on recovered indices (None if none legal).

        Only the utilities of the edges leaving i can win, so only those are formed:
        u_k = U[k, j] − U[k, i] (Eq. 5 on the recovered states), scored g_k u_k and
        compared with winner_take_all's tie rule, in the same float arithmetic as the
        whole vector (a planner's rollouts take hundreds of these steps per decision)."""
        U, scores, legal = self._U, [], []
        for k, g in self.leaving(i):
            if k not in inhibited:
                legal.append(k)
                scores.append(g * (U[k, j] - U[k, i]))
        if not legal:
            return None
        top = max(scores)
        if top != top or any(x != x for x in scores):   # NaN: numpy's max semantics
            return int(legal[winner_take_all(np.array(scores))])
        floor = top - 1e-6 * max(abs(top), 1e-12)
        return int(next(k for k, x in zip(legal, scores) if x >= floor))

    def leaving(self, i: int) -> list:
        """[(k, g_k)] of the open edges leaving node i (gating > 0), in edge order."""
        if self._leaving is None:
            self._leaving = [[] for _ in range(self.n)]
            self._ranked = {}
            ks, nodes = np.nonzero(self.G > 0)
            for k, node in sorted(zip(ks.tolist(), nodes.tolist())):
                self._leaving[node].append((k, self.G[k, node]))
        return self._leaving[i]

    def ranked(self, j: int) -> list:
        """Toward node j, per node: [(score, k)] of its open leaving edges, best score
        first (equal scores in edge order), the scores g_k (U[k, j] − U[k, i]) as
        best_action forms them; None for a node with a NaN score. Made for all nodes at
        once and kept while the gating and U stay (a rollout asks it at every step)."""
        self.leaving(0)
        U = self._U
        cached = self._ranked.get(j)
        if cached is not None and cached[0] is U:
            return cached[1]
        if self._rank_index is None or self._rank_index[0] is not self._leaving:
            pairs = [(k, i, g) for i, edges in enumerate(self._leaving) for k, g in edges]
            ks, srcs, gs = (np.array(v) for v in zip(*pairs)) if pairs else ([], [], [])
            self._rank_index = (self._leaving, np.asarray(ks, dtype=int),
                                np.asarray(srcs, dtype=int), np.asarray(gs, dtype=float))
        _, ks, srcs, gs = self._rank_index
        per = [[] for _ in range(self.n)]
        if len(ks):
            scores = gs * (U[ks, j] - U[ks, srcs])
            order = np.lexsort((ks, -scores, srcs))
            for x, k, i in zip(scores[order].tolist(), ks[order].tolist(), srcs[order].tolist()):
                per[i].append((x, k))
            for i in set(srcs[np.isnan(scores)].tolist()):
                per[i] = None
        self._ranked[j] = (U, per)
        return per

    def rollout(self, i: int, j: int, inhibited=(), max_steps: int | None = None):
        """Imagined route i -> j by feeding ŝ_{t+1} back as s_t (Fig. 3b), each edge used
        once; returns the list of edge indices, or None if it does not arrive.
        (Edges come in reverse pairs 2m, 2m+1 as ``directed_edges`` makes them.)
        Each step is best_action's choice, read off ``ranked(j)``: the first unused edge
        sets the top score, and of the unused ones within best_action's tolerance of it
        the first in edge order wins."""
        used, route, ranked = set(inhibited), [], self.ranked(j)
        for _ in range(max_steps or 2 * self.n):
            if i == j:
                return route
            k = self._ranked_choice(ranked[i], used) if ranked[i] is not None \
                else self.best_action(i, j, used)
            if k is None:
                return None
            route.append(k)
            used.update((k, k ^ 1))
            i = int(self._next[k])
        return route if i == j else None

    @staticmethod
    def _ranked_choice(edges, used) -> int | None:
        best = floor = None
        for x, k in edges:
            if k in used:
                continue
            if best is None:
                best, floor = k, x - 1e-6 * max(abs(x), 1e-12)
            elif x >= floor:
                best = min(best, k)
            else:
                break
        return best

    def plan(self, source: int, target: int, max_steps: int | None = None) -> list[int] | None:
        """Full node path by feeding ŝ_{t+1} back as s_t (Fig. 3b); None if it cycles."""
        path, here = [source], source
        limit = max_steps or 4 * self.n
        while here != target and len(path) <= limit:
            step = self.step(self.S[:, target], self.S[:, here])
            if step is None:
                return None
            here = step.next_node
            path.append(here)
        return path if here == target else None

    # --- edits -----------------------------------------------------------------
    def _apply_closures(self):
        """G = base gating with every edge to or from a closed node zeroed."""
        self.G = self.G_base.copy()
        self._leaving = None
        for k, (i, j) in enumerate(self.edges):
            if i in self.closed_nodes or j in self.closed_nodes:
                self.G[k, :] = 0.0

    def close_node(self, node: int):
        """Closing a door: zero the gating of all edge actions to or from ``node``."""
        self.closed_nodes.add(int(node))
        self._apply_closures()

    def open_node(self, node: int):
        """Re-open a closed node (other closures stay)."""
        self.closed_nodes.discard(int(node))
        self._apply_closures()

    def set_weights(self, weights):
        """Re-encode edge weights in the gating as 1/w (paper section 2.1), keeping closures."""
        self.G_base = gating_matrix(self.edges, self.n, weights)
        self._apply_closures()
