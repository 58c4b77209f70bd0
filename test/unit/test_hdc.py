"""HDC algebra (paper section 2.2, Eq. 7-12): statistics and exact identities."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cml_maze_ros.core import hdc
from cml_maze_ros.core.hdc import HypervectorError

D = 1000


def hadamard(d):
    """Sylvester Hadamard matrix: d mutually orthogonal bipolar rows (d a power of 2)."""
    H = np.array([[1]])
    while H.shape[0] < d:
        H = np.block([[H, H], [H, -H]])
    return H


def off_diagonal_similarities(X):
    X = X.astype(float)
    G = X @ X.T / X.shape[1]
    return G[~np.eye(len(X), dtype=bool)]


# --- random bipolar hypervectors are quasi-orthogonal --------------------------------

def test_random_bipolar_is_bipolar_and_seeded():
    a = hdc.random_bipolar(np.random.default_rng(1), 5, D)
    b = hdc.random_bipolar(np.random.default_rng(1), 5, D)
    assert a.shape == (5, D)
    assert set(np.unique(a)) == {-1, 1}
    assert np.array_equal(a, b)
    assert hdc.random_bipolar(np.random.default_rng(1), None, D).shape == (D,)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_similarity_of_random_hypervectors_matches_one_over_sqrt_d(seed):
    sims = off_diagonal_similarities(hdc.random_bipolar(np.random.default_rng(seed), 200, D))
    sd = 1 / np.sqrt(D)  # 0.0316: the paper's 0.00 +- 0.031
    assert abs(sims.mean()) < 0.1 * sd
    assert 0.9 * sd < sims.std() < 1.1 * sd
    # The paper states |δ_max| < 0.1 = θ. Over 200 vectors (19 900 pairs) that is not
    # true at d=1000 (max ~0.12-0.14, a ~4σ event); what holds is a Gaussian tail:
    assert np.abs(sims).max() < 5.5 * sd
    assert (np.abs(sims) >= 0.1).mean() < 0.005   # Gaussian: 2(1-Φ(3.16)) = 0.0016


def test_few_random_hypervectors_stay_below_theta():
    """With the 8 objects of the maze (28 pairs) the paper's θ=0.1 noise floor holds."""
    for seed in range(20):
        sims = off_diagonal_similarities(hdc.random_bipolar(np.random.default_rng(seed), 8, D))
        assert np.abs(sims).max() < 0.14


def test_cosine_and_similarities_agree():
    rng = np.random.default_rng(3)
    X = hdc.random_bipolar(rng, 6, D)
    x = hdc.random_bipolar(rng, None, D)
    sims = hdc.similarities(x, X)
    assert np.allclose(sims, [hdc.cosine(x, row) for row in X])
    assert hdc.cosine(x, x) == pytest.approx(1.0)
    assert hdc.cosine(x, -x) == pytest.approx(-1.0)
    assert hdc.cosine(x, np.zeros(D)) == 0.0
    assert hdc.cosine(3.0 * x, x) == pytest.approx(1.0)   # magnitude does not matter


# --- binding --------------------------------------------------------------------------

def test_bind_is_self_inverse_and_dissimilar_to_its_inputs():
    rng = np.random.default_rng(4)
    x, y = hdc.random_bipolar(rng, 2, D)
    xy = hdc.bind(x, y)
    assert np.array_equal(hdc.bind(x, xy), y)
    assert np.array_equal(hdc.bind(xy, y), x)
    assert abs(hdc.cosine(xy, x)) < 0.15
    assert abs(hdc.cosine(xy, y)) < 0.15


def test_unbinding_from_a_bundle_of_three_pairs_recovers_each_value():
    rng = np.random.default_rng(5)
    keys = hdc.random_bipolar(rng, 3, D)
    values = hdc.random_bipolar(rng, 10, D)          # 3 stored values + 7 distractors
    memory = hdc.bundle([hdc.bind(keys[i], values[i]) for i in range(3)], rng)
    for i in range(3):
        assert hdc.recover(hdc.bind(keys[i], memory), values, 0.1) == i
    # an unrelated key recovers nothing
    stranger = hdc.random_bipolar(rng, None, D)
    assert hdc.recover(hdc.bind(stranger, memory), values, 0.2) is None


# --- bundling ---------------------------------------------------------------------------

@pytest.mark.parametrize('n', [2, 4, 6])
def test_bundle_of_even_count_is_bipolar_and_similar_to_each_member(n):
    rng = np.random.default_rng(n)
    X = hdc.random_bipolar(rng, n, D)
    # without the tie-breaker about half the elements of x + y would be 0
    assert np.count_nonzero(X.astype(int).sum(axis=0) == 0) > 0.1 * D
    q = hdc.bundle(X, rng)
    assert set(np.unique(q)) == {-1, 1}
    expected = {2: 0.5, 4: 0.375, 6: 0.3125}[n]   # E[δ(q, x_i)] with the random η
    for x in X:
        assert abs(hdc.cosine(q, x) - expected) < 0.1
    outsider = hdc.random_bipolar(rng, None, D)
    assert abs(hdc.cosine(q, outsider)) < 0.15


def test_bundle_of_odd_count_is_the_elementwise_majority():
    rng = np.random.default_rng(7)
    X = hdc.random_bipolar(rng, 3, D)
    q = hdc.bundle(X, rng)
    majority = np.where(X.astype(int).sum(axis=0) > 0, 1, -1)
    assert np.array_equal(q, majority)


def test_bundle_rejects_empty_input():
    with pytest.raises(HypervectorError, match='non-empty'):
        hdc.bundle(np.zeros((0, D)), np.random.default_rng(0))


def test_sgn_follows_eq9():
    assert list(hdc.sgn(np.array([-2.5, 0.0, 3.0]))) == [-1, 0, 1]


# --- permutation -----------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(d=st.integers(hdc.MIN_DIM, 2048), k=st.integers(-5000, 5000), seed=st.integers(0, 2**32 - 1))
def test_permute_by_minus_k_undoes_permute_by_k(d, k, seed):
    x = hdc.random_bipolar(np.random.default_rng(seed), None, d)
    assert np.array_equal(hdc.permute(hdc.permute(x, k), -k), x)
    assert np.array_equal(hdc.permute(x, k)[(np.arange(d) + k) % d], x)   # circular shift by k
    assert np.array_equal(hdc.permute(x, k), hdc.permute(x, k % d))


def test_permuted_vector_is_quasi_orthogonal_and_sequences_decode():
    rng = np.random.default_rng(8)
    x, y, z = hdc.random_bipolar(rng, 3, D)
    assert abs(hdc.cosine(hdc.permute(x, 1), x)) < 0.15
    q = hdc.bundle([x, hdc.permute(y, 1), hdc.permute(z, 2)], rng)   # Eq. 12
    dictionary = np.stack([x, y, z])
    assert hdc.recover(hdc.permute(q, -1), dictionary, 0.1) == 1
    assert hdc.recover(hdc.permute(q, -2), dictionary, 0.1) == 2


# --- recovery -------------------------------------------------------------------------

def test_recover_returns_none_below_theta_and_index_at_or_above():
    H = hadamard(1024)
    dictionary = H[:4]
    # q = H0 + c H10 with H10 orthogonal to the dictionary: δ(q, H0) = 1/sqrt(1 + c²)
    for sim in (0.05, 0.09, 0.3):
        c = np.sqrt(1 / sim ** 2 - 1)
        q = H[0] + c * H[10]
        assert hdc.similarities(q, dictionary)[0] == pytest.approx(sim)
        assert hdc.recover(q, dictionary, 0.1) == (0 if sim >= 0.1 else None)
        assert hdc.recover(q, dictionary, sim - 1e-9) == 0


def test_recover_picks_the_most_similar_entry():
    rng = np.random.default_rng(9)
    dictionary = hdc.random_bipolar(rng, 8, D)
    for i in range(8):
        noisy = dictionary[i].copy()
        flip = rng.choice(D, size=300, replace=False)      # δ = 0.4 to the original
        noisy[flip] *= -1
        assert hdc.recover(noisy, dictionary, 0.1) == i
    assert hdc.recover(hdc.random_bipolar(rng, None, D), dictionary[:1], 0.2) is None


# --- phasor position keys ----------------------------------------------------------------

def test_phasor_position_keys_are_bipolar_and_quasi_orthogonal_between_cells():
    keys = hdc.phasor_position_keys(np.random.default_rng(0), 10, 20, D)
    assert keys.shape == (200, D)
    assert set(np.unique(keys)) == {-1, 1}
    sims = off_diagonal_similarities(keys)
    assert abs(sims.mean()) < 0.01
    assert sims.std() < 1.2 / np.sqrt(D)
    assert np.abs(sims).max() < 0.2
    # neighbouring cells (one column / one row apart) are as unrelated as any others
    G = keys.astype(float) @ keys.T.astype(float) / D
    east = [G[r * 20 + c, r * 20 + c + 1] for r in range(10) for c in range(19)]
    south = [G[r * 20 + c, (r + 1) * 20 + c] for r in range(9) for c in range(20)]
    assert np.abs(east).max() < 0.2 and np.abs(south).max() < 0.2


def test_fractional_power_of_integer_exponent_is_repeated_binding():
    X = hdc.random_phasor(np.random.default_rng(1), None, 128)
    assert np.allclose(hdc.fractional_power(X, 3), X * X * X)
    assert np.allclose(np.abs(hdc.fractional_power(X, 0.37)), 1.0)


# --- input checks ----------------------------------------------------------------------

def test_validate_accepts_a_good_hypervector():
    x = hdc.random_bipolar(np.random.default_rng(0), None, 100)
    assert np.array_equal(hdc.validate(x, 100, bipolar=True), x)
    assert hdc.validate(np.linspace(-1, 1, 100) + 0.001, 100).shape == (100,)


@pytest.mark.parametrize('bad, kw, message', [
    (np.ones(99), {}, 'length 99, expected d=100'),
    (np.ones((2, 50)), {}, '1-D'),
    (np.r_[np.ones(99), np.nan], {}, 'NaN'),
    (np.r_[np.ones(99), np.inf], {}, 'infinite'),
    (np.zeros(100), {}, 'all zeros'),
    (np.r_[np.ones(98), 0.5, 2.0], {'bipolar': True}, 'not bipolar: 2 of 100'),
    (np.array(['a'] * 100), {}, 'numeric'),
])
def test_validate_rejects_malformed_hypervectors_naming_the_problem(bad, kw, message):
    with pytest.raises(HypervectorError, match=message):
        hdc.validate(bad, 100, name='policy', **kw)
    with pytest.raises(HypervectorError, match='policy'):
        hdc.validate(bad, 100, name='policy', **kw)


def test_check_dim_rejects_short_or_non_integer_lengths():
    assert hdc.check_dim(64) == 64
    assert hdc.check_dim(np.int64(1000)) == 1000
    with pytest.raises(HypervectorError, match='d=63 is too short'):
        hdc.check_dim(63)
    for bad in (0, -5, 100.0, True, '1000'):
        with pytest.raises(HypervectorError):
            hdc.check_dim(bad)
    with pytest.raises(HypervectorError):
        hdc.random_bipolar(np.random.default_rng(0), 3, 32)


@pytest.mark.parametrize('theta', [0.0, 1.0, -0.1, 1.5, 'abc', None, float('nan')])
def test_check_threshold_rejects_values_outside_open_unit_interval(theta):
    with pytest.raises(HypervectorError, match='theta'):
        hdc.check_threshold(theta)


def test_check_threshold_accepts_values_inside():
    assert hdc.check_threshold(0.1) == 0.1
    assert hdc.check_threshold('0.5') == 0.5


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.one_of(st.none(), st.integers(1, 70)),
       st.integers(hdc.MIN_DIM, 1200), st.booleans())
def test_random_bipolar_draws_what_choice_draws_and_leaves_the_same_state(seed, n, d, half):
    """Every size, below and past the raw-bits path's threshold, with or without a 32-bit
    half buffered before: the values and every draw after them are choice's."""
    if n is not None and n * d < hdc._FAST_BIPOLAR_MIN:
        n = n * (hdc._FAST_BIPOLAR_MIN // (n * d) + 1)          # most examples past it
    ours, ref = np.random.default_rng(seed), np.random.default_rng(seed)
    if half:                                                     # a 32-bit half buffered
        ours.integers(0, 2), ref.integers(0, 2)
    got = hdc.random_bipolar(ours, n, d)
    want = ref.choice(np.array([-1, 1], dtype=np.int8), size=(d,) if n is None else (n, d))
    assert got.dtype == want.dtype and got.shape == want.shape and np.array_equal(got, want)
    assert np.array_equal(ours.integers(0, 1000, 9), ref.integers(0, 1000, 9))
    assert np.array_equal(ours.random(3), ref.random(3))


@given(st.integers(1, 40), st.integers(-100, 100), st.integers(1, 3), st.integers(0, 2 ** 16))
def test_permute_is_numpys_roll_along_the_last_axis(d, k, rows, seed):
    x = np.random.default_rng(seed).integers(-3, 4, (rows, d)).astype(np.int8)
    for v in (x, x[0], x.astype(float)):
        got = hdc.permute(v, k)
        assert got.dtype == v.dtype and np.array_equal(got, np.roll(v, k, axis=-1))
        assert got is not v and not np.shares_memory(got, v)
