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


class ObjectMap:
    """The map: sgn(Σ_i sgn(o_i ⊙ key(p_i)) + η) with the object positions kept in P_O.

    ``symbols`` is an (n, d) bipolar array of object hypervectors O in ``names`` order,
    ``keys`` the (cells, d) position keys, ``positions`` name -> (row, col).
    """

    def __init__(self, names, symbols, keys, cols: int, positions, rng, theta: float = 0.1):
        self.names = list(names)
        self.symbols = np.asarray(symbols)
        self.keys = np.asarray(keys)
        self.cols = int(cols)
        self.theta = hdc.check_threshold(theta)
        self.eta = hdc.random_bipolar(rng, None, self.symbols.shape[1])
        self.positions = {}
        self._terms = {}
        self.accumulator = self.eta.astype(np.int32)
        for name in self.names:
            self.set_position(name, positions[name])

    def key(self, cell) -> np.ndarray:
        return self.keys[int(cell[0]) * self.cols + int(cell[1])]

    def _term(self, name: str, cell) -> np.ndarray:
        """sgn(o_i ⊙ key(p_i)) (Eq. 16)."""
        return hdc.sgn(hdc.bind(self.symbols[self.names.index(name)], self.key(cell))).astype(np.int32)

    def set_position(self, name: str, cell):
        """Add or move one object: only its own term of the sum changes (a local edit)."""
        if name not in self.names:
            raise SymbolError(f'unknown object {name!r}: known are {self.names}')
        cell = (int(cell[0]), int(cell[1]))
        if name in self._terms:
            self.accumulator -= self._terms[name]
        self._terms[name] = self._term(name, cell)
        self.accumulator += self._terms[name]
        self.positions[name] = cell
        self.vector = hdc.sgn(self.accumulator)       # Eq. 17 (η included in the accumulator)
        self._PO_names = list(self.positions)
        self._PO = np.stack([self.key(self.positions[n]) for n in self._PO_names])

    def query_position(self, symbol: np.ndarray):
        """p* = rec(o ⊙ map, P_O, θ) (Eq. 18-19): the recovered (name, cell) or None."""
        idx = hdc.recover(hdc.bind(symbol, self.vector), self._PO, self.theta)
        if idx is None:
            return None
        name = self._PO_names[idx]
        return name, self.positions[name]

    def object_at(self, cell) -> str | None:
        """o_t = rec(map ⊙ key(p_t), O, θ): the object at a position, or None (Alg. A.2)."""
        idx = hdc.recover(hdc.bind(self.vector, self.key(cell)), self.symbols, self.theta)
        return None if idx is None else self.names[idx]

    def viable(self) -> bool:
        """Every object's query recovers its own position (the paper's viability check)."""
        return all(self.query_position(self.symbols[i]) == (name, self.positions[name])
                   for i, name in enumerate(self.names))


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
    """
    unpermuted = hdc.permute(policy, -1)
    idx = hdc.recover(unpermuted, symbols, theta)
    if idx is not None and end is not None:
        if hdc.cosine(unpermuted, end) >= hdc.cosine(unpermuted, symbols[idx]):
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
