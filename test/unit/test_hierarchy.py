"""Whole episodes of Algorithm A.2: policy -> C_O -> map -> C_P -> touch (paper section 3.5, 4)."""
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cml_maze_ros.core import hdc
from cml_maze_ros.core.cml import PlanningError
from cml_maze_ros.core.grid import shared_grid
from cml_maze_ros.core.hierarchy import (Agent, AgentConfig, EpisodeResult,
                                         ObjectPlanner, build_symbols, grid_only_walk,
                                         object_symbol)
from cml_maze_ros.core.mapping import SymbolError
from cml_maze_ros.core.world import MazeError, generate_paper_maze, load_maze, parse_maze

MAZES = sorted((Path(__file__).resolve().parents[2] / 'mazes').glob('*.txt'))
FIG1 = MAZES[0].parent / 'paper_fig1.txt'
GOALS = ['k', 't', 'h']


def check_success(result: EpisodeResult, goals=GOALS, max_ratio=1.25):
    assert result.success, result.reason
    assert result.reason == ''
    assert result.goals_reached == goals
    assert result.goals == goals
    assert result.optimal_moves is not None
    assert result.moves >= result.optimal_moves
    assert result.ratio <= max_ratio
    assert result.moves == len(result.path) - 1


def check_path_is_legal(maze, result):
    for (r0, c0), (r1, c1) in zip(result.path, result.path[1:]):
        assert abs(r0 - r1) + abs(c0 - c1) == 1
        assert maze.is_free(r1, c1)


def visits_in_order(path, cells):
    """The path stands on ``cells`` in this order."""
    i = 0
    for cell in path:
        if i < len(cells) and cell == cells[i]:
            i += 1
    return i == len(cells)


# --- configuration ------------------------------------------------------------------

def test_agent_config_validates_parameters():
    with pytest.raises(hdc.HypervectorError):
        AgentConfig(d=10)
    with pytest.raises(hdc.HypervectorError):
        AgentConfig(theta=1.5)
    with pytest.raises(ValueError, match='unknown encoding'):
        AgentConfig(encoding='magic')
    assert AgentConfig(encoding='paper').paper and not AgentConfig().paper


def test_object_symbols_are_stable_and_distinct():
    assert np.array_equal(object_symbol('k', 1000, 0), object_symbol('k', 1000, 0))
    assert abs(hdc.cosine(object_symbol('k', 1000, 0), object_symbol('t', 1000, 0))) < 0.15
    assert not np.array_equal(object_symbol('k', 1000, 0), object_symbol('k', 1000, 1))


def test_agent_rejects_a_grid_of_the_wrong_size():
    with pytest.raises(MazeError, match='grid CML is'):
        Agent(generate_paper_maze(0, rows=8, cols=12), AgentConfig(), grid=shared_grid())


# --- whole episodes -------------------------------------------------------------------

@pytest.mark.parametrize('path', MAZES, ids=lambda p: p.name)
@pytest.mark.parametrize('encoding', ['ours', 'phasor'])
def test_episode_on_example_maze_files_completes_k_t_h(path, encoding):
    maze = load_maze(path)
    result = Agent(maze, AgentConfig(encoding=encoding)).run('k t h')
    check_success(result)
    check_path_is_legal(maze, result)
    assert result.path[0] == maze.objects['h']
    assert visits_in_order(result.path, [maze.objects[g] for g in GOALS])
    assert result.object_path[0] == 'h'
    assert result.to_json()['goals_reached'] == GOALS


@pytest.mark.parametrize('seed', range(25))
def test_episode_on_generated_mazes_completes_near_optimally(seed):
    maze = generate_paper_maze(seed)
    result = Agent(maze).run('k t h')
    check_success(result)
    check_path_is_legal(maze, result)


def test_episode_with_other_goal_orders_and_start():
    maze = load_maze(FIG1)
    check_success(Agent(maze.copy()).run('t k'), goals=['t', 'k'])
    check_success(Agent(maze.copy()).run(['c', 'e', 'h']), goals=['c', 'e', 'h'])
    result = Agent(maze.copy()).run('key treasure home', start=maze.objects['k'])
    assert result.success and result.goals_reached == GOALS


def test_on_move_sees_every_move():
    maze = load_maze(FIG1)
    seen = []
    result = Agent(maze).run('k t h', on_move=lambda agent, pos: seen.append(pos))
    assert seen == result.path[1:]


# --- doors: closing reroutes, cutting off fails --------------------------------------------

def doors_on_route(result, maze):
    return [o for o in result.object_path if o in maze.doors]


DOOR_MAZES = [p for p in MAZES if p.name in ('paper_fig1.txt', 'offset_rooms.txt')]   # paper-class


@pytest.mark.parametrize('path', DOOR_MAZES, ids=lambda p: p.name)
def test_closing_a_door_on_the_route_reroutes_and_still_succeeds(path):
    maze = load_maze(path)
    open_run = Agent(maze.copy()).run('k t h')
    used = doors_on_route(open_run, maze)
    assert used
    for door in sorted(set(used)):
        closed = maze.copy()
        agent = Agent(closed)
        agent.close_door(door)
        result = agent.run('k t h')
        check_success(result)
        assert door not in result.object_path
        assert closed.objects[door] not in result.path
        assert result.optimal_moves >= open_run.optimal_moves


def test_with_one_door_closed_the_detour_stays_near_the_shortest():
    """Closed door = infinite resistance: utilities route around it, not toward it
    (before, A⁺ kept pointing at the door and the detour could be 1.3x BFS)."""
    rng = np.random.default_rng(11)
    ratios = []
    for seed in range(200):
        maze = generate_paper_maze(50_000 + seed)
        agent = Agent(maze)
        agent.close_door(str(rng.choice(maze.doors)))
        result = agent.run('k t h')
        check_success(result)
        ratios.append(result.moves / result.optimal_moves)
    assert max(ratios) <= 1.25 and np.mean(ratios) <= 1.05, (max(ratios), np.mean(ratios))


def test_closing_a_door_mid_episode_reroutes():
    maze = load_maze(FIG1)
    first_door = doors_on_route(Agent(maze.copy()).run('k t h'), maze)[0]
    agent = Agent(maze.copy())
    closed_at = []

    def close_when_heading_there(agent, pos):
        ex = agent.executive
        if not closed_at and ex.subgoal is not None and agent.names[ex.subgoal] == first_door:
            agent.close_door(first_door)
            closed_at.append(pos)

    result = agent.run('k t h', on_move=close_when_heading_there)
    assert closed_at
    assert result.success, result.reason
    assert result.goals_reached == GOALS
    assert maze.objects[first_door] not in result.path[result.path.index(closed_at[0]):]


@pytest.mark.parametrize('path', DOOR_MAZES, ids=lambda p: p.name)
@pytest.mark.parametrize('doors', [('d', 'e'), ('a', 'b')])
def test_closing_both_doors_between_robot_and_goal_fails_as_unreachable(path, doors):
    maze = load_maze(path)
    agent = Agent(maze)
    for door in doors:
        agent.close_door(door)
    result = agent.run('k t h')
    assert not result.success
    assert 'unreachable' in result.reason
    assert 't' not in result.goals_reached
    for door in doors:
        assert maze.objects[door] not in result.path


def test_reopening_a_door_restores_the_route():
    maze = load_maze(FIG1)
    agent = Agent(maze)
    agent.close_door('d')
    agent.close_door('e')
    agent.open_door('e')
    check_success(agent.run('k t h'))


# --- bad policies ---------------------------------------------------------------------

def test_policy_naming_an_unknown_object_raises():
    agent = Agent(load_maze(FIG1))
    with pytest.raises(SymbolError, match="unknown object 'x'"):
        agent.run('k x h')
    with pytest.raises(SymbolError, match='unknown object'):
        agent.run(['k', 'q'])


def test_policy_hypervector_naming_nothing_is_rejected():
    agent = Agent(load_maze(FIG1))
    stranger = hdc.random_bipolar(np.random.default_rng(1), None, 1000)
    with pytest.raises(SymbolError, match='names no known object'):
        agent.executive.set_policy(stranger)
    with pytest.raises(hdc.HypervectorError, match='not bipolar'):
        agent.executive.set_policy(np.full(1000, 0.5))
    with pytest.raises(hdc.HypervectorError, match='length'):
        agent.executive.set_policy(np.ones(999))


# --- moving objects -------------------------------------------------------------------

@pytest.mark.parametrize('cell', [(9, 0), (2, 10), (6, 12)])
def test_move_object_then_run_reaches_the_new_position(cell):
    maze = load_maze(FIG1)
    agent = Agent(maze)
    old = maze.objects['k']
    agent.move_object('k', cell)
    assert agent.map.query_position(agent.symbols[agent.names.index('k')]) == ('k', cell)
    result = agent.run('k t h')
    check_success(result)
    assert visits_in_order(result.path, [cell, maze.objects['t'], maze.objects['h']])
    assert result.optimal_moves == maze.optimal_moves(maze.objects['h'],
                                                      [cell, maze.objects['t'], maze.objects['h']])
    assert old != cell


def test_move_object_mid_episode_retargets():
    maze = load_maze(FIG1)
    agent = Agent(maze)
    new_t = (0, 19)
    moved = []

    def move_treasure(agent, pos):
        if not moved and agent.executive.goals_reached == ['k']:
            agent.move_object('t', new_t)
            moved.append(pos)

    result = agent.run('k t h', on_move=move_treasure)
    assert moved
    assert result.success, result.reason
    assert result.goals_reached == GOALS
    assert new_t in result.path


# --- paper mode -------------------------------------------------------------------------

def test_paper_encoding_fails_with_map_miss_on_non_viable_mazes():
    misses = 0
    for seed in range(10):
        agent = Agent(generate_paper_maze(seed), AgentConfig(encoding='paper'))
        if agent.map.viable():
            continue
        result = agent.run('k t h')
        assert not result.success
        assert result.reason.startswith('map miss')
        misses += 1
    assert misses >= 5


def test_paper_encoding_on_the_fig1_file_is_a_map_miss():
    agent = Agent(load_maze(FIG1), AgentConfig(encoding='paper'))
    assert not agent.map.viable()
    result = agent.run('k t h')
    assert not result.success and 'map miss' in result.reason


# --- the planner and the executive in isolation -----------------------------------------

def test_object_planner_reports_unreachable_targets():
    maze = load_maze(FIG1)
    symbols = np.stack([object_symbol(n, 1000, 0) for n in maze.object_names])
    planner = ObjectPlanner(maze, symbols)
    t, k = (symbols[maze.object_names.index(n)] for n in 'tk')
    nxt, hv, edge = planner.plan(t, k)
    assert maze.object_names[nxt] in ('a', 'b')
    assert np.array_equal(hv, symbols[nxt])
    planner.close('d')
    planner.close('e')
    assert not planner.reachable(maze.object_names.index('k'), maze.object_names.index('t'))
    with pytest.raises(PlanningError, match='unreachable'):
        planner.plan(t, k)
    with pytest.raises(SymbolError):
        planner.index('z')


def test_executive_without_a_current_object_is_a_map_miss():
    maze = load_maze(FIG1)
    agent = Agent(maze)
    ex = agent.executive
    ex.observe((0, 0))                     # not on an object
    assert ex.current is None
    ex.set_policy(agent.encode_policy('k'))
    with pytest.raises(PlanningError, match='map miss'):
        ex.subgoal_request()


# --- grid CML + touch sensors alone (paper section 4.1, Fig. 7) ---------------------------

def fig7_maze():
    """A wall straight across the line from start to goal; the only door far south."""
    rows = ['..........#.........' for _ in range(10)]
    rows[0] = 'h' + rows[0][1:]
    rows[9] = '..........b.........'
    return parse_maze('\n'.join(rows))


def test_grid_only_walk_dithers_at_a_wall_across_the_straight_line():
    maze = fig7_maze()
    ok, moves, reason = grid_only_walk(maze, shared_grid(), (2, 5), (2, 15))
    assert not ok
    assert reason == 'dithering'
    assert moves < 10                     # it reaches the wall and bounces along it


def test_grid_only_walk_with_a_path_tracker_finds_the_door():
    maze = fig7_maze()
    ok, moves, reason = grid_only_walk(maze, shared_grid(), (2, 5), (2, 15), tracker=True)
    assert ok, reason
    assert moves >= maze.bfs_distances((2, 5))[2, 15]


def test_grid_only_walk_succeeds_in_an_open_room():
    maze = fig7_maze()
    for start, goal in [((2, 5), (8, 1)), ((0, 0), (9, 9)), ((4, 12), (1, 19))]:
        ok, moves, reason = grid_only_walk(maze, shared_grid(), start, goal)
        assert ok, reason
        assert moves == abs(start[0] - goal[0]) + abs(start[1] - goal[1])


def test_hierarchy_solves_the_fig7_case_the_grid_cml_alone_cannot():
    maze = fig7_maze()
    maze.move_object('h', (2, 5))
    rows = maze.to_text().splitlines()
    rows[2] = rows[2][:15] + 't' + rows[2][16:]
    maze = parse_maze('\n'.join(rows))
    result = Agent(maze).run('t')
    check_success(result, goals=['t'])
    assert 'b' in result.object_path


@pytest.mark.parametrize('policy', ['k t h', 'k t h t k h', 'h k k t'])
def test_next_request_predicts_the_query_made_at_the_next_arrival(policy):
    """Asking C_O one leg ahead (the executive node's prefetch) must ask exactly what the
    arrival will ask: every subgoal_request() of a run equals the next_request() made when
    the previous subgoal was accepted, and the leg into the last goal predicts none."""
    for seed in range(40):
        agent = Agent(generate_paper_maze(seed), AgentConfig())
        ex = agent.executive
        predicted, asked = [], []
        accept, request = ex.accept_subgoal, ex.subgoal_request

        def accept_and_predict(hv):
            accept(hv)
            nxt = ex.next_request()
            predicted.append(None if nxt is None else tuple(map(bytes, nxt)))

        def record_request():
            req = request()
            asked.append(tuple(map(bytes, req)))
            return req
        ex.accept_subgoal, ex.subgoal_request = accept_and_predict, record_request
        result = agent.run(policy)
        assert result.success, (seed, result.reason)
        # The first request is made from the start; each later one was predicted one leg ahead.
        assert predicted[:-1] == asked[1:], seed
        assert predicted[-1] is None, seed         # nothing to ask after the final arrival


def _routes_avoiding(graph, start, goal, avoid) -> bool:
    """Is there a way from ``start`` to ``goal`` through no node of ``avoid``?"""
    seen, todo = {start}, [start]
    while todo:
        a = todo.pop()
        for x, y in graph.edges:
            for u, v in ((x, y), (y, x)):
                if u == a and v not in seen and (v == goal or v not in avoid):
                    seen.add(v)
                    todo.append(v)
    return goal in seen


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 3), st.randoms(use_true_random=False))
def test_goal_only_nodes_are_planned_to_but_never_through(seed, k, rnd):
    """C_O walks from every object to every other through no goal-only node but its
    target (or its start), and says unreachable only when every way has one."""
    graph = Agent(generate_paper_maze(seed)).graph
    planner = ObjectPlanner(graph, build_symbols(graph.names, AgentConfig()))
    names = graph.names
    planner.goal_only = set(rnd.sample(names, k))
    for a in names:
        for b in names:
            if a == b:
                continue
            cur, walked = a, []
            try:
                while cur != b and len(walked) <= len(names):
                    nxt, _hv, _k = planner.plan(planner.symbols[names.index(b)],
                                                planner.symbols[names.index(cur)])
                    cur = names[nxt]
                    walked.append(cur)
            except PlanningError:
                assert not _routes_avoiding(graph, a, b, planner.goal_only - {a, b})
                continue
            assert cur == b and not (set(walked[:-1]) & planner.goal_only), (a, b, walked)
