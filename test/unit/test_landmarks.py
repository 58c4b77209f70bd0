"""The object-level graph with landmarks (core/landmarks.py) and the planner on maze kinds."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from cml_maze_ros.core.grid import GridCML, shared_grid
from cml_maze_ros.core.hierarchy import Agent, AgentConfig, ObjectPlanner, build_symbols
from cml_maze_ros.core.kinds import KINDS, generate_maze, min_size
from cml_maze_ros.core.belief import Grid
from cml_maze_ros.core.landmarks import (Follower, ObjectGraph, derive_graph, line_of_sight_graph,
                                         walk)
from cml_maze_ros.core.world import Maze, generate_paper_maze, load_maze, parse_maze

CONFIG = AgentConfig()


@lru_cache(maxsize=64)
def lattice(rows: int, cols: int) -> GridCML:
    """The grid CML's computed fixed point (no training time per random size)."""
    return GridCML(rows, cols, CONFIG.d, CONFIG.seed, trained=False)


def agent_for(maze: Maze) -> Agent:
    return Agent(maze, CONFIG, grid=lattice(*maze.shape))


def components(maze: Maze) -> dict:
    """cell -> free component id (BFS)."""
    label, k = {}, 0
    for r, c in np.argwhere(~maze.walls):
        cell = (int(r), int(c))
        if cell in label or not maze.is_free(*cell):
            continue
        dist = maze.bfs_distances(cell)
        for rr, cc in np.argwhere(dist >= 0):
            label[(int(rr), int(cc))] = k
        k += 1
    return label


def graph_components(graph: ObjectGraph, closed=()) -> dict:
    parent = {n: n for n in graph.names}

    def find(x):
        while parent[x] != x:
            x = parent[x]
        return x
    for a, b in graph.edges:
        if a not in closed and b not in closed:
            parent[find(a)] = find(b)
    return {n: find(n) for n in graph.names}


def maze_kinds():
    @st.composite
    def build(draw):
        kind = draw(st.sampled_from(KINDS))
        r0, c0 = min_size(kind)
        rows = draw(st.integers(r0, 31))
        cols = draw(st.integers(c0, 31))
        return generate_maze(kind, rows, cols, draw(st.integers(0, 2 ** 31 - 1)))
    return build()


SLOW = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SLOW
@given(maze_kinds(), st.permutations(['k', 't', 'h']))
def test_every_generated_maze_is_solved_near_the_bfs_optimum(maze, policy):
    result = agent_for(maze).run(policy)
    assert result.success, (maze.comments, maze.to_text(), result.reason)
    assert result.moves <= 1.3 * result.optimal_moves


@SLOW
@given(st.integers(5, 25), st.integers(5, 25), st.integers(0, 2 ** 31 - 1),
       st.floats(0.0, 0.55))
def test_random_walls_solved_exactly_when_bfs_reaches(rows, cols, seed, density):
    rng = np.random.default_rng(seed)
    walls = rng.random((rows, cols)) < density
    free = [tuple(map(int, c)) for c in np.argwhere(~walls)]
    ok = [c for c in free if any(0 <= c[0] + dr < rows and 0 <= c[1] + dc < cols
                                 and not walls[c[0] + dr, c[1] + dc]
                                 for dr, dc in ((0, 1), (1, 0), (-1, 0), (0, -1)))]
    if len(ok) < 3:
        return
    cells = [ok[i] for i in rng.choice(len(ok), 3, replace=False)]
    maze = Maze(walls, dict(zip('hkt', cells)))
    result = agent_for(maze).run('k t h')
    optimal = maze.optimal_moves(maze.objects['h'], [maze.objects[g] for g in 'kth'])
    if optimal is None:
        assert not result.success and result.reason.startswith('unreachable'), result.reason
    else:
        assert result.success, (maze.to_text(), result.reason)
        assert result.moves <= 1.3 * optimal


@settings(max_examples=25, deadline=None)
@given(maze_kinds())
def test_graph_connected_exactly_when_free_space_is_and_every_edge_walkable(maze):
    grid = lattice(*maze.shape)
    graph = derive_graph(maze, grid)
    space, joined = components(maze), graph_components(graph)
    nodes = [n for n in graph.names if graph.cells[n] in space]
    for a in nodes:
        for b in nodes:
            assert (space[graph.cells[a]] == space[graph.cells[b]]) == (joined[a] == joined[b])
    line = {frozenset(e) for e in maze.edges}
    for (a, b), w in zip(graph.edges, graph.weights):
        for x, y in ((a, b), (b, a)):
            cells = walk(maze, grid, graph.cells[x], graph.cells[y], int(1.5 * w) + 2)
            assert cells is not None, (x, y, w)
            if frozenset((a, b)) not in line:           # a landmark segment: exactly its length
                assert len(cells) - 1 == w
                doors = {maze.objects[d] for d in maze.doors} - {graph.cells[a], graph.cells[b]}
                assert not doors & set(cells), 'a segment may not pass a door it does not end at'


def test_paper_mazes_need_no_landmark_and_keep_the_paper_graph():
    grid = shared_grid(10, 20, CONFIG.d, CONFIG.seed)
    for seed in range(40):
        maze = generate_paper_maze(seed)
        graph = derive_graph(maze, grid)
        assert graph.landmarks == []
        assert graph.structure() == line_of_sight_graph(maze).structure()


def test_labyrinth_without_line_of_sight_runs_instead_of_crashing():
    # h, k and t in a perfect labyrinth see each other nowhere: the line-of-sight graph has
    # no edge (compute_actions used to raise IndexError on the empty edge list).
    maze = generate_maze('labyrinth', 11, 21, 0)
    assert line_of_sight_graph(maze).edges == []
    planner = ObjectPlanner(maze, build_symbols(maze.object_names, CONFIG))
    with pytest.raises(ValueError, match='unreachable'):
        planner.plan(planner.symbols[1], planner.symbols[0])
    result = Agent(maze, CONFIG).run('k t h')
    assert result.success and result.moves == result.optimal_moves
    assert set(result.object_path) - set('hkt'), 'the route goes over landmarks'


def test_paper_mode_says_bfs_reaches_what_its_graph_cannot():
    maze = generate_maze('labyrinth', 11, 21, 0)
    result = Agent(maze, AgentConfig(encoding='paper')).run('k t h')
    assert not result.success
    assert 'BFS over the grid reaches every goal' in result.reason


def test_landmarks_are_waypoints_never_goals():
    agent = agent_for(generate_maze('labyrinth', 21, 41, 3))
    assert agent.graph.landmarks
    with pytest.raises(ValueError, match='unknown object'):
        agent.run(agent.graph.landmarks[0])
    assert agent.goal_names == ['h', 'k', 't']
    assert agent.names[:3] == ['h', 'k', 't'] and len(agent.names) == 3 + len(agent.graph.landmarks)


ROOMS_WITH_LOOP = """
; two routes from h to t: through door a (short) or round through b and c
.....#.....
..h..a..t..
.....#.....
##b#####c##
...........
"""


def test_closing_a_door_mid_run_reroutes_over_landmarks():
    maze = parse_maze(ROOMS_WITH_LOOP)
    assert {'a', 'b', 'c'} <= set(maze.doors)
    agent = agent_for(maze)

    def close_a(ag, pos):
        if pos == (1, 3) and 'a' not in ag.maze.closed_doors:
            ag.close_door('a')
    result = agent.run('t', on_move=close_a)
    assert result.success, result.reason
    assert 'a' not in result.object_path and {'b', 'c'} <= set(result.object_path)


def test_moving_an_object_rederives_the_graph_and_keeps_old_landmarks():
    maze = generate_maze('labyrinth', 21, 41, 5)
    agent = agent_for(maze)
    before = set(agent.graph.landmarks)
    free = [tuple(map(int, c)) for c in np.argwhere(~maze.walls)
            if tuple(c) not in maze.objects.values() and tuple(c) not in agent.graph.cells.values()]
    agent.move_object('t', free[len(free) // 2])
    assert before <= set(agent.graph.landmarks)
    result = agent.run('t k h')
    assert result.success, result.reason
    assert result.moves == result.optimal_moves


def test_graph_json_round_trip_and_bad_graphs():
    maze = generate_maze('field', 15, 30, 2)
    graph = derive_graph(maze, lattice(15, 30))
    back = ObjectGraph.from_json(graph.to_json(), maze.objects)
    assert back.structure() == graph.structure()
    with pytest.raises(ValueError, match='unknown nodes'):
        ObjectGraph.from_json({'edges': [['h', 'zz']], 'weights': [1]}, maze.objects)
    with pytest.raises(ValueError, match='clash'):
        ObjectGraph.from_json({'landmarks': {'h': [0, 0]}}, maze.objects)
    with pytest.raises(ValueError, match='positive weight'):
        ObjectGraph.from_json({'edges': [['h', 'k']], 'weights': [0]}, maze.objects)


@pytest.mark.parametrize('text, message', [
    ('#h.?\n#k.t\n', "unknown character '?'"),
    ('#h..\n#k.\n', 'ragged row'),
    ('#h.h\n#k.t\n', "object 'h' appears twice"),
    ('#h..\n#k.t\n; object gem at 7 7\n', 'not in the 2x4 grid'),
    ('#h#.\n###t\n', 'walled in'),
])
def test_cli_bad_maze_file_exits_2_with_one_line(tmp_path, capsys, text, message):
    from cml_maze_ros import cli
    path = tmp_path / 'bad.txt'
    path.write_text(text)
    assert cli.main(['solve', '--maze', str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and 'Traceback' not in err


def test_cli_solve_draws_landmarks_and_the_object_route(capsys):
    from cml_maze_ros import cli
    assert cli.main(['solve', '--kind', 'labyrinth', '--size', '21x41', '--seed', '3']) == 0
    out = capsys.readouterr().out
    assert '+' in out.split('\n\n')[0]
    route = next(line for line in out.splitlines() if line.startswith('object route:'))
    assert 'lm' in route and route.split(': ')[1].startswith('h ->')
    assert 'landmarks, +' in out


MAZES = sorted((Path(__file__).resolve().parents[2] / 'mazes').glob('*.txt'))


@pytest.mark.parametrize('path', MAZES, ids=[p.stem for p in MAZES])
def test_every_shipped_maze_is_solved_at_the_bfs_optimum(path):
    # among them a U-shaped wall, a spiral, a comb of dead ends and a pillared hall, which
    # the line-of-sight object graph alone cannot plan over
    maze = load_maze(path)
    result = Agent(maze, CONFIG).run('k t h')
    assert result.success, result.reason
    assert result.moves <= 1.05 * result.optimal_moves


def test_a_door_does_not_close_on_the_robot():
    # home stands in a one-cell gap (walls north and south, free east and west): a door
    maze = parse_maze('.....\n.###.\n..h..\n.###.\nk...t\n')
    assert 'h' in maze.doors
    agent = agent_for(maze)
    with pytest.raises(ValueError, match='robot stands in it'):
        agent.close_door('h')
    assert not maze.closed_doors


def _walks_one_by_one(follower: Follower, path, s: int, e: int, step: int) -> bool:
    """C_P's walk along path[s..e] move by move (Follower.move with its visited cells)."""
    visited, target = {path[s]}, path[e]
    for i in range(s, e, step):
        if follower.move(path[i], target, visited) != path[i + step]:
            return False
        visited.add(path[i + step])
    return True


@SLOW
@given(maze_kinds(), st.integers(0, 2 ** 31 - 1))
def test_path_walks_decide_each_stretch_as_walking_it_move_by_move(maze, seed):
    follower = Follower(maze, lattice(*maze.shape))
    free = np.argwhere(~maze.walls)
    rng = np.random.default_rng(seed)
    space = Grid(~maze.walls)
    for _ in range(3):
        a, b = (tuple(int(v) for v in free[rng.integers(len(free))]) for _ in range(2))
        path = space.path(a, b)
        if not path or len(path) < 2:
            continue
        walks = follower.along(path)
        for s in range(len(path) - 1):
            for e in range(s + 1, len(path)):
                assert walks.follows(s, e) == (_walks_one_by_one(follower, path, s, e, 1)
                                               and _walks_one_by_one(follower, path, e, s, -1))
