"""Section latency: one grid-CML step, one object-CML step, one map query, vs networkx BFS /
A* computing the whole path on the same maze; the cost of a goal change."""
from __future__ import annotations

import copy
import time

import numpy as np

from ..core.hierarchy import Agent, AgentConfig
from ..core.world import Maze, generate_paper_maze
from .common import TARGETS, fmt, grid_graph, manhattan, mark, md_table, per_call_us


class _Stop(Exception):
    pass


def _agent_mid_run(maze: Maze, config: AgentConfig, policy: str, moves: int) -> tuple[Agent, tuple]:
    """An agent stopped after ``moves`` moves of ``policy`` (state as in the middle of run)."""
    agent = Agent(maze, config)
    where = {}

    def stop(ag, pos):
        if len(where.setdefault('path', [])) + 1 >= moves:
            where['pos'] = pos
            raise _Stop
        where['path'].append(pos)
    try:
        agent.run(policy, on_move=stop)
    except _Stop:
        agent.executive.observe(where['pos'], moved=True)   # what run() does after on_move
    return agent, where.get('pos', maze.objects['h'])


def latency(d: int = 1000, maze_seeds=(0, 1, 2, 3, 4), number: int = 300, repeat: int = 7,
            episode_reps: int = 20) -> dict:
    """Per-call times of the planners and the map vs networkx on the same mazes (median
    over the mazes)."""
    acc = {}

    def add(name, value):
        acc.setdefault(name, []).append(value)

    for ms in maze_seeds:
        maze = generate_paper_maze(ms)
        agent = Agent(maze, AgentConfig(d=d))
        _time_planner_calls(add, maze, agent, number, repeat)
        G = _time_networkx_paths(add, maze, repeat)
        _time_episodes(add, maze, d, episode_reps)
        _time_goal_change(add, maze, d, G, number, repeat)
    return {k: float(np.median(v)) for k, v in acc.items()}


def _time_planner_calls(add, maze, agent, number: int, repeat: int):
    """The grid CML step, the touch sensors, the object CML and the map, call by call."""
    grid, planner, omap = agent.grid, agent.planner, agent.map
    idx = {n: i for i, n in enumerate(agent.names)}
    sym = agent.symbols
    h, k = maze.objects['h'], maze.objects['k']
    p_star = np.ascontiguousarray(grid.state(k))
    p_t = grid.state(h) + 0.0
    touch = maze.touch(h)
    inhibit = [False] * 4
    # ours: the bounded utilities (GridCML.bounded_utilities), as Agent.run uses them
    add('grid_step', per_call_us(lambda: grid.step(p_star, p_t, touch, inhibit, bounded=True),
                                 number * 5, repeat))
    add('grid_step_eq20', per_call_us(lambda: grid.step(p_star, p_t, touch, inhibit),
                                      number * 5, repeat))
    add('touch', per_call_us(lambda: maze.touch(h), number * 5, repeat))
    cml = planner.cml
    s_t, s_h = cml.S[:, idx['t']].copy(), cml.S[:, idx['h']].copy()
    add('object_cml_step', per_call_us(lambda: cml.step(s_t, s_h), number, repeat))
    add('object_utilities', per_call_us(lambda: cml.utilities(s_t, s_h), number, repeat))
    add('object_plan', per_call_us(lambda: planner.plan(sym[idx['t']], sym[idx['h']]),
                                   number, repeat, setup=planner.forget_traversed))
    add('map_query_position', per_call_us(lambda: omap.query_position(sym[idx['k']]), number, repeat))
    add('map_object_at', per_call_us(lambda: omap.object_at(k), number, repeat))


def _time_networkx_paths(add, maze, repeat: int):
    """The baselines on the same maze: networkx BFS and A* for the whole path h -> k -> t
    -> h, and the core's own BFS optimum. Returns the networkx grid graph."""
    import networkx as nx
    h, k, t = maze.objects['h'], maze.objects['k'], maze.objects['t']
    t0 = time.perf_counter()
    for _ in range(5):
        G = grid_graph(maze)
    add('nx_graph_build', (time.perf_counter() - t0) / 5 * 1e6)
    legs = [(h, k), (k, t), (t, h)]
    add('nx_bfs_path', per_call_us(lambda: [nx.shortest_path(G, a, b) for a, b in legs], 20, repeat))
    add('nx_astar_path', per_call_us(
        lambda: [nx.astar_path(G, a, b, heuristic=manhattan) for a, b in legs], 20, repeat))
    add('core_bfs_optimal', per_call_us(lambda: maze.optimal_moves(h, [k, t, h]), 50, repeat))
    return G


def _time_episodes(add, maze, d: int, episode_reps: int):
    """A whole in-process episode (fresh agents, run() only): per episode and per move."""
    agents = [Agent(maze, AgentConfig(d=d)) for _ in range(episode_reps)]
    t0 = time.perf_counter()
    moves = 0
    for a in agents:
        moves += a.run('k t h').moves
    el = time.perf_counter() - t0
    add('episode_run', el / episode_reps * 1e6)
    add('episode_per_move', el / moves * 1e6)
    add('episode_moves', moves / episode_reps)


def _time_goal_change(add, maze, d: int, G, number: int, repeat: int):
    """A goal change mid-leg (new policy 't h' after 5 moves of 'k t h'): the CML's first
    move on the new policy against A* replanning, with and without rebuilding the graph."""
    import networkx as nx
    h, goal_t = maze.objects['h'], maze.objects['t']
    base, pos = _agent_mid_run(maze, AgentConfig(d=d), 'k t h', 5)
    new_policy = base.encode_policy('t h')
    copies = [copy.deepcopy(base, memo={id(base.grid): base.grid}) for _ in range(number // 3)]
    it = iter(copies)
    holder = {}

    def first_move():
        a = holder['a']
        ex = a.executive
        ex.set_policy(new_policy)
        if ex.needs_subgoal:
            _, hv, _ = a.planner.plan(*ex.subgoal_request())
            ex.accept_subgoal(hv)
        return a.grid.step(a.grid.state(ex.target_cell), a.grid.state(pos), a.maze.touch(pos),
                           [False] * 4, bounded=True)

    add('goal_change_first_move', per_call_us(first_move, len(copies), 1,
                                              setup=lambda: holder.__setitem__('a', next(it))))
    add('astar_replan_first_goal', per_call_us(
        lambda: nx.astar_path(G, pos, goal_t, heuristic=manhattan), 50, repeat))
    add('astar_replan_full', per_call_us(
        lambda: (nx.astar_path(G, pos, goal_t, heuristic=manhattan),
                 nx.astar_path(G, goal_t, h, heuristic=manhattan)), 50, repeat))
    add('astar_replan_with_graph', per_call_us(
        lambda: nx.astar_path(grid_graph(maze), pos, goal_t, heuristic=manhattan), 10, 3))


def latency_markdown(L: dict, d: int) -> str:
    grid = L['grid_step']
    rows = [
        ['grid-CML step `GridCML.step` (ours: bounded Eq. 20 + touch gating + WTA)', f'{grid:.1f}',
         f'{L["nx_bfs_path"] / grid:.0f}x', mark(grid <= TARGETS['grid_step_us'])],
        ['... with Eq. 20 as written (paper mode)', fmt(L.get('grid_step_eq20'), '.1f'),
         '', ''],
        ['touch sensors `Maze.touch`', f'{L["touch"]:.1f}', '', ''],
        ['object-CML step `CML.step` (Alg. A.1: 2 recoveries + gated WTA)', f'{L["object_cml_step"]:.1f}',
         f'{L["nx_bfs_path"] / L["object_cml_step"]:.0f}x', ''],
        ['object utilities `CML.utilities` u = A⁺(s*−s_t) (d·e matvec)', f'{L["object_utilities"]:.1f}', '', ''],
        ['object planner `ObjectPlanner.plan` (ours: + lookahead, inhibition)', f'{L["object_plan"]:.1f}',
         f'{L["nx_bfs_path"] / L["object_plan"]:.0f}x', ''],
        ['map query `ObjectMap.query_position` (Eq. 18-19)', f'{L["map_query_position"]:.1f}',
         f'{L["nx_bfs_path"] / L["map_query_position"]:.0f}x', ''],
        ['map query `ObjectMap.object_at`', f'{L["map_object_at"]:.1f}', '', ''],
        ['whole episode `Agent.run("k t h")` (incl. BFS optimum)', f'{L["episode_run"]:.0f}',
         f'{L["nx_bfs_path"] / L["episode_run"]:.2f}x', ''],
        [f'... per move ({L["episode_moves"]:.0f} moves/episode)', f'{L["episode_per_move"]:.1f}',
         f'{L["nx_bfs_path"] / L["episode_per_move"]:.0f}x', ''],
        ['**baseline** networkx BFS, whole path h→k→t→h (`nx.shortest_path` x3)', f'{L["nx_bfs_path"]:.0f}', '1x', ''],
        ['**baseline** networkx A*, whole path h→k→t→h (Manhattan heuristic)', f'{L["nx_astar_path"]:.0f}',
         f'{L["nx_bfs_path"] / L["nx_astar_path"]:.2f}x', ''],
        ['networkx grid graph construction (once per maze)', f'{L["nx_graph_build"]:.0f}', '', ''],
        ['core BFS `Maze.optimal_moves(h, [k, t, h])`', f'{L["core_bfs_optimal"]:.0f}',
         f'{L["nx_bfs_path"] / L["core_bfs_optimal"]:.1f}x', ''],
    ]
    t1 = md_table(['operation (d=%d, 10x20 paper-class mazes)' % d, 'µs / call',
                   'calls per networkx BFS path', 'target met'], rows)
    gc = L['goal_change_first_move']
    rows2 = [
        ['CML: `Executive.set_policy` + `ObjectPlanner.plan` + `accept_subgoal` + one grid step', f'{gc:.0f}', '1x'],
        ['A* from the robot to the new first goal (graph prebuilt)', f'{L["astar_replan_first_goal"]:.0f}',
         f'{L["astar_replan_first_goal"] / gc:.2f}x'],
        ['A* over the whole new policy (t, then h; graph prebuilt)', f'{L["astar_replan_full"]:.0f}',
         f'{L["astar_replan_full"] / gc:.2f}x'],
        ['A* to the new first goal, rebuilding the graph (world changed)', f'{L["astar_replan_with_graph"]:.0f}',
         f'{L["astar_replan_with_graph"] / gc:.2f}x'],
    ]
    t2 = md_table(['goal change (new policy "t h" after 5 moves of "k t h"): time to first move',
                   'µs', 'relative to CML'], rows2)
    return t1 + '\n\n' + t2
