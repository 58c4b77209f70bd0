"""core/paths.py against networkx on random grids and graphs: distances equal, paths valid
and shortest, unreachable nodes left out, and the tie order the call sites rely on."""
from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cml_maze_ros.core import paths

ORDER = ((0, 1), (1, 0), (-1, 0), (0, -1))      # E, S, N, W


@st.composite
def grids(draw, max_side=9):
    """A random free mask and a start and goal cell inside it (either may be a wall)."""
    rows = draw(st.integers(1, max_side))
    cols = draw(st.integers(1, max_side))
    density = draw(st.sampled_from([0.5, 0.7, 0.9, 1.0]))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    free = np.random.default_rng(seed).random((rows, cols)) < density
    start = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    goal = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    return free, start, goal


def grid_graph(free, extra=()):
    """networkx graph of the free cells (plus ``extra`` cells), 4-connected."""
    rows, cols = free.shape
    nodes = {(r, c) for r in range(rows) for c in range(cols) if free[r, c]} | set(extra)
    G = nx.Graph()
    G.add_nodes_from(nodes)
    for r, c in nodes:
        for dr, dc in ORDER:
            if (r + dr, c + dc) in nodes:
                G.add_edge((r, c), (r + dr, c + dc))
    return G


def reference_distances(free, start):
    """BFS distances from ``start`` (reached even when a wall) as an array, -1 unreached."""
    G = grid_graph(free, [start])
    want = -np.ones(free.shape, dtype=int)
    for cell, d in nx.single_source_shortest_path_length(G, start).items():
        want[cell] = d
    return want


@settings(max_examples=150, deadline=None)
@given(grids())
def test_grid_distances_match_networkx(case):
    free, start, _ = case
    got = paths.grid_distances(free, start)
    assert got.dtype == int and got.shape == free.shape
    assert (got == reference_distances(free, start)).all()
    width = free.shape[1] + 2
    flat = paths.flat_bfs(paths.pad(free), paths.flat_index(start, width), width)
    assert paths.unpad(flat, free.shape, int).tolist() == got.tolist()


@settings(max_examples=150, deadline=None)
@given(grids())
def test_grid_distances_stop_at_goal(case):
    """With a goal, its distance is exact and every cell nearer than it has its own."""
    free, start, goal = case
    full = reference_distances(free, start)
    got = paths.grid_distances(free, start, goal)
    assert got[goal] == full[goal]
    if full[goal] >= 0:
        near = (full >= 0) & (full <= full[goal])
        assert (got[near] == full[near]).all()
        assert ((got == full) | (got == -1)).all()


@settings(max_examples=100, deadline=None)
@given(grids(), st.integers(1, 3), st.integers(0, 2 ** 32 - 1))
def test_flat_bfs_many_sources(case, n, seed):
    free, _, _ = case
    rng = np.random.default_rng(seed)
    cells = [(int(rng.integers(free.shape[0])), int(rng.integers(free.shape[1]))) for _ in range(n)]
    width = free.shape[1] + 2
    got = paths.flat_bfs(paths.pad(free), [paths.flat_index(c, width) for c in cells], width)
    want = np.min([np.where(d < 0, 10 ** 6, d) for d in (reference_distances(free, c) for c in cells)], axis=0)
    got = paths.unpad(got, free.shape, int)
    assert (np.where(got < 0, 10 ** 6, got) == want).all()


@settings(max_examples=150, deadline=None)
@given(grids())
def test_descend_gives_a_shortest_path_first_in_order(case):
    """flat_descend walks the goal's distance field from the start to the goal: each step
    to a neighbour one nearer, the first such one in E, S, N, W order."""
    free, start, goal = case
    free = free.copy()
    free[goal] = free[start] = True
    width = free.shape[1] + 2
    dist = paths.flat_bfs(paths.pad(free), paths.flat_index(goal, width), width)
    i = paths.flat_index(start, width)
    G = grid_graph(free)
    if dist[i] < 0:
        assert not nx.has_path(G, start, goal)
        return
    cells = [paths.flat_cell(j, width) for j in paths.flat_descend(dist, i, width)]
    assert cells[0] == start and cells[-1] == goal
    assert len(cells) - 1 == nx.shortest_path_length(G, start, goal)
    for a, b in zip(cells, cells[1:]):
        assert abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 and free[b]
        one_nearer = dist[paths.flat_index(a, width)] - 1
        assert b == next((a[0] + dr, a[1] + dc) for dr, dc in ORDER
                         if dist[paths.flat_index((a[0] + dr, a[1] + dc), width)] == one_nearer)


def test_descend_tie_order_is_east_first():
    free = np.ones((3, 3), dtype=bool)
    width = 5
    dist = paths.flat_bfs(paths.pad(free), paths.flat_index((2, 2), width), width)
    steps = paths.flat_descend(dist, paths.flat_index((0, 0), width), width)
    assert [paths.flat_cell(i, width) for i in steps] == [(0, 0), (0, 1), (0, 2), (1, 2), (2, 2)]


@settings(max_examples=150, deadline=None)
@given(grids())
def test_components_match_networkx(case):
    free, _, _ = case
    labels, sizes = paths.grid_components(free)
    assert (labels[~free] == -1).all()
    G = grid_graph(free)
    comps = list(nx.connected_components(G))
    assert sorted(sizes) == sorted(len(c) for c in comps)
    for comp in comps:
        assert len({int(labels[cell]) for cell in comp}) == 1
        assert sizes[int(labels[next(iter(comp))])] == len(comp)
    # numbered in row-major order of each component's first cell
    firsts = [labels[r, c] for r in range(free.shape[0]) for c in range(free.shape[1]) if free[r, c]]
    seen = list(dict.fromkeys(int(x) for x in firsts))
    assert seen == list(range(len(sizes)))


@settings(max_examples=150, deadline=None)
@given(grids(), st.integers(0, 2 ** 32 - 1))
def test_flat_dijkstra_matches_networkx(case, seed):
    free, start, _ = case
    width = free.shape[1] + 2
    flat = paths.pad(free)
    rng = np.random.default_rng(seed)
    cost = rng.choice([0.5, 1.0, 1.5, 2.0, 3.0], size=len(flat)).tolist()
    got = paths.flat_dijkstra(flat, paths.flat_index(start, width), width, cost)
    G = nx.DiGraph()
    for r in range(free.shape[0]):
        for c in range(free.shape[1]):
            for dr, dc in ORDER:
                n = (r + dr, c + dc)
                if 0 <= n[0] < free.shape[0] and 0 <= n[1] < free.shape[1] and free[n]:
                    G.add_edge((r, c), n, weight=cost[paths.flat_index(n, width)])
    G.add_node(start)
    want = nx.single_source_dijkstra_path_length(G, start)
    for i, d in enumerate(got):
        cell = paths.flat_cell(i, width)
        if cell in want:
            assert d == pytest.approx(want[cell])
        else:
            assert d == -1.0


# --- any graph ----------------------------------------------------------------------------

@st.composite
def graphs(draw, directed=False):
    n = draw(st.integers(1, 12))
    p = draw(st.sampled_from([0.1, 0.2, 0.4]))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    G = nx.gnp_random_graph(n, p, seed=seed, directed=directed)
    rng = np.random.default_rng(seed)
    for u, v in G.edges:
        G.edges[u, v]['weight'] = float(rng.choice([0.1, 0.2, 0.3, 0.7, 1.0, 2.0, 5.0]))
        G.edges[u, v]['zo'] = int(rng.integers(2))
    return G, draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))


@settings(max_examples=150, deadline=None)
@given(graphs())
def test_bfs_matches_networkx(case):
    G, s, t = case
    want = nx.single_source_shortest_path_length(G, s)
    assert paths.bfs([s], G.neighbors) == want
    early = paths.bfs([s], G.neighbors, goal=t)
    assert early.get(t) == want.get(t)
    assert all(want[n] == d for n, d in early.items())


@settings(max_examples=150, deadline=None)
@given(graphs())
def test_bfs_order_is_level_order(case):
    G, s, _ = case
    want = nx.single_source_shortest_path_length(G, s)
    order = list(paths.bfs_order([s], G.neighbors))
    assert order[0] == s and sorted(order) == sorted(want)
    levels = [want[n] for n in order]
    assert levels == sorted(levels)


def test_bfs_order_expands_lazily():
    calls = []

    def nbrs(n):
        calls.append(n)
        return [n + 1] if n < 5 else []
    it = paths.bfs_order([0], nbrs)
    assert next(it) == 0 and calls == []          # 0's neighbours wait for the next step
    assert next(it) == 1 and calls == [0]


@settings(max_examples=150, deadline=None)
@given(graphs(directed=True))
def test_zero_one_bfs_matches_networkx(case):
    G, s, t = case

    def steps(u):
        return [(v, G.edges[u, v]['zo']) for v in G.successors(u)]
    want = nx.single_source_dijkstra_path_length(G, s, weight='zo')
    dist, prev, found = paths.zero_one_bfs([s], steps)
    assert found is None and dist == want
    for n in dist:                                  # parent links are shortest routes
        route = paths.path_to(prev, n)
        assert route[0] == s and route[-1] == n
        assert sum(G.edges[a, b]['zo'] for a, b in zip(route, route[1:])) == want[n]
    dist, prev, found = paths.zero_one_bfs([s], steps, stop=lambda n: n == t)
    assert found == (t if t in want else None)
    if found is not None:
        assert dist[t] == want[t]
        route = paths.path_to(prev, t)
        assert sum(G.edges[a, b]['zo'] for a, b in zip(route, route[1:])) == want[t]


@settings(max_examples=150, deadline=None)
@given(graphs(directed=True))
def test_dijkstra_matches_networkx(case):
    G, s, t = case

    def nbrs(u):
        return [(v, G.edges[u, v]['weight']) for v in G.successors(u)]
    want = nx.single_source_dijkstra_path_length(G, s)
    got = paths.dijkstra([s], nbrs)
    assert set(got) == set(want)
    assert all(got[n] == pytest.approx(want[n]) for n in want)
    early = paths.dijkstra([s], nbrs, target=t)
    assert (t in early) == (t in want)
    if t in want:
        assert early[t] == pytest.approx(want[t])
    assert paths.dijkstra([s], nbrs, eps=1e-9).keys() == want.keys()


@settings(max_examples=150, deadline=None)
@given(graphs(directed=True))
def test_dijkstra_scan_settles_in_order_with_labelled_routes(case):
    G, s, _ = case
    want = nx.single_source_dijkstra_path_length(G, s)
    prev = {}
    scan = list(paths.dijkstra_scan(
        [s], lambda u: [(v, G.edges[u, v]['weight'], [(u, v)]) for v in G.successors(u)], prev))
    costs = [d for d, _ in scan]
    assert costs == sorted(costs) and sorted(n for _, n in scan) == sorted(want)
    for d, n in scan:
        assert d == pytest.approx(want[n])
        edges = paths.labels_to(prev, n)
        assert sum(G.edges[e]['weight'] for e in edges) == pytest.approx(d)
        assert (edges[0][0] if edges else n) == s and (edges[-1][1] if edges else s) == n


def test_dijkstra_ties_go_to_the_smaller_node_and_keep_the_first_route():
    # 0 -> 1 and 0 -> 2 both cost 1; 3 is reached at cost 2 through 1 first, then through 2
    # at the same cost: the route through 1 stays.
    edges = {0: [(2, 1.0, 'b'), (1, 1.0, 'a')], 1: [(3, 1.0, 'c')], 2: [(3, 1.0, 'd')], 3: []}
    prev = {}
    order = [n for _, n in paths.dijkstra_scan([0], edges.__getitem__, prev)]
    assert order == [0, 1, 2, 3]
    assert paths.labels_to(prev, 3) == ['a', 'c']


def test_unreachable_is_left_out():
    free = np.array([[True, False, True]])
    assert paths.grid_distances(free, (0, 0)).tolist() == [[0, -1, -1]]
    assert paths.grid_distances(free, (0, 1)).tolist() == [[1, 0, 1]]   # the start, a wall
    adj = {0: [1], 1: [0], 2: []}
    assert paths.bfs([0], adj.__getitem__) == {0: 0, 1: 1}
    assert paths.bfs([0], adj.__getitem__, goal=2) == {0: 0, 1: 1}
    assert paths.dijkstra([0], lambda u: [(v, 1.0) for v in adj[u]], target=2) == {0: 0.0, 1: 1.0}
    assert paths.zero_one_bfs([0], lambda u: [(v, 1) for v in adj[u]], stop=lambda n: n == 2)[2] is None
