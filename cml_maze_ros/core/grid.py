"""The grid position CML C_P: shared actions, lattice node states, touch-sensor gating.

Paper section 3.3 and 4.1. An R x C grid with four shared edge actions (a_s, a_e random,
a_n = −a_s, a_w = −a_e); node states P are learned from zeros over all directed grid
edges; utility u = Aᵀ(p* − p_t) (Eq. 20); the gating vector is the touch sensors
g = [E, S, N, W] (Eq. 15).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import hdc
from .cml import winner_take_all
from .world import DELTAS, MOVES


def grid_edges(rows: int, cols: int):
    """All directed edges of the R x C grid as (src, dst, move index in E,S,N,W order).

    A 10 x 20 grid has 740 of them.
    """
    out = []
    for r in range(rows):
        for c in range(cols):
            for m, name in enumerate(MOVES):
                dr, dc = DELTAS[name]
                nr, nc = r + dr, c + dc
                if 0 <= nr < rows and 0 <= nc < cols:
                    out.append((r * cols + c, nr * cols + nc, m))
    return out


def grid_actions(a_s: np.ndarray, a_e: np.ndarray) -> np.ndarray:
    """The four shared actions as columns in [E, S, N, W] order: a_e, a_s, −a_s, −a_e."""
    return np.stack([a_e, a_s, -a_s, -a_e], axis=1).astype(float)


def train_grid_states(actions: np.ndarray, rows: int, cols: int, lr: float = 0.2,
                      tol: float = 1e-10, max_epochs: int = 200000):
    """Learn P from zeros by the delta rule (Eq. 1-3) over every directed grid edge.

    Each epoch sums, over all edges i -(m)-> j, Δp_j = l (p_i + a_m − p_j) (Eq. 3 on the
    arriving state; A is fixed). Starting from zeros, every update is a combination of the
    action vectors, so P stays in their span for the whole run: the rule is run exactly in
    that (here 2-D) basis, P = Q X, which is the same trajectory at a fraction of the cost.
    Returns (P as (d, n), epochs).
    """
    Q, R = np.linalg.qr(actions)                 # actions = Q R, Q orthonormal (d x 4)
    rank = int(np.sum(np.abs(np.diag(R)) > 1e-9 * np.abs(R).max()))
    Q, R = Q[:, :rank], R[:rank]
    edges = np.array(grid_edges(rows, cols))
    src, dst, move = edges[:, 0], edges[:, 1], edges[:, 2]
    n = rows * cols
    Y = R[:, move]                               # the per-edge actions in Q coordinates
    into = np.zeros((len(edges), n))
    into[np.arange(len(edges)), dst] = 1.0
    X = np.zeros((rank, n))
    scale = np.abs(Y).max()
    for epoch in range(1, max_epochs + 1):
        error = X[:, src] + Y - X[:, dst]        # ŝ_{t+1} − s_{t+1}
        delta = lr * (error @ into)
        X += delta
        if np.abs(delta).max() < tol * scale:
            return Q @ X, epoch
    return Q @ X, max_epochs


def compute_grid_states(a_s: np.ndarray, a_e: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """The converged lattice computed directly: p(r, c) = (r − r̄) a_s + (c − c̄) a_e.

    Training from zeros keeps the mean state at zero (every edge has its reverse), so
    the fixed point is this zero-mean lattice.
    """
    r = np.arange(rows) - (rows - 1) / 2
    c = np.arange(cols) - (cols - 1) / 2
    coeff_r = np.repeat(r, cols)
    coeff_c = np.tile(c, rows)
    return np.outer(a_s, coeff_r) + np.outer(a_e, coeff_c)


class GridStep:
    """One move of C_P: ``move`` (index into MOVES: E, S, N, W), ``next_state`` p_{t+1} =
    p_t + a (path integration), the utilities u = Aᵀ(p* − p_t) (Eq. 20) and the gating g
    (touch sensors [E, S, N, W], Eq. 15, possibly inhibited) it was chosen from: as Python
    floats in ``u`` and ``g``, as arrays in ``utilities`` and ``gating``."""

    __slots__ = ('move', 'next_state', 'u', 'g')

    def __init__(self, move: int, next_state: np.ndarray, u: list, g: list):
        self.move, self.next_state, self.u, self.g = move, next_state, u, g

    @property
    def utilities(self) -> np.ndarray:
        return np.array(self.u, dtype=float)

    @property
    def gating(self) -> np.ndarray:
        return np.array(self.g, dtype=float)


class GridCML:
    """C_P on an R x C grid. ``P`` is (d, R*C), row-major cells; ``A`` is (d, 4) in E,S,N,W."""

    def __init__(self, rows: int = 10, cols: int = 20, d: int = 1000, seed: int = 0,
                 trained: bool = True):
        hdc.check_dim(d)
        if rows < 1 or cols < 1:
            raise ValueError(f'grid must have at least one row and column, got {rows}x{cols}')
        self.rows, self.cols, self.d = int(rows), int(cols), int(d)
        rng = np.random.default_rng(seed)
        self.a_s, self.a_e = hdc.random_bipolar(rng, 2, d).astype(float)
        self.A = grid_actions(self.a_s, self.a_e)
        if trained:
            self.P, self.epochs = train_grid_states(self.A, rows, cols)
        else:
            self.P, self.epochs = compute_grid_states(self.a_s, self.a_e, rows, cols), 0
        # Column-major: a cell's state p is one contiguous column (state() is read on every
        # leg start, and a strided column of a 101 x 101 grid costs a cache miss per element).
        self.P = np.asfortranarray(self.P)
        self._AT = self.A.T.copy()
        self._moves = [self.A[:, k].copy() for k in range(4)]   # a per move, contiguous
        self._unit = float(np.linalg.norm(self.a_s))
        # For bounded_utilities: Aᵀ stacked with the pseudo-inverse of [a_e, a_s], so one
        # matvec gives both Aᵀ(p* − p_t) and the lattice coefficients (Δcol, Δrow).
        self._AT_and_coeff = np.vstack([self._AT, np.linalg.pinv(np.stack([self.a_e, self.a_s], 1))])
        self._unit2 = float(self.a_s @ self.a_s)
        self._cross = float(self.a_s @ self.a_e)

    def cell_index(self, cell) -> int:
        r, c = cell
        return int(r) * self.cols + int(c)

    def state(self, cell) -> np.ndarray:
        """p for a grid cell (a column of P)."""
        return self.P[:, self.cell_index(cell)]

    def cell_of(self, p: np.ndarray) -> tuple[int, int]:
        """The cell whose state is nearest ``p`` (a cleanup of p against P's columns)."""
        k = int(np.argmin(((self.P - np.asarray(p, dtype=float)[:, None]) ** 2).sum(axis=0)))
        return divmod(k, self.cols)

    def utilities(self, p_target: np.ndarray, p_current: np.ndarray) -> np.ndarray:
        """u = Aᵀ(p* − p_t) (Eq. 20): the lattice regularity lets Aᵀ stand in for A⁺."""
        return self._AT @ (p_target - p_current)

    def bounded_utilities(self, p_target: np.ndarray, p_current: np.ndarray) -> np.ndarray:
        """Eq. 20 with its crosstalk bounded (ours). On the lattice p* − p_t = Δr a_s + Δc a_e,
        so Aᵀ(p* − p_t) = |a|² (Δc, Δr, −Δr, −Δc) + crosstalk (Δr, Δc times a_s·a_e ~ √d).
        The crosstalk grows with the distance: past |a|²/2 it can reorder or flip the sign
        of a move's utility (on a 50 x 50 grid at d = 1000 it sent the robot back out of a
        door). Clipped to ±|a|²/2, the order of the utilities is the lattice's and the
        crosstalk only breaks ties between equal coefficients, as it does on small grids,
        where this equals Eq. 20 exactly."""
        return np.array(self._bounded_list(p_target - p_current))

    def _bounded_list(self, delta) -> list:
        # on Python floats: four values, where numpy's per-call overhead would dominate
        v = (self._AT_and_coeff @ delta).tolist()
        dc, dr = v[4] * self._unit2, v[5] * self._unit2
        half = 0.5 * self._unit2
        return [ideal + min(max(raw - ideal, -half), half)
                for raw, ideal in zip(v[:4], (dc, dr, -dr, -dc))]

    def lattice_utilities(self, dr: int, dc: int) -> list:
        """bounded_utilities for a target ``dr`` rows and ``dc`` columns away, from the lattice
        coefficients alone: |a|² (Δc, Δr, −Δr, −Δc) plus the crosstalk Δr a_s·a_e (E, W) and
        Δc a_s·a_e (S, N), clipped to ±|a|²/2. The same order of moves as bounded_utilities
        on the learned states (which sit on this lattice), at a fraction of the cost: for
        simulating C_P's walks without running them."""
        half, x = 0.5 * self._unit2, self._cross
        e = dc * self._unit2 + min(max(dr * x, -half), half)
        s = dr * self._unit2 + min(max(dc * x, -half), half)
        return [e, s, -s, -e]

    def lattice_utilities_array(self, dr, dc) -> np.ndarray:
        """lattice_utilities over arrays of ``dr`` and ``dc`` (same shape): (..., 4), the
        same IEEE arithmetic element by element."""
        half, x, unit2 = 0.5 * self._unit2, self._cross, self._unit2
        dr, dc = np.asarray(dr, dtype=float), np.asarray(dc, dtype=float)
        e = dc * unit2 + np.clip(dr * x, -half, half)
        s = dr * unit2 + np.clip(dc * x, -half, half)
        return np.stack([e, s, -s, -e], axis=-1)

    def lattice_step(self, dr: int, dc: int, gating, inhibit=None) -> int | None:
        """The move of ``step(..., bounded=True)`` for a state on the lattice with the
        target ``dr`` rows and ``dc`` columns away, from lattice_utilities on Python
        floats (C_P's route in imagination, where p_t is always a cell's state): the same
        gating, inhibition and tie rule. None when no move is open."""
        g = [float(x) for x in gating]
        if inhibit is not None:
            g2 = [0.0 if i else x for x, i in zip(g, inhibit)]
            if any(x != 0 for x in g2):
                g = g2
        legal = [k for k, x in enumerate(g) if x > 0]
        if not legal:
            return None
        ul = self.lattice_utilities(dr, dc)
        scores = [g[k] * ul[k] for k in legal]
        top = max(scores)
        floor = top - 1e-6 * max(abs(top), 1e-12)
        return legal[next(i for i, x in enumerate(scores) if x >= floor)]

    def arrived(self, p_target: np.ndarray, p_current: np.ndarray) -> bool:
        """p_t is the target node. Cosine (the paper's φ_G test) cannot tell collinear
        lattice states apart (p and 3p have δ = 1), so the distance is compared with |a|."""
        return float(np.linalg.norm(p_target - p_current)) < 0.5 * self._unit

    def step(self, p_target, p_current, touch, inhibit=None,
             bounded: bool = False) -> GridStep | None:
        """One step of C_P: gate u by the touch sensors and pick the best legal move.

        ``inhibit`` (4 flags) removes moves a path tracker forbids; it is ignored when it
        would leave no legal move. ``bounded`` uses bounded_utilities (ours) instead of
        Eq. 20 as written (the paper). Returns None when there is no open move at all.
        """
        # Four moves: the gating, WTA and tie rule run on Python floats (the same IEEE
        # arithmetic as on arrays and winner_take_all, without numpy's per-call overhead).
        gl = [float(x) for x in touch]
        if inhibit is not None:
            g2 = [x * (1.0 - float(i)) for x, i in zip(gl, inhibit)]
            if any(x != 0 for x in g2):
                gl = g2
        legal = [k for k, x in enumerate(gl) if x > 0]
        if not legal:
            return None
        if bounded:
            ul = self._bounded_list(p_target - p_current)
        else:
            ul = self.utilities(p_target, p_current).tolist()
        scores = [gl[k] * ul[k] for k in legal]
        top = max(scores)
        if any(x != x for x in scores):              # NaN: keep numpy's max semantics
            m = int(legal[winner_take_all(np.array(scores))])
        else:
            floor = top - 1e-6 * max(abs(top), 1e-12)
            m = legal[next(i for i, x in enumerate(scores) if x >= floor)]
        return GridStep(m, p_current + self._moves[m], ul, gl)

    def imagine(self, p_target, start, touch_at, *, tracker: bool = True,
                heading: int | None = None, max_moves: int | None = None) -> list:
        """The route C_P means to take from ``start`` to ``p_target``, planned in
        imagination (Fig. 3b): each predicted state p_{t+1} = p_t + a is fed back as the
        next p_t, with the touch sensors ``touch_at(cell)`` the robot would feel there, the
        path tracker (``tracker``) and, for a robot that turns before it moves, its
        ``heading``. Returns the cells from ``start`` on; it stops on arrival, when boxed in,
        or after ``max_moves`` (default: the number of cells)."""
        pos, p_t = tuple(start), self.state(start)
        cells, seen = [pos], {pos}
        limit = self.rows * self.cols if max_moves is None else int(max_moves)
        while not self.arrived(p_target, p_t) and len(cells) <= limit:
            touch = touch_at(pos)
            gating = touch if heading is None else heading_gating(touch, heading)
            inhibit = tracker_inhibit(pos, seen) if tracker else None
            step = self.step(p_target, p_t, gating, inhibit, bounded=tracker)
            if step is None:
                break
            dr, dc = _MOVE_DELTAS[step.move]
            pos, p_t = (pos[0] + dr, pos[1] + dc), step.next_state
            if heading is not None:
                heading = HEADING_OF_MOVE[MOVES[step.move]]
            seen.add(pos)
            cells.append(pos)
        return cells


# A robot with a heading (a Minigrid agent) turns before it moves. Headings run clockwise
# from east, as Minigrid's agent_dir: 0 E, 1 S, 2 W, 3 N.
HEADING_OF_MOVE = {'E': 0, 'S': 1, 'W': 2, 'N': 3}


def turns_between(heading_from: int, heading_to: int) -> int:
    """Quarter turns needed to go from one heading to another (0, 1 or 2)."""
    diff = (int(heading_to) - int(heading_from)) % 4
    return 2 if diff == 2 else (0 if diff == 0 else 1)


def heading_gating(touch, heading: int) -> np.ndarray:
    """Touch sensors g = [E, S, N, W] (Eq. 15) as edge-weight gating 1/w, the paper's
    G = 1/w for weighted graphs: w = 1 + the turns a robot facing ``heading`` needs before
    that move, so the grid CML prefers the move that costs fewest steps."""
    w = np.array([1 + turns_between(heading, HEADING_OF_MOVE[m]) for m in MOVES], dtype=float)
    return np.asarray(touch, dtype=float) / w


_MOVE_DELTAS = tuple(DELTAS[m] for m in MOVES)


def tracker_inhibit(cell, visited) -> list[bool]:
    """Path tracker (ours): flag the moves [E, S, N, W] that lead back into visited cells."""
    r, c = cell
    return [(r + dr, c + dc) in visited for dr, dc in _MOVE_DELTAS]


def next_cell(cell, move: str):
    """The cell one move (a letter of MOVES) away."""
    return (cell[0] + DELTAS[move][0], cell[1] + DELTAS[move][1])


def adjacent(a, b) -> bool:
    return abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1


# Largest grid whose states are learned by the delta rule in shared_grid; past it the
# rule's fixed point is computed directly (training takes O(side²) epochs over every
# edge: 0.2 s at 10 x 20 and 11 x 21, 13 s at 20 x 40).
TRAIN_MAX_CELLS = 256


@lru_cache(maxsize=8)
def shared_grid(rows: int = 10, cols: int = 20, d: int = 1000, seed: int = 0) -> GridCML:
    """The grid CML is maze-independent (learned once, never modified): share it. Grids
    of up to TRAIN_MAX_CELLS cells are trained, larger ones get the converged lattice."""
    return GridCML(rows, cols, d, seed, trained=rows * cols <= TRAIN_MAX_CELLS)
