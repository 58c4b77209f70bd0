"""The grid position CML C_P (paper section 3.3, 4.1; Eq. 15, 20)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cml_maze_ros.core import hdc
from cml_maze_ros.core.cml import train_delta_rule
from cml_maze_ros.core.grid import (GridCML, compute_grid_states, grid_actions, grid_edges,
                                    shared_grid, train_grid_states)
from cml_maze_ros.core.hierarchy import grid_only_walk
from cml_maze_ros.core.world import DELTAS, MOVES, parse_maze


@pytest.fixture(scope='module')
def grid():
    return shared_grid(10, 20, 1000, 0)


def open_maze(rows=10, cols=20):
    lines = ['.' * cols for _ in range(rows)]
    lines[0] = 'h' + lines[0][1:]
    return parse_maze('\n'.join(lines))


def small_actions(d=256, seed=3):
    a_s, a_e = hdc.random_bipolar(np.random.default_rng(seed), 2, d).astype(float)
    return a_s, a_e, grid_actions(a_s, a_e)


# --- the lattice graph and its states ------------------------------------------------

def test_10x20_grid_has_740_directed_edges():
    edges = grid_edges(10, 20)
    assert len(edges) == 740                     # paper section 3.3
    assert len(set(edges)) == 740
    for src, dst, m in edges:
        r, c = divmod(src, 20)
        dr, dc = DELTAS[MOVES[m]]
        assert dst == (r + dr) * 20 + (c + dc)
    assert len(grid_edges(1, 1)) == 0
    assert len(grid_edges(2, 3)) == 2 * (2 * 2 + 1 * 3)


def test_actions_are_two_random_vectors_and_their_negatives():
    a_s, a_e, A = small_actions()
    assert np.array_equal(A[:, MOVES.index('E')], a_e)
    assert np.array_equal(A[:, MOVES.index('S')], a_s)
    assert np.array_equal(A[:, MOVES.index('N')], -a_s)
    assert np.array_equal(A[:, MOVES.index('W')], -a_e)


def test_trained_grid_states_converge_to_the_computed_lattice(grid):
    assert 0 < grid.epochs < 200000
    P = compute_grid_states(grid.a_s, grid.a_e, 10, 20)
    assert np.abs(grid.P - P).max() < 1e-6 * np.abs(P).max()
    # every move is path integration: p(r, c) + a_m = p(neighbour)
    for src, dst, m in grid_edges(10, 20):
        assert np.allclose(grid.P[:, src] + grid.A[:, m], grid.P[:, dst], atol=1e-5)


def test_computed_grid_cml_equals_trained_one():
    trained = GridCML(5, 7, d=256, seed=4)
    computed = GridCML(5, 7, d=256, seed=4, trained=False)
    assert computed.epochs == 0
    assert np.allclose(trained.P, computed.P, atol=1e-6)


@pytest.mark.parametrize('epochs', [1, 7, 60])
def test_span_shortcut_is_exactly_the_full_dimensional_delta_rule(epochs):
    """train_grid_states runs Eq. 3 in the 2-D span of the actions; the full-d rule from
    zeros with the four actions fixed must follow the same trajectory."""
    rows, cols, d = 4, 5, 256
    _, _, A = small_actions(d)
    edges = grid_edges(rows, cols)
    per_edge = A[:, [m for _, _, m in edges]]
    P_span, _ = train_grid_states(A, rows, cols, tol=0, max_epochs=epochs)
    S, A_after, done, _ = train_delta_rule(
        rows * cols, [(i, j) for i, j, _ in edges], d, np.random.default_rng(0), lr=0.2,
        tol=0, max_epochs=epochs, S0=np.zeros((d, rows * cols)), A0=per_edge,
        learn_actions=False)
    assert done == epochs
    assert np.array_equal(A_after, per_edge)
    assert np.abs(P_span - S).max() < 1e-10


def test_span_shortcut_converges_to_the_same_states_as_the_full_rule():
    rows, cols, d = 4, 5, 256
    a_s, a_e, A = small_actions(d)
    edges = grid_edges(rows, cols)
    P_span, _ = train_grid_states(A, rows, cols)
    S, _, _, _ = train_delta_rule(
        rows * cols, [(i, j) for i, j, _ in edges], d, np.random.default_rng(0), lr=0.2,
        tol=1e-12, S0=np.zeros((d, rows * cols)), A0=A[:, [m for _, _, m in edges]],
        learn_actions=False)
    assert np.abs(P_span - S).max() < 1e-6
    assert np.abs(P_span - compute_grid_states(a_s, a_e, rows, cols)).max() < 1e-6


def test_lattice_states_are_parallel_or_antiparallel(grid):
    """Fig. 4b: grid states are not quasi-orthogonal; collinear cells have δ = ±1, which is
    why arrival is tested by distance, not cosine."""
    p = grid.state((0, 0))
    q = grid.state((9, 19))
    assert hdc.cosine(p, q) == pytest.approx(-1.0, abs=1e-6)
    assert not grid.arrived(p, q)
    assert grid.arrived(p, p + 0.1 * grid.a_s)
    assert not grid.arrived(grid.state((3, 4)), grid.state((3, 5)))


def test_grid_rejects_bad_dimensions():
    with pytest.raises(hdc.HypervectorError):
        GridCML(4, 4, d=32)
    with pytest.raises(ValueError, match='at least one row'):
        GridCML(0, 4, d=128)


# --- one step: utilities and touch gating ---------------------------------------------

def test_utilities_point_along_the_displacement(grid):
    u = grid.utilities(grid.state((2, 9)), grid.state((2, 3)))   # 6 east
    assert int(np.argmax(u)) == MOVES.index('E')
    assert u[MOVES.index('W')] == pytest.approx(-u[MOVES.index('E')])
    u = grid.utilities(grid.state((8, 3)), grid.state((2, 3)))   # 6 south
    assert int(np.argmax(u)) == MOVES.index('S')


@pytest.mark.parametrize('start, goal', [((0, 0), (9, 19)), ((5, 5), (0, 0)), ((9, 0), (0, 19)),
                                         ((3, 17), (7, 12)), ((4, 4), (4, 15)), ((1, 8), (9, 8))])
def test_greedy_walk_in_an_open_grid_is_manhattan_shortest(grid, start, goal):
    maze = open_maze()
    ok, moves, reason = grid_only_walk(maze, grid, start, goal)
    assert ok, reason
    assert moves == abs(start[0] - goal[0]) + abs(start[1] - goal[1])


def test_each_greedy_step_in_an_open_grid_reduces_manhattan_distance(grid):
    maze = open_maze()
    rng = np.random.default_rng(0)
    for _ in range(30):
        cell = (int(rng.integers(10)), int(rng.integers(20)))
        goal = (int(rng.integers(10)), int(rng.integers(20)))
        if cell == goal:
            continue
        step = grid.step(grid.state(goal), grid.state(cell), maze.touch(cell))
        nxt = maze.move(cell, MOVES[step.move])
        before = abs(cell[0] - goal[0]) + abs(cell[1] - goal[1])
        assert abs(nxt[0] - goal[0]) + abs(nxt[1] - goal[1]) == before - 1
        assert np.allclose(step.next_state, grid.state(nxt), atol=1e-5)   # path integration


@settings(max_examples=80, deadline=None)
@given(touch=st.lists(st.integers(0, 1), min_size=4, max_size=4).filter(any),
       cell=st.tuples(st.integers(0, 9), st.integers(0, 19)),
       goal=st.tuples(st.integers(0, 9), st.integers(0, 19)),
       inhibit=st.none() | st.lists(st.booleans(), min_size=4, max_size=4))
def test_touch_gating_never_moves_into_a_wall(touch, cell, goal, inhibit):
    grid = shared_grid(10, 20, 1000, 0)
    step = grid.step(grid.state(goal), grid.state(cell), touch, inhibit)
    assert touch[step.move] == 1
    if inhibit is not None and any(t and not i for t, i in zip(touch, inhibit)):
        assert not inhibit[step.move]          # the tracker is obeyed when it leaves a way


def test_step_with_every_sensor_touching_a_wall_is_none(grid):
    assert grid.step(grid.state((0, 5)), grid.state((0, 0)), [0, 0, 0, 0]) is None


def test_inhibition_is_ignored_when_it_would_leave_no_move(grid):
    step = grid.step(grid.state((0, 5)), grid.state((0, 0)), [1, 1, 0, 0],
                     inhibit=[1, 1, 0, 0])
    assert step is not None and step.move == MOVES.index('E')


def test_greedy_walk_in_a_walled_maze_never_enters_a_wall(grid):
    text = '\n'.join([
        'h.....#.............',
        '......#.....#.......',
        '......#.....#.......',
        '............#.......',
        '......#.....#.......',
        '......#.............',
        '......#.....#.......',
        '......#.....#.......',
        '......#.....#.......',
        '......#.....#.......',
    ])
    maze = parse_maze(text)
    for start, goal in [((0, 0), (0, 19)), ((9, 0), (9, 19)), ((5, 2), (2, 15))]:
        pos, p_t, p_star = start, grid.state(start), grid.state(goal)
        for _ in range(60):
            if pos == goal:
                break
            step = grid.step(p_star, p_t, maze.touch(pos))
            nr, nc = pos[0] + DELTAS[MOVES[step.move]][0], pos[1] + DELTAS[MOVES[step.move]][1]
            assert maze.is_free(nr, nc)
            pos, p_t = (nr, nc), step.next_state


# --- bounded crosstalk (ours) ------------------------------------------------------------

@pytest.fixture(scope='module')
def big_grid():
    return GridCML(100, 100, 1000, seed=0, trained=False)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 99), st.integers(0, 99), st.integers(0, 99), st.integers(0, 99))
def test_bounded_utilities_order_moves_by_the_true_displacement(big_grid, r0, c0, r1, c1):
    """On a 100 x 100 grid, Eq. 20's crosstalk (Δrow · a_s·a_e) exceeds |a|² and can rank
    a move against the displacement; bounded, a move toward the target always scores
    above every move away from it, and a larger displacement above a smaller one."""
    g = big_grid
    u = g.bounded_utilities(g.state((r1, c1)), g.state((r0, c0)))
    dr, dc = r1 - r0, c1 - c0
    true = np.array([dc, dr, -dr, -dc], dtype=float)     # E, S, N, W
    for i in range(4):
        for j in range(4):
            if true[i] > true[j]:
                assert u[i] > u[j], (i, j, true, u)


def test_eq20_crosstalk_does_misrank_moves_on_a_big_grid(big_grid):
    """Why the bound exists: Eq. 20 as written gets a sign wrong somewhere on this grid."""
    g = big_grid
    wrong = 0
    for r0, c0, r1, c1 in [(0, 50, 99, 51), (0, 51, 99, 50), (50, 0, 51, 99), (51, 0, 50, 99)]:
        u = g.utilities(g.state((r1, c1)), g.state((r0, c0)))
        dr, dc = r1 - r0, c1 - c0
        wrong += int(np.sign(u[0]) != np.sign(dc)) + int(np.sign(u[1]) != np.sign(dr))
    assert wrong > 0


def test_bounded_utilities_equal_eq20_where_the_crosstalk_is_small(grid):
    """On the paper's 10 x 20 grid the bound never binds for nearby targets: the same
    utilities, so the same paths as Eq. 20."""
    for start, target in [((0, 0), (3, 4)), ((5, 5), (2, 9)), ((9, 19), (7, 15))]:
        p_t, p_star = grid.state(start), grid.state(target)
        assert np.allclose(grid.bounded_utilities(p_star, p_t), grid.utilities(p_star, p_t))


def test_big_paper_class_maze_that_eq20_dithered_on_now_completes():
    """50 x 50 maze seed 40: Eq. 20 crosstalk turned the robot back out of door d and it
    dithered against the wall beside the treasure; with the bound the run completes."""
    from cml_maze_ros.core.hierarchy import Agent, AgentConfig
    from cml_maze_ros.core.world import generate_paper_maze
    grid = GridCML(50, 50, 1000, seed=0, trained=False)
    result = Agent(generate_paper_maze(40, 50, 50), AgentConfig(), grid=grid).run('k t h')
    assert result.success, result.reason
    assert result.ratio < 1.1


def test_heading_gating_weighs_each_open_move_by_its_turns():
    """G = 1/w with w = 1 + turns: facing east, E costs 1 step, S and N 2, W 3 (E S N W)."""
    from cml_maze_ros.core.grid import heading_gating, turns_between
    assert [turns_between(0, h) for h in range(4)] == [0, 1, 2, 1]
    assert np.allclose(heading_gating([1, 1, 1, 1], 0), [1, 1 / 2, 1 / 2, 1 / 3])
    assert np.allclose(heading_gating([1, 1, 0, 1], 1), [1 / 2, 1, 0, 1 / 2])   # facing south
    # a blocked move stays blocked whatever the heading
    assert heading_gating([0, 1, 1, 1], 2)[0] == 0


def test_heading_gating_picks_the_straight_move_on_a_tie(grid):
    """Two moves with the same utility (target diagonal): the one without a turn wins."""
    from cml_maze_ros.core.grid import heading_gating
    p_t, p_star = grid.state((4, 4)), grid.state((6, 6))
    for heading, want in ((0, 'E'), (1, 'S')):
        step = grid.step(p_star, p_t, heading_gating([1, 1, 1, 1], heading), bounded=True)
        assert MOVES[step.move] == want
