"""The map hypervector (Eq. 16-19) and the policy hypervector (Eq. 13)."""
import numpy as np
import pytest

from cml_maze_ros.core import hdc
from cml_maze_ros.core.grid import shared_grid
from cml_maze_ros.core.hierarchy import (Agent, AgentConfig, object_symbol, parse_policy_names,
                                         policy_end_symbol)
from cml_maze_ros.core.mapping import (ObjectMap, SymbolError, decode_next, decode_policy,
                                       encode_policy, position_keys)
from cml_maze_ros.core.world import generate_paper_maze

D = 1000
NAMES = list('abcdehkt')


@pytest.fixture(scope='module')
def grid():
    return shared_grid(10, 20, D, 0)


def symbols(seed=0):
    return np.stack([object_symbol(n, D, seed) for n in NAMES])


def make_map(maze, encoding, grid, seed):
    rng = np.random.default_rng(seed)
    keys = position_keys(encoding, grid, rng)
    return ObjectMap(maze.object_names, symbols(), keys, maze.cols, maze.objects, rng)


# --- position keys -------------------------------------------------------------------

def test_position_keys_per_encoding(grid):
    rng = np.random.default_rng(0)
    ours = position_keys('ours', grid, rng)
    phasor = position_keys('phasor', grid, rng)
    paper = position_keys('paper', grid, rng)
    assert ours.shape == phasor.shape == paper.shape == (200, D)
    assert set(np.unique(ours)) == {-1, 1} and set(np.unique(phasor)) == {-1, 1}
    assert np.array_equal(paper, grid.P.T)
    with pytest.raises(ValueError, match='unknown encoding'):
        position_keys('bogus', grid, rng)


# --- map viability ----------------------------------------------------------------

@pytest.mark.parametrize('encoding', ['ours', 'phasor'])
def test_map_is_viable_for_many_random_paper_mazes(grid, encoding):
    for seed in range(60):
        maze = generate_paper_maze(seed)
        assert make_map(maze, encoding, grid, seed).viable(), seed


def test_paper_lattice_encoding_is_rarely_viable(grid):
    """Paper section 4.1 reports 0.21 ± 0.03 viable mazes with the lattice states as keys;
    this implementation of the 'paper' encoding is viable even less often (0/200 seen)."""
    viable = [make_map(generate_paper_maze(s), 'paper', grid, s).viable() for s in range(50)]
    assert np.mean(viable) < 0.5


def test_lattice_keys_are_ambiguous_but_random_keys_are_not(grid):
    """Why: the sign of a lattice state depends only on the direction to the centre, so
    many cells share one sgn(p); random keys give every cell its own."""
    paper_signs = np.unique(hdc.sgn(grid.P.T), axis=0)
    assert len(paper_signs) < 50
    ours = position_keys('ours', grid, np.random.default_rng(0))
    assert len(np.unique(ours, axis=0)) == 200


def test_query_position_recovers_each_object_in_ours(grid):
    maze = generate_paper_maze(3)
    m = make_map(maze, 'ours', grid, 3)
    O = symbols()
    for i, name in enumerate(maze.object_names):
        assert m.query_position(O[i]) == (name, maze.objects[name])
    stranger = hdc.random_bipolar(np.random.default_rng(1), None, D)
    assert m.query_position(stranger) is None


@pytest.mark.parametrize('encoding', ['ours', 'phasor'])
def test_object_at_names_every_object_and_rarely_a_phantom(grid, encoding):
    """o_t = rec(map ⊙ key(p), O, θ) finds the right object on every object cell. On the
    other cells it should find nothing; at d=1000 and θ=0.1 (~3.2σ of the noise) a
    phantom above θ turns up on ~0.6% of them (max δ seen ~0.16, true objects >= 0.17)."""
    phantoms = cells = 0
    for seed in range(20):
        maze = generate_paper_maze(seed)
        m = make_map(maze, encoding, grid, seed)
        for r in range(maze.rows):
            for c in range(maze.cols):
                truth, found = maze.object_at((r, c)), m.object_at((r, c))
                if truth is not None:
                    assert found == truth, (seed, r, c, found)
                else:
                    cells += 1
                    phantoms += found is not None
    assert phantoms / cells < 0.015


def test_object_at_is_none_off_objects_on_a_clean_map(grid):
    maze = generate_paper_maze(4)
    m = make_map(maze, 'ours', grid, 4)
    free = [(r, c) for r in range(maze.rows) for c in range(maze.cols)
            if maze.object_at((r, c)) is None]
    assert all(m.object_at(cell) is None for cell in free)


def test_set_position_moves_one_entry_and_only_that(grid):
    maze = generate_paper_maze(5)
    m = make_map(maze, 'ours', grid, 5)
    O = symbols()
    old_k = maze.objects['k']
    new_k = next((r, c) for r in range(10) for c in range(3)
                 if maze.object_at((r, c)) is None and (r, c) != old_k)
    old_term = m._term('k', old_k)
    before = m.accumulator.copy()
    m.set_position('k', new_k)
    # the sum changes by exactly the k term (a local edit)
    assert np.array_equal(m.accumulator - before, m._term('k', new_k) - old_term)
    assert m.query_position(O[NAMES.index('k')]) == ('k', new_k)
    assert m.object_at(new_k) == 'k'
    assert m.object_at(old_k) is None
    for name in maze.object_names:
        if name != 'k':
            assert m.query_position(O[NAMES.index(name)]) == (name, maze.objects[name])
    assert m.viable()
    # identical to building the map afresh with the new position (same η)
    moved = dict(maze.objects, k=new_k)
    fresh = ObjectMap(maze.object_names, O, m.keys, maze.cols, moved, _rng_after_keys(grid, 5))
    assert np.array_equal(fresh.eta, m.eta)
    assert np.array_equal(fresh.vector, m.vector)


def _rng_after_keys(grid, seed):
    """The rng state make_map hands to ObjectMap (after drawing the keys)."""
    rng = np.random.default_rng(seed)
    position_keys('ours', grid, rng)
    return rng


def test_set_position_of_unknown_object_raises(grid):
    m = make_map(generate_paper_maze(0), 'ours', grid, 0)
    with pytest.raises(SymbolError, match="unknown object 'z'"):
        m.set_position('z', (0, 0))


# --- policies ------------------------------------------------------------------------

def test_random_policies_of_length_1_to_10_decode_their_goals_exactly():
    """Eq. 13 as written: every goal comes out in order; only the stop can be wrong."""
    O = symbols()
    rng = np.random.default_rng(0)
    exact = invented = 0
    for _ in range(1000):
        goals = [int(g) for g in rng.integers(0, len(NAMES), size=int(rng.integers(1, 11)))]
        decoded = decode_policy(encode_policy(O[goals], rng), O, 0.1)
        assert decoded[:len(goals)] == goals          # every goal, in order, never a wrong one
        exact += decoded == goals
        invented += len(decoded) > len(goals)
    # Without an end marker decoding stops only when nothing clears θ=0.1 (~3.2σ at
    # d=1000): with 8 objects noise clears it after ~0.5% of policies.
    assert exact >= 990
    assert invented <= 10


def test_end_of_policy_symbol_stops_decoding_with_no_invented_goal():
    """10,000 random policies of length 1-10 at d=1000: all exact, zero spurious goals."""
    O = symbols()
    end = policy_end_symbol(O.shape[1], 0)
    assert abs(hdc.similarities(end, O)).max() < 0.15      # quasi-orthogonal to the objects
    rng = np.random.default_rng(4)
    wrong = 0
    for _ in range(10000):
        goals = [int(g) for g in rng.integers(0, len(NAMES), size=int(rng.integers(1, 11)))]
        wrong += decode_policy(encode_policy(O[goals], rng, end), O, 0.1, end=end) != goals
    assert wrong == 0


def test_policy_encoder_policies_stop_at_the_end_symbol_in_the_executive(grid):
    agent = Agent(generate_paper_maze(0), AgentConfig(), grid=grid)
    rng = np.random.default_rng(5)
    for _ in range(300):
        goals = [NAMES[i] for i in rng.integers(0, len(NAMES), size=int(rng.integers(1, 11)))]
        policy = agent.encode_policy(goals)
        decoded = decode_policy(policy, agent.symbols, 0.1, end=agent.executive.end_symbol)
        assert [agent.names[i] for i in decoded] == goals


def test_policy_kth_decodes_and_stops_for_the_agent_symbols():
    O = symbols()
    for trial in range(50):
        rng = np.random.default_rng(trial)
        goals = [NAMES.index(g) for g in 'kth']
        assert decode_policy(encode_policy(O[goals], rng), O, 0.1) == goals


def test_long_policies_decode_up_to_about_fifteen_goals():
    O = symbols()
    rng = np.random.default_rng(1)
    for length, min_exact in [(15, 18), (20, 12)]:
        exact = 0
        for _ in range(20):
            goals = [int(g) for g in rng.integers(0, len(NAMES), size=length)]
            exact += decode_policy(encode_policy(O[goals], rng), O, 0.1) == goals
        assert exact >= min_exact, (length, exact)
    # far beyond capacity the bundle no longer decodes
    goals = [int(g) for g in rng.integers(0, len(NAMES), size=60)]
    assert decode_policy(encode_policy(O[goals], rng), O, 0.1) != goals


def test_decode_next_unpermutes_once():
    O = symbols()
    rng = np.random.default_rng(2)
    policy = encode_policy(O[[6, 7]], rng)
    rest, first = decode_next(policy, O, 0.1)
    assert first == 6
    assert np.array_equal(rest, hdc.permute(policy, -1))
    assert decode_next(rest, O, 0.1)[1] == 7


def test_policy_is_bipolar_and_single_goal_policy_is_a_permuted_symbol():
    O = symbols()
    rng = np.random.default_rng(3)
    p1 = encode_policy(O[[2]], rng)
    assert np.array_equal(p1, hdc.permute(O[2], 1))
    p2 = encode_policy(O[[2, 5]], rng)                # even count: tie-broken, bipolar
    assert set(np.unique(p2)) == {-1, 1}


def test_empty_policy_and_unknown_names_raise_symbol_error():
    with pytest.raises(SymbolError, match='at least one goal'):
        encode_policy([], np.random.default_rng(0))
    assert parse_policy_names('k t h', NAMES) == ['k', 't', 'h']
    assert parse_policy_names('key, treasure -> home', NAMES) == ['k', 't', 'h']
    assert parse_policy_names('door_c KEY', NAMES) == ['c', 'k']
    with pytest.raises(SymbolError, match="unknown object 'dragon'"):
        parse_policy_names('k dragon h', NAMES)
    with pytest.raises(SymbolError, match='policy is empty'):
        parse_policy_names('  ', NAMES)


def test_agent_encode_policy_rejects_unknown_names():
    agent = Agent(generate_paper_maze(0), AgentConfig())
    with pytest.raises(SymbolError, match='unknown object'):
        agent.encode_policy('k x h')
    with pytest.raises(SymbolError, match='unknown object'):
        agent.encode_policy(['k', 'z'])


# --- more objects than one bundle holds (ours) --------------------------------------------

def test_map_capacity_follows_d_and_theta():
    from cml_maze_ros.core.mapping import map_capacity
    assert map_capacity(1000, 0.1) == 12          # the paper's 8 objects fit in one bundle
    assert map_capacity(10000, 0.1) == 32
    assert map_capacity(256, 0.1) < 8 < map_capacity(4000, 0.1)


def _many_objects(n_objects, seed):
    from cml_maze_ros.bench import room_grid_maze
    return room_grid_maze(seed, (5, 5), (4, 6), n_objects)


def _map_for(maze, capacity, d=D):
    from cml_maze_ros.core.grid import GridCML
    from cml_maze_ros.core.mapping import map_capacity
    grid = GridCML(maze.rows, maze.cols, d, seed=0, trained=False)
    rng = np.random.default_rng(7)
    keys = position_keys('ours', grid, rng)
    syms = np.stack([object_symbol(n, d, 0) for n in maze.object_names])
    cap = map_capacity(d, 0.1) if capacity == 'auto' else capacity
    return ObjectMap(maze.object_names, syms, keys, maze.cols, maze.objects, rng, 0.1, cap)


def test_one_bundle_when_the_objects_fit_is_the_papers_map(grid):
    maze = generate_paper_maze(4)
    single = make_map(maze, 'ours', grid, 9)
    rng = np.random.default_rng(9)
    keys = position_keys('ours', grid, rng)
    bundled = ObjectMap(maze.object_names, symbols(), keys, maze.cols, maze.objects, rng, 0.1, 12)
    assert bundled.vectors.shape == (1, D)
    assert np.array_equal(bundled.vector, single.vector)


def test_thirty_two_objects_at_d_1000_need_bundles_and_then_recover_every_position():
    misses_one, misses_auto = 0, 0
    for seed in range(6):
        maze = _many_objects(32, seed)
        one, auto = _map_for(maze, None), _map_for(maze, 'auto')
        assert one.vectors.shape[0] == 1 and auto.vectors.shape[0] == 3
        for name in maze.object_names:
            sym = object_symbol(name, D, 0)
            misses_one += one.query_position(sym) != (name, maze.objects[name])
            misses_auto += auto.query_position(sym) != (name, maze.objects[name])
            assert auto.object_at(maze.objects[name]) == name
    assert misses_one > 10          # one bundle of 32 sits at θ: many objects are lost
    assert misses_auto == 0


def test_moving_an_object_edits_only_its_own_bundle():
    maze = _many_objects(32, 1)
    m = _map_for(maze, 'auto')
    name = maze.object_names[4]
    j = m.bundle_of[name]
    before = m.vectors.copy()
    new_cell = next((r, c) for r in range(maze.rows) for c in range(maze.cols)
                    if maze.is_free(r, c) and (r, c) not in maze.objects.values())
    m.set_position(name, new_cell)
    others = [i for i in range(m.vectors.shape[0]) if i != j]
    assert np.array_equal(m.vectors[others], before[others])
    assert m.query_position(object_symbol(name, D, 0)) == (name, new_cell)
    assert m.viable()


def test_sixty_four_object_mazes_complete_at_d_1000():
    from cml_maze_ros.bench import room_grid_maze
    from cml_maze_ros.core.grid import GridCML
    maze = room_grid_maze(2, (7, 7), (4, 6), 64)
    grid = GridCML(maze.rows, maze.cols, D, seed=0, trained=False)
    agent = Agent(maze, AgentConfig(), grid=grid)
    assert agent.map.viable()
    result = agent.run('k t h')
    assert result.success, result.reason


@pytest.mark.parametrize('encoding', ['ours', 'phasor'])
def test_consistent_answers_as_every_query_one_by_one(encoding):
    """consistent() checks all queries per bundle at once; on maps full enough to miss now
    and then (small d, bundles past their capacity) it says what the queries say."""
    from cml_maze_ros.core.grid import GridCML
    rng0, verdicts = np.random.default_rng(3), set()
    for trial in range(24):
        n, d = int(rng0.integers(6, 40)), int(rng0.choice([200, 400, 1000]))
        grid = GridCML(12, 20, d, seed=0, trained=False)
        cells = rng0.choice(12 * 20, size=n, replace=False)
        names = [f'o{i}' for i in range(n)]
        rng = np.random.default_rng(trial)
        keys = position_keys(encoding, grid, rng)
        syms = np.stack([object_symbol(x, d, 0) for x in names])
        capacity = int(rng0.integers(2, 30))
        m = ObjectMap(names, syms, keys, 20, {x: divmod(int(c), 20) for x, c in zip(names, cells)},
                      rng, 0.1, capacity)
        one_by_one = m.viable() and all(m.object_at(m.positions[x]) == x for x in names)
        assert m.consistent() == one_by_one
        verdicts.add(one_by_one)
    assert verdicts == {True, False}           # both answers were put to the test


def _reference_query(m, x, entries_of):
    """Bundle by bundle, as Eq. 18-19 read: bind x with each bundle, recover over that
    bundle's entries (entries_of(j) -> (names, rows)); the best that clears θ."""
    best = None
    for j, vector in enumerate(m.vectors):
        names, rows = entries_of(j)
        if not names:
            continue
        sims = hdc.similarities(hdc.bind(x, vector), np.stack(rows))
        i = int(np.argmax(sims))
        if sims[i] >= m.theta and (best is None or sims[i] > best[0]):
            best = (sims[i], names[i])
    return None if best is None else best[1]


@pytest.mark.parametrize('encoding', ['ours', 'phasor', 'paper'])
def test_map_queries_answer_as_bundle_by_bundle_recovery(encoding):
    """query_position and object_at (one product over every entry on bipolar maps) name
    what recovering bundle by bundle names, on maps full enough to miss, for every object
    and for cells with and without one."""
    from cml_maze_ros.core.grid import GridCML
    rng0 = np.random.default_rng(5)
    for trial in range(12):
        n, d = int(rng0.integers(6, 40)), int(rng0.choice([200, 1000]))
        grid = GridCML(12, 20, d, seed=0, trained=False)
        cells = rng0.choice(12 * 20, size=n, replace=False)
        names = [f'o{i}' for i in range(n)]
        rng = np.random.default_rng(trial)
        syms = np.stack([object_symbol(x, d, 0) for x in names])
        m = ObjectMap(names, syms, position_keys(encoding, grid, rng), 20,
                      {x: divmod(int(c), 20) for x, c in zip(names, cells)}, rng, 0.1,
                      int(rng0.integers(2, 30)))
        def members(j):
            return [y for y in names if m.bundle_of[y] == j]
        for x, sym in zip(names, syms):
            want = _reference_query(m, sym, lambda j: (
                members(j), [m.key(m.positions[y]) for y in members(j)]))
            got = m.query_position(sym)
            assert (got and got[0]) == want
        for c in list(cells[:8]) + list(rng0.integers(0, 240, 8)):
            cell = divmod(int(c), 20)
            want = _reference_query(m, m.key(cell), lambda j: (
                members(j), [syms[names.index(y)] for y in members(j)]))
            assert m.object_at(cell) == want
        m.set_position(names[0], divmod(int(cells[1]), 20) if n > 1 else (0, 0))
        assert (m.query_position(syms[0]) or (None,))[0] == _reference_query(
            m, syms[0], lambda j: (members(j), [m.key(m.positions[y]) for y in members(j)]))
