"""The map hypervector (objects bound to positions) and the policy hypervector.

Paper section 3.1 and 3.4: policy = sgn(Σ ρ_i(o_i)) (Eq. 13); map = sgn(Σ sgn(o_i ⊙ p_i) + η)
(Eq. 16-17); position query p* = o ⊙ map recovered over P_O (Eq. 18-19).
"""
from __future__ import annotations

import numpy as np

from . import hdc

ENCODINGS = ('ours', 'phasor', 'paper')


class SymbolError(ValueError):
    """An unknown object name or an undecodable symbol."""


def position_keys(encoding: str, grid, rng: np.random.Generator) -> np.ndarray:
    """Map keys, one row per grid cell (row-major), for an encoding.

    ``paper``: the grid CML's own states P, exactly as written (real-valued lattice).
    ``ours``: random bipolar keys per cell, decoupled from navigation (quasi-orthogonal).
    ``phasor``: fractional-power keys pos(r, c) = B ⊙ X^c ⊙ Y^r, bipolarised.
    """
    if encoding == 'paper':
        return grid.P.T.copy()
    if encoding == 'ours':
        return hdc.random_bipolar(rng, grid.rows * grid.cols, grid.d)
    if encoding == 'phasor':
        return hdc.phasor_position_keys(rng, grid.rows, grid.cols, grid.d)
    raise ValueError(f'unknown encoding {encoding!r}: expected one of {ENCODINGS}')


def map_capacity(d: int, theta: float) -> int:
    """How many objects one map bundle holds with its recoveries clear of θ (ours).

    A sign-bundle of m terms recovers each term at δ ≈ sqrt(2 / (π m)), with noise of
    standard deviation ≈ 1/sqrt(d) around it. Asking for δ ≥ θ + 4/sqrt(d) keeps a miss
    rare: m ≤ 2 / (π (θ + 4/sqrt(d))²), e.g. 12 at d = 1000, θ = 0.1 (the paper's 8 fit
    in one map) and 32 at d = 10000."""
    margin = float(theta) + 4.0 / np.sqrt(int(d))
    return max(1, int(2.0 / (np.pi * margin * margin)))


class ObjectMap:
    """The map: sgn(Σ_i sgn(o_i ⊙ key(p_i)) + η) with the object positions kept in P_O.

    ``symbols`` is an (n, d) bipolar array of object hypervectors O in ``names`` order,
    ``keys`` the (cells, d) position keys, ``positions`` name -> (row, col).

    ``capacity`` (ours): with more objects than one bundle holds (map_capacity), object i
    goes into bundle i mod k of k = ceil(n / capacity) bundles, each its own Eq. 16-17
    with its own η; a query binds with every bundle and recovers over that bundle's own
    entries, so the comparisons against noise stay n in all. ``capacity=None`` is the
    paper's single bundle whatever n is. ``vectors`` is (k, d); ``vector`` is bundle 0.
    """

    def __init__(self, names, symbols, keys, cols: int, positions, rng, theta: float = 0.1,
                 capacity: int | None = None):
        self.names = list(names)
        self.symbols = np.asarray(symbols)
        self.keys = np.asarray(keys)
        self.cols = int(cols)
        self.theta = hdc.check_threshold(theta)
        d = self.symbols.shape[1]
        n_maps = 1 if capacity is None else max(1, -(-len(self.names) // max(1, int(capacity))))
        # η of bundle 0 is drawn first, as with one bundle: the paper's case is unchanged.
        etas = [hdc.random_bipolar(rng, None, d) for _ in range(n_maps)]
        self.eta = etas[0]
        self.bundle_of = {name: i % n_maps for i, name in enumerate(self.names)}
        self._members = [[n for n in self.names if self.bundle_of[n] == j] for j in range(n_maps)]
        self._member_symbols = [hdc.Codebook(self.symbols[[self.names.index(n) for n in members]])
                                for members in self._members]
        self.positions = {}
        self._terms = {}
        self._PO = [None] * n_maps               # per bundle: the keys of its placed objects
        self._PO_names = [[] for _ in range(n_maps)]
        self._etas = np.stack(etas).astype(np.int32)
        self.accumulators = self._etas.copy()
        self.vectors = hdc.sgn(self.accumulators)
        self._fused = None
        self._whole_map = all(np.issubdtype(a.dtype, np.integer)
                              for a in (self.symbols, self.keys))
        for name in self.names:
            self.set_position(name, positions[name])

    @property
    def vector(self) -> np.ndarray:
        return self.vectors[0]

    @property
    def accumulator(self) -> np.ndarray:
        return self.accumulators[0]

    def key(self, cell) -> np.ndarray:
        return self.keys[int(cell[0]) * self.cols + int(cell[1])]

    def _term(self, name: str, cell) -> np.ndarray:
        """sgn(o_i ⊙ key(p_i)) (Eq. 16)."""
        return hdc.sgn(hdc.bind(self.symbols[self.names.index(name)], self.key(cell))).astype(np.int32)

    def set_position(self, name: str, cell):
        """Add or move one object: only its own term of its bundle changes (a local edit)."""
        if name not in self.names:
            raise SymbolError(f'unknown object {name!r}: known are {self.names}')
        cell = (int(cell[0]), int(cell[1]))
        j = self.bundle_of[name]
        if name in self._terms:
            self.accumulators[j] -= self._terms[name]
        self._terms[name] = self._term(name, cell)
        self.accumulators[j] += self._terms[name]
        self.positions[name] = cell
        # Eq. 17 (η in the accumulator). A bundle with an even count of terms, η included,
        # can sum to 0: η breaks the tie (2·acc + η has acc's sign wherever acc ≠ 0), so the
        # map stays bipolar; the paper's single bundle of 8 objects + η never ties.
        self.vectors[j] = hdc.sgn(2 * self.accumulators[j] + self._etas[j])
        self._PO[j] = None                  # only bundle j changed: its P_O is made anew
        self._PO_names[j] = [n for n in self._members[j] if n in self.positions]
        self._fused = None

    def _codebook(self, j: int):
        """P_O of bundle j: the keys of its placed objects (made when first queried)."""
        if self._PO[j] is None and self._PO_names[j]:
            self._PO[j] = hdc.Codebook(np.stack([self.key(self.positions[n])
                                                 for n in self._PO_names[j]]))
        return self._PO[j]

    # Both queries bind one vector with every bundle and compare against that bundle's
    # entries: sims_j = P_O,j (o ⊙ map_j) = (P_O,j ⊙ map_j) o, and likewise O_j (map_j ⊙ key)
    # = (O_j ⊙ map_j) key. With the entries bound to their bundle's vector once (after each
    # change of the map), a query is one matrix-vector product over all entries. On whole
    # numbers (bipolar keys, symbols and maps) every dot product is an exact integer, so the
    # similarities are the bundle-by-bundle ones exactly; otherwise the queries go bundle by
    # bundle.

    def _bound(self):
        """(entries bound to their bundle's vector, their norms, each bundle's row span)
        for query_position and for object_at, made once per state of the map."""
        if self._fused is None:
            out = []
            for books in ([self._codebook(j) for j in range(len(self.vectors))],
                          self._member_symbols):
                rows, norms, spans, at = [], [], [], 0
                for book, vector in zip(books, self.vectors):
                    n = 0 if book is None else book.D.shape[0]
                    if n:          # ±1 entries: float32 holds their dot products exactly
                        rows.append((book.D * vector).astype(np.float32))
                        norms.append(book.norms)
                    spans.append((at, at + n))
                    at += n
                out.append((np.concatenate(rows), np.concatenate(norms), spans) if rows
                           else None)
            self._fused = tuple(out)
        return self._fused

    def _fused_best(self, which: int, x: np.ndarray, names_of) -> str | None:
        """The entry query ``which`` (0: query_position, 1: object_at) recovers for ``x``."""
        bound = self._bound()[which]
        if bound is None:
            return None
        rows, norms, spans = bound
        x = x.astype(np.float64)
        scale = norms * np.sqrt(x.dot(x))
        sims = np.zeros(rows.shape[0])
        dots = (rows @ x.astype(np.float32)).astype(np.float64)   # exact integers
        np.divide(dots, scale, out=sims, where=scale > 0)
        best = None
        for j, (a, b) in enumerate(spans):
            if b > a:
                i = a + int(np.argmax(sims[a:b]))
                if sims[i] >= self.theta and (best is None or sims[i] > best[0]):
                    best = (sims[i], names_of(j)[i - a])
        return None if best is None else best[1]

    def _whole(self, x) -> bool:
        """One product answers exactly: whole-number keys and symbols, a bipolar map."""
        if self._fused is None:
            self._bipolar = bool(np.all(self.vectors != 0))
        return (self._whole_map and self._bipolar
                and np.issubdtype(np.asarray(x).dtype, np.integer))

    def query_position(self, symbol: np.ndarray):
        """p* = rec(o ⊙ map, P_O, θ) (Eq. 18-19): the recovered (name, cell) or None."""
        if self._whole(symbol):
            name = self._fused_best(0, np.asarray(symbol), lambda j: self._PO_names[j])
            return None if name is None else (name, self.positions[name])
        best = None
        for j, vector in enumerate(self.vectors):
            codebook = self._codebook(j)
            if codebook is None:
                continue
            sims = codebook.similarities(hdc.bind(symbol, vector))
            i = int(np.argmax(sims))
            if sims[i] >= self.theta and (best is None or sims[i] > best[0]):
                best = (sims[i], self._PO_names[j][i])
        return None if best is None else (best[1], self.positions[best[1]])

    def object_at(self, cell) -> str | None:
        """o_t = rec(map ⊙ key(p_t), O, θ): the object at a position, or None (Alg. A.2)."""
        key, best = self.key(cell), None
        if self._whole(key):
            return self._fused_best(1, key, lambda j: self._members[j])
        for j, vector in enumerate(self.vectors):
            sims = self._member_symbols[j].similarities(hdc.bind(vector, key))
            i = int(np.argmax(sims))
            if sims[i] >= self.theta and (best is None or sims[i] > best[0]):
                best = (sims[i], self._members[j][i])
        return None if best is None else best[1]

    def viable(self) -> bool:
        """Every object's query recovers its own position (the paper's viability check)."""
        return all(self.query_position(self.symbols[i]) == (name, self.positions[name])
                   for i, name in enumerate(self.names))

    def consistent(self) -> bool:
        """Viable, and every object's position recovers that object (o_t = map ⊙ p_t): the
        two queries the executive makes of the map. Every query at once per bundle when the
        vectors hold whole numbers (the similarities are then exactly the ones the queries
        compute one by one), else query by query."""
        whole = all(np.issubdtype(a.dtype, np.integer)
                    for a in (self.symbols, self.keys, self.vectors))
        if not whole or len(self.positions) != len(self.names):
            return self.viable() and all(self.object_at(self.positions[n]) == n
                                         for n in self.names)
        keys = np.stack([self.key(self.positions[n]) for n in self.names])
        queries, answers = [], []
        for j, vector in enumerate(self.vectors):
            codebook = self._codebook(j)
            if codebook is not None:                 # query_position of every symbol
                queries.append((codebook.similarities_rows(self.symbols * vector),
                                self._PO_names[j]))
            answers.append((self._member_symbols[j].similarities_rows(keys * vector),
                            self._members[j]))       # object_at of every position
        return (_best_of(queries, len(self.names), self.theta) == self.names
                and _best_of(answers, len(self.names), self.theta) == self.names)


def _best_of(bundles, n: int, theta: float) -> list:
    """Per query row, the name query_position / object_at recover from per-bundle
    similarities [(sims (n, m), names)]: the best entry of each bundle that clears θ, the
    first bundle kept on a tie."""
    best, out = np.full(n, -np.inf), [None] * n
    for sims, names in bundles:
        if sims.shape[1] == 0:
            continue
        i = np.argmax(sims, axis=1)
        v = sims[np.arange(n), i]
        for r in np.flatnonzero((v >= theta) & (v > best)):
            best[r], out[r] = v[r], names[i[r]]
    return out


def encode_policy(symbols, rng: np.random.Generator, end: np.ndarray | None = None) -> np.ndarray:
    """policy = sgn(Σ_i ρ_i(o_i)), i = 1..n (Eq. 13), with η when the count is even (Eq. 8-9).

    ``end``: an end-of-policy symbol bundled at position n+1 (ours, not the paper's). Without
    it decoding can only stop when nothing clears θ, and at d=1000, θ=0.1 noise clears it
    for ~0.5% of policies (an invented trailing goal); with it, the position after the last
    goal holds a real item that wins the recovery.
    """
    symbols = list(symbols)
    if not symbols:
        raise SymbolError('a policy needs at least one goal')
    if end is not None:
        symbols.append(end)
    return hdc.bundle([hdc.permute(s, i + 1) for i, s in enumerate(symbols)], rng)


def decode_next(policy: np.ndarray, symbols: np.ndarray, theta: float,
                end: np.ndarray | None = None):
    """Unpermute once and recover the goal: (ρ_-1(policy), index or None) (Alg. A.2 line 2-3).

    None when no object clears θ (Eq. 11) or when ``end`` matches better than every object.
    ``symbols`` may be an hdc.Codebook of them.
    """
    unpermuted = hdc.permute(policy, -1)
    idx = hdc.recover(unpermuted, symbols, theta)
    if idx is not None and end is not None:
        entry = symbols.D[idx] if isinstance(symbols, hdc.Codebook) else symbols[idx]
        if hdc.cosine(unpermuted, end) >= hdc.cosine(unpermuted, entry):
            idx = None
    return unpermuted, idx


def decode_policy(policy: np.ndarray, symbols: np.ndarray, theta: float, limit: int = 1000,
                  end: np.ndarray | None = None):
    """Every goal of a policy in order; stops at the first position where no object matches
    (or where the end-of-policy symbol ``end`` does)."""
    goals = []
    for _ in range(limit):
        policy, idx = decode_next(policy, symbols, theta, end)
        if idx is None:
            break
        goals.append(idx)
    return goals
