"""Cognitive map learner (paper section 2.1, Eq. 1-6, Algorithm A.1)."""
from collections import deque

import numpy as np
import pytest

from cml_maze_ros.core import hdc
from cml_maze_ros.core.cml import (CML, PlanningError, compute_actions, directed_edges,
                                   gating_matrix, train_delta_rule, winner_take_all)
from cml_maze_ros.core.world import generate_paper_maze

D = 1000


def bfs_lengths(n, undirected, source, removed=()):
    """Hop distances from ``source`` (our own BFS: networkx is not a dependency)."""
    adj = {i: [] for i in range(n)}
    for a, b in undirected:
        if a not in removed and b not in removed:
            adj[a].append(b)
            adj[b].append(a)
    dist, queue = {source: 0}, deque([source])
    while queue:
        x = queue.popleft()
        for y in adj[x]:
            if y not in dist:
                dist[y] = dist[x] + 1
                queue.append(y)
    return dist


def grid_graph(rows, cols):
    edges = [(r * cols + c, r * cols + c + 1) for r in range(rows) for c in range(cols - 1)]
    edges += [(r * cols + c, (r + 1) * cols + c) for r in range(rows - 1) for c in range(cols)]
    return rows * cols, edges


SMALL_GRAPHS = {
    'path6': (6, [(i, i + 1) for i in range(5)]),
    'cycle7': (7, [(i, (i + 1) % 7) for i in range(7)]),
    'cycle8': (8, [(i, (i + 1) % 8) for i in range(8)]),
    'grid3x4': grid_graph(3, 4),
    # 0 -> 5 directly through 1 (2 hops) or around through 2, 3, 4 (4 hops)
    'two_routes': (6, [(0, 1), (1, 5), (0, 2), (2, 3), (3, 4), (4, 5)]),
    'tree': (7, [(0, 1), (0, 2), (1, 3), (1, 4), (2, 5), (2, 6)]),
}


def paper_object_graph(seed=0):
    maze = generate_paper_maze(seed)
    idx = {name: i for i, name in enumerate(maze.object_names)}
    return len(idx), [(idx[a], idx[b]) for a, b in maze.edges]


def random_states(n, d, seed):
    return hdc.random_bipolar(np.random.default_rng(seed), n, d).T.astype(float)


# --- structure --------------------------------------------------------------------

def test_directed_edges_pairs_each_edge_with_its_reverse():
    edges = directed_edges([(0, 1), (1, 2)])
    assert edges == [(0, 1), (1, 0), (1, 2), (2, 1)]
    for k in range(0, len(edges), 2):
        assert edges[k] == edges[k ^ 1][::-1]


def test_gating_matrix_encodes_legal_edges_and_reciprocal_weights():
    edges = directed_edges([(0, 1), (1, 2)])
    G = gating_matrix(edges, 3)
    assert G.shape == (4, 3)
    for k, (i, _j) in enumerate(edges):
        assert G[k, i] == 1 and G[k].sum() == 1
    Gw = gating_matrix(edges, 3, weights=[2, 2, 4, 4])
    assert Gw[0, 0] == 0.5 and Gw[2, 1] == 0.25
    with pytest.raises(PlanningError, match='positive'):
        gating_matrix(edges, 3, weights=[1, 0, 1, 1])


def test_computed_actions_move_source_state_onto_destination_state():
    S = random_states(3, 256, 0)
    edges = directed_edges([(0, 1), (1, 2)])
    A = compute_actions(S, edges)
    for k, (i, j) in enumerate(edges):
        assert np.allclose(S[:, i] + A[:, k], S[:, j])            # Eq. 1 with Eq. 4


def test_inconsistent_shapes_are_rejected():
    S = random_states(3, 128, 0)
    edges = directed_edges([(0, 1), (1, 2)])
    with pytest.raises(PlanningError, match='inconsistent'):
        CML(S, compute_actions(S, edges)[:, :3], gating_matrix(edges, 3), edges)


# --- the delta rule learns the graph ------------------------------------------------

def test_delta_rule_converges_to_actions_equal_to_state_differences():
    n, und = paper_object_graph()
    edges = directed_edges(und)
    assert len(edges) == 26
    S, A, epochs, err = train_delta_rule(n, edges, D, np.random.default_rng(1))
    assert epochs < 20000
    assert err < 1e-6
    assert np.abs(A - compute_actions(S, edges)).max() < 1e-6 * np.abs(A).max()


def test_trained_and_computed_cml_plan_identical_shortest_paths_on_paper_object_graph():
    n, und = paper_object_graph()
    edges = directed_edges(und)
    S, A, _, _ = train_delta_rule(n, edges, D, np.random.default_rng(2))
    trained = CML(S, A, gating_matrix(edges, n), edges)
    computed = CML.computed(S, edges)
    for i in range(n):
        dist = bfs_lengths(n, und, i)
        for j in range(n):
            if i == j:
                continue
            path = trained.plan(i, j)
            assert path == computed.plan(i, j)
            assert path is not None and path[0] == i and path[-1] == j
            assert len(path) - 1 == dist[j]
            for a, b in zip(path, path[1:]):
                assert (a, b) in edges


@pytest.mark.parametrize('name', ['path6', 'cycle7', 'grid3x4', 'two_routes'])
def test_trained_classmethod_and_computed_agree_on_small_graphs(name):
    n, und = SMALL_GRAPHS[name]
    edges = directed_edges(und)
    trained = CML.trained(n, edges, 512, np.random.default_rng(3))
    computed = CML.computed(trained.S, edges)
    for i in range(n):
        for j in range(n):
            if i != j:
                assert trained.plan(i, j) == computed.plan(i, j)


@pytest.mark.parametrize('name', sorted(SMALL_GRAPHS))
@pytest.mark.parametrize('seed', [0, 1])
def test_cml_plans_bfs_shortest_paths_on_small_graphs(name, seed):
    n, und = SMALL_GRAPHS[name]
    edges = directed_edges(und)
    cml = CML.computed(random_states(n, D, seed), edges)
    for i in range(n):
        dist = bfs_lengths(n, und, i)
        for j in range(n):
            if i == j:
                continue
            path = cml.plan(i, j)
            assert path is not None, (i, j)
            assert len(path) - 1 == dist[j], (i, j, path)


def test_two_route_graph_takes_the_route_with_fewer_hops():
    n, und = SMALL_GRAPHS['two_routes']
    cml = CML.computed(random_states(n, D, 4), directed_edges(und))
    assert cml.plan(0, 5) == [0, 1, 5]
    assert cml.plan(5, 0) == [5, 1, 0]


# --- one step: utilities, gating and winner-take-all ---------------------------------

def test_winner_take_all_handles_all_negative_scores_and_ties():
    assert winner_take_all(np.array([-3.0, -1.0, -2.0])) == 1
    assert winner_take_all(np.array([0.5, 2.0, 2.0])) == 1
    assert winner_take_all(np.array([1.0, 1.0 + 1e-12])) == 0    # float noise is a tie


def test_step_takes_largest_legal_utility_even_when_all_legal_utilities_are_negative():
    # Star 1 - 0 - 2 plus a state s3 = s0 - a01 - 2 a02 (not connected): from 0 toward
    # s3 the min-norm utilities are u = (-0.5, +0.5, -1, +1) for 0->1, 1->0, 0->2, 2->0.
    # Both legal edges from 0 are negative, both illegal ones positive.
    S = random_states(3, D, 5)
    edges = directed_edges([(0, 1), (0, 2)])
    a01, a02 = S[:, 1] - S[:, 0], S[:, 2] - S[:, 0]
    s3 = S[:, 0] - a01 - 2 * a02
    S4 = np.column_stack([S, s3])
    cml = CML(S4, compute_actions(S4, edges), gating_matrix(edges, 4), edges)
    u = cml.utilities(s3, S4[:, 0])
    assert np.allclose(u, [-0.5, 0.5, -1.0, 1.0], atol=1e-6)
    step = cml.step(s3, S4[:, 0])
    assert step.action == 0                      # 0 -> 1, utility -0.5 beats -1
    assert step.next_node == 1
    assert step.source == 0 and step.target == 3
    assert np.allclose(step.next_state, S4[:, 1])  # ŝ_{t+1} = s_t + a_t (Eq. 6)
    assert np.allclose(step.utilities, u)
    assert np.array_equal(step.gating, cml.G[:, 0])


def test_step_returns_none_when_a_state_is_not_recovered():
    n, und = SMALL_GRAPHS['cycle7']
    cml = CML.computed(random_states(n, D, 6), directed_edges(und))
    stranger = hdc.random_bipolar(np.random.default_rng(99), None, D).astype(float)
    assert cml.recover(stranger) is None
    assert cml.step(stranger, cml.S[:, 0]) is None      # unknown target
    assert cml.step(cml.S[:, 3], stranger) is None      # unknown current state
    assert cml.step(cml.S[:, 3], cml.S[:, 3]) is None   # already there
    assert cml.step(cml.S[:, 3], cml.S[:, 0]) is not None


def test_step_recovers_noisy_states():
    n, und = SMALL_GRAPHS['path6']
    cml = CML.computed(random_states(n, D, 7), directed_edges(und))
    rng = np.random.default_rng(0)
    noisy = cml.S[:, 5] + rng.normal(0, 1.0, D)      # δ ~ 0.7 to s5
    step = cml.step(noisy, cml.S[:, 2])
    assert step.target == 5 and step.next_node == 3


def test_step_raises_when_no_action_is_legal():
    n, und = SMALL_GRAPHS['path6']
    cml = CML.computed(random_states(n, D, 8), directed_edges(und))
    cml.close_node(1)
    with pytest.raises(PlanningError, match='no legal action from node 0'):
        cml.step(cml.S[:, 4], cml.S[:, 0])


def test_inhibited_actions_are_never_chosen():
    n, und = SMALL_GRAPHS['cycle8']
    edges = directed_edges(und)
    cml = CML.computed(random_states(n, D, 9), edges)
    k = cml.best_action(0, 2)
    assert edges[k] == (0, 1)
    k2 = cml.best_action(0, 2, inhibited={k})
    assert edges[k2] == (0, 7)
    assert cml.best_action(0, 2, inhibited={k, k2}) is None


# --- edits: closing and opening nodes (doors) ------------------------------------------

def test_closed_node_is_never_entered_and_open_node_restores_it():
    n, und = SMALL_GRAPHS['cycle8']
    edges = directed_edges(und)
    cml = CML.computed(random_states(n, D, 10), edges)
    before = {(i, j): cml.plan(i, j) for i in range(n) for j in range(n) if i != j}
    assert before[(0, 2)] == [0, 1, 2]
    cml.close_node(1)
    for k, (i, j) in enumerate(edges):
        assert (cml.G[k].sum() == 0) == (1 in (i, j))
    arrived = 0
    for i in range(n):
        for j in range(n):
            if i == j or 1 in (i, j):
                continue
            k = cml.best_action(i, j)
            assert edges[k][1] != 1
            route = cml.rollout(i, j)   # greedy, no backtracking: may give up (None)
            if route is not None:
                nodes = [edges[k][1] for k in route]
                assert 1 not in nodes and nodes[-1] == j
                arrived += 1
    assert arrived >= 35          # of the 42 pairs avoiding node 1 (38 with this seed)
    assert [edges[k][1] for k in cml.rollout(0, 2)] == [7, 6, 5, 4, 3, 2]   # the long way round
    cml.open_node(1)
    assert np.array_equal(cml.G, cml.G_base)
    after = {(i, j): cml.plan(i, j) for i in range(n) for j in range(n) if i != j}
    assert after == before


def test_open_node_keeps_other_closures_and_weights():
    n, und = SMALL_GRAPHS['grid3x4']
    edges = directed_edges(und)
    cml = CML.computed(random_states(n, D, 11), edges)
    cml.set_weights(np.full(len(edges), 2.0))
    cml.close_node(5)
    cml.close_node(6)
    cml.open_node(5)
    assert cml.closed_nodes == {6}
    for k, (i, j) in enumerate(edges):
        expected = 0.0 if 6 in (i, j) else 0.5
        assert cml.G[k, i] == expected


def test_rollout_returns_none_when_target_is_cut_off():
    n, und = SMALL_GRAPHS['path6']
    cml = CML.computed(random_states(n, D, 12), directed_edges(und))
    cml.close_node(3)
    assert cml.rollout(0, 5) is None
    assert cml.plan(0, 5) is None


def _rollout_by_best_action(cml, i, j, inhibited=()):
    """The rollout as best_action steps it, one edge at a time (the reference)."""
    used, route = set(inhibited), []
    for _ in range(2 * cml.n):
        if i == j:
            return route
        k = cml.best_action(i, j, used)
        if k is None:
            return None
        route.append(k)
        used.update((k, k ^ 1))
        i = cml.edges[k][1]
    return route if i == j else None


@pytest.mark.parametrize('seed', range(6))
def test_rollout_makes_best_actions_choices_on_random_graphs_weights_and_closures(seed):
    """The rollout reads its steps off ranked(j); each is best_action's own choice,
    ties included (equal weights give equal scores), after closures and reweighing."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 14))
    und = sorted({tuple(sorted(map(int, rng.choice(n, 2, replace=False))))
                  for _ in range(2 * n)} | {(i, i + 1) for i in range(n - 1)})
    edges = directed_edges(und)
    cml = CML.computed(random_states(n, D, seed), edges)
    for stage in range(3):
        if stage == 1:
            cml.set_weights(rng.choice([1.0, 2.0], len(edges)))
        if stage == 2:
            cml.close_node(int(rng.integers(n)))
        for i in range(n):
            for j in range(n):
                inhibited = set(map(int, rng.choice(len(edges), 3, replace=False)))
                for inh in ((), inhibited):
                    assert cml.rollout(i, j, inh) == _rollout_by_best_action(cml, i, j, inh)
