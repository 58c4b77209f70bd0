"""Hyperdimensional computing (HDC) algebra on bipolar and phasor hypervectors.

Paper section 2.2. Every HDC equation of the paper lives here and nowhere else:
bundle (Eq. 8-9), bind (Eq. 10), cosine similarity (Eq. 7), recovery (Eq. 11),
permutation (Eq. 12). Numpy only.
"""
from __future__ import annotations

import numpy as np

MIN_DIM = 64


class HypervectorError(ValueError):
    """A hypervector (or an HDC parameter) is malformed; the message says how."""


def check_dim(d: int) -> int:
    """Reject a hypervector length too short for quasi-orthogonality."""
    if not isinstance(d, (int, np.integer)) or isinstance(d, bool):
        raise HypervectorError(f'hypervector length d must be an integer, got {d!r}')
    if d < MIN_DIM:
        raise HypervectorError(f'hypervector length d={d} is too short: need d >= {MIN_DIM} '
                               'for random hypervectors to be quasi-orthogonal')
    return int(d)


def check_threshold(theta: float, name: str = 'theta') -> float:
    """Reject a similarity threshold outside the open interval (0, 1)."""
    try:
        value = float(theta)
    except (TypeError, ValueError):
        raise HypervectorError(f'{name} must be a number in (0, 1), got {theta!r}') from None
    if not 0.0 < value < 1.0:
        raise HypervectorError(f'{name}={theta} is outside (0, 1)')
    return value


def validate(x, d: int, *, bipolar: bool = False, name: str = 'hypervector') -> np.ndarray:
    """Return ``x`` as a 1-D array of length ``d`` or raise a clear HypervectorError.

    Rejects wrong length, NaN/inf, all zeros and (when ``bipolar``) values other than +-1.
    """
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise HypervectorError(f'{name} must be 1-D, got shape {arr.shape}')
    if arr.shape[0] != d:
        raise HypervectorError(f'{name} has length {arr.shape[0]}, expected d={d}')
    if not np.issubdtype(arr.dtype, np.number):
        raise HypervectorError(f'{name} must be numeric, got dtype {arr.dtype}')
    if np.iscomplexobj(arr):
        finite = np.isfinite(arr).all()
    else:
        finite = np.isfinite(arr.astype(np.float64, copy=False)).all()
    if not finite:
        raise HypervectorError(f'{name} contains NaN or infinite values')
    if not np.any(arr):
        raise HypervectorError(f'{name} is all zeros')
    if bipolar and not np.all(np.abs(arr) == 1):
        bad = int(np.count_nonzero(np.abs(arr) != 1))
        raise HypervectorError(f'{name} is not bipolar: {bad} of {d} values are not +1/-1')
    return arr


_BIPOLAR = np.array([-1, 1], dtype=np.int8)
_FAST_BIPOLAR_MIN = 1 << 15       # values past which the raw-bits path pays for its setup


def random_bipolar(rng: np.random.Generator, n: int | None, d: int) -> np.ndarray:
    """Random bipolar hypervectors in {-1, +1}: one of shape (d,), or n stacked as (n, d).

    The values (and the generator's state after them) are those of
    ``rng.choice([-1, 1], size)``. For large draws on a PCG64 generator they are read off
    its raw 64-bit words instead (:func:`_bipolar_from_raw`), about three times faster:
    the position keys of a 101 x 101 map are ten million values."""
    check_dim(d)
    shape = (d,) if n is None else (n, d)
    total = d if n is None else int(n) * d
    if total >= _FAST_BIPOLAR_MIN and isinstance(rng.bit_generator, np.random.PCG64):
        state = rng.bit_generator.state
        if not state['has_uint32']:
            return _bipolar_from_raw(rng.bit_generator, total).reshape(shape)
    return rng.choice(_BIPOLAR, size=shape)


def _bipolar_from_raw(bit_generator, total: int) -> np.ndarray:
    """``choice([-1, 1], total)`` of a PCG64 generator with no 32-bit half buffered: choice
    draws integers(0, 2), one 32-bit half of a 64-bit word each (low half first, the high
    half buffered), and Lemire's method for a range of 2 returns the half's top bit without
    rejection. So value i is +1 when bit 31 of 32-bit half i is set. An odd count leaves
    the last word's high half buffered, as choice does."""
    raw = bit_generator.random_raw((total + 1) // 2)
    out = (raw.view(np.int32)[:total] < 0).view(np.int8)
    out *= 2
    out -= 1
    if total % 2:
        state = bit_generator.state
        state['has_uint32'], state['uinteger'] = 1, int(raw[-1] >> np.uint64(32))
        bit_generator.state = state
    return out


def sgn(x: np.ndarray) -> np.ndarray:
    """The paper's sign operator (Eq. 9): -1, 0 or +1 elementwise."""
    return np.sign(x).astype(np.int8) if not np.iscomplexobj(x) else np.sign(x.real).astype(np.int8)


def bind(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Binding x ⊙ y (Eq. 10): elementwise product; self-inverse for bipolar vectors."""
    return x * y


def bundle(vectors, rng: np.random.Generator) -> np.ndarray:
    """Bundling q = sgn(x + y + ... [+ η]) (Eq. 8-9).

    When an even number of vectors is added, a random bipolar η is included so that
    ties (sum 0) are broken and the result stays bipolar.
    """
    stack = np.asarray(vectors)
    if stack.ndim != 2 or stack.shape[0] == 0:
        raise HypervectorError('bundle needs a non-empty (n, d) stack of hypervectors')
    total = stack.astype(np.int32).sum(axis=0)
    if stack.shape[0] % 2 == 0:
        total = total + random_bipolar(rng, None, stack.shape[1])
    return sgn(total)


def permute(x: np.ndarray, k: int = 1) -> np.ndarray:
    """Permutation ρ_k (Eq. 12): circular shift by k along the last axis; ρ_-k undoes ρ_k.
    (np.roll's result, by two slice copies: a policy is encoded and decoded by several of
    these per goal change.)"""
    x = np.asarray(x)
    if x.ndim == 0:
        return np.roll(x, k)
    n = x.shape[-1]
    k = int(k) % n if n else 0
    out = np.empty_like(x)
    out[..., k:] = x[..., :n - k]
    out[..., :k] = x[..., n - k:]
    return out


def cosine(x: np.ndarray, y: np.ndarray) -> float:
    """Cosine similarity δ(x, y) = x·y / (|x||y|) (Eq. 7); 0 if either vector is zero."""
    x = np.asarray(x, dtype=np.complex128 if np.iscomplexobj(x) else np.float64)
    y = np.asarray(y, dtype=np.complex128 if np.iscomplexobj(y) else np.float64)
    nx, ny = np.linalg.norm(x), np.linalg.norm(y)
    if nx == 0 or ny == 0:
        return 0.0
    return float(np.real(np.vdot(y, x)) / (nx * ny))


def similarities(x: np.ndarray, dictionary: np.ndarray) -> np.ndarray:
    """δ(x, D_i) for every row D_i of an (n, d) dictionary (Eq. 7, vectorised)."""
    x = np.asarray(x)
    D = np.asarray(dictionary)
    complex_ = np.iscomplexobj(x) or np.iscomplexobj(D)
    dtype = np.complex128 if complex_ else np.float64
    x = x.astype(dtype, copy=False)
    D = D.astype(dtype, copy=False)
    if complex_:
        norms = np.linalg.norm(D, axis=1) * np.linalg.norm(x)
        dots = np.real(D.conj() @ x)
    else:  # the same sums np.linalg.norm computes for real input, without its overhead
        norms = np.sqrt(np.add.reduce(D * D, axis=1)) * np.sqrt(x.dot(x))
        dots = D @ x
    out = np.zeros(D.shape[0])
    ok = norms > 0
    np.divide(dots, norms, out=out, where=ok)
    return out


class Codebook:
    """A fixed (n, d) dictionary with its float form and row norms kept: similarities and
    recover give exactly hdc.similarities / hdc.recover over it, without converting and
    measuring the whole dictionary on every query (the planner and map query theirs on
    every step)."""

    def __init__(self, dictionary: np.ndarray):
        D = np.asarray(dictionary)
        self.complex = bool(np.iscomplexobj(D))
        self.D = D.astype(np.complex128 if self.complex else np.float64)
        self.norms = (np.linalg.norm(self.D, axis=1) if self.complex
                      else np.sqrt(np.add.reduce(self.D * self.D, axis=1)))

    def similarities(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        if self.complex or np.iscomplexobj(x):
            return similarities(x, self.D)
        x = x.astype(np.float64, copy=False)
        norms = self.norms * np.sqrt(x.dot(x))
        out = np.zeros(self.D.shape[0])
        np.divide(self.D @ x, norms, out=out, where=norms > 0)
        return out

    def similarities_rows(self, X: np.ndarray) -> np.ndarray:
        """similarities for every row of X at once: (len(X), n). Equal to the row by row
        values when X and the dictionary hold whole numbers (bipolar vectors and their
        binds: every dot product and squared norm is an exact integer in float64);
        otherwise a matrix product may round differently in the last bit."""
        X = np.asarray(X)
        if self.complex or np.iscomplexobj(X):
            return np.stack([similarities(x, self.D) for x in X]) if len(X) else \
                np.zeros((0, self.D.shape[0]))
        X = X.astype(np.float64, copy=False)
        norms = self.norms[None, :] * np.sqrt(np.add.reduce(X * X, axis=1))[:, None]
        out = np.zeros((X.shape[0], self.D.shape[0]))
        np.divide(X @ self.D.T, norms, out=out, where=norms > 0)
        return out

    def recover(self, x: np.ndarray, theta: float) -> int | None:
        sims = self.similarities(x)
        best = int(np.argmax(sims))
        return best if sims[best] >= theta else None


def recover(x: np.ndarray, dictionary, theta: float) -> int | None:
    """Recovery rec(~x, D, θ) (Eq. 11): index of the most similar entry if δ >= θ, else None.
    ``dictionary`` may be a Codebook."""
    if isinstance(dictionary, Codebook):
        return dictionary.recover(x, theta)
    sims = similarities(x, dictionary)
    best = int(np.argmax(sims))
    return best if sims[best] >= theta else None


# --- phasor (FHRR) hypervectors, used for fractional-power position keys --------------

def random_phasor(rng: np.random.Generator, n: int | None, d: int) -> np.ndarray:
    """Random unit phasors e^{iφ}, φ uniform in [-π, π): shape (d,) or (n, d)."""
    check_dim(d)
    shape = (d,) if n is None else (n, d)
    return np.exp(1j * rng.uniform(-np.pi, np.pi, size=shape))


def fractional_power(base: np.ndarray, exponent: float) -> np.ndarray:
    """Fractional power encoding X^x = e^{i x φ} of a phasor X = e^{iφ} (binding is ×)."""
    return np.exp(1j * exponent * np.angle(base))


def phasor_position_keys(rng: np.random.Generator, rows: int, cols: int, d: int) -> np.ndarray:
    """Position keys pos(r, c) = B ⊙ X^c ⊙ Y^r, bipolarised by the sign of the real part.

    For integer offsets the phasor kernel is ~0, so different cells are quasi-orthogonal;
    the sign keeps the map bipolar as Eq. 16 requires. Returns (rows*cols, d) int8,
    row-major (index r*cols + c).
    """
    B, X, Y = random_phasor(rng, 3, d)
    r = np.arange(rows)[:, None, None]
    c = np.arange(cols)[None, :, None]
    phase = np.angle(B) + c * np.angle(X) + r * np.angle(Y)
    keys = np.sign(np.cos(phase)).astype(np.int8).reshape(rows * cols, d)
    keys[keys == 0] = 1
    return keys
