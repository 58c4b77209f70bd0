"""Benchmarks (issue 4): how good the CML-HDC agent is, how fast, and how it scales.

    cml-maze bench              # full run (a few minutes); writes docs/benchmarks.md
    cml-maze bench --quick      # CI smoke test, < 60 s; prints the tables, writes nothing
    python -m cml_maze_ros.bench [--quick] [--out FILE] [--json FILE] [--sections ...]

Sections (``--sections``, comma-separated; default all):

* ``quality``  success, moves / BFS-optimal moves, object routes vs Dijkstra on the object
  graph, grid legs vs BFS legs, per position encoding (>= 2000 paper-class mazes in full).
* ``latency``  one grid-CML step, one object-CML step, one map query, vs networkx BFS / A*
  computing the whole path on the same maze; cost of a goal change.
* ``scale``    grid 10x20 -> 50x50 -> 100x100, objects 8 -> 64, d 256 -> 10000; the
  cost-per-step curve against d·e.
* ``batch``    1000 full episodes in-process (maze generation + agent + run).
* ``ros``      moves/s through the four node processes vs a DDS round trip (needs rclpy
  and cml_maze_ros/launcher.py; skipped with a note otherwise).

Every time is wall-clock on the machine that runs it and is printed next to a baseline
measured in the same process (networkx on the same maze, or a DDS ping), so the ratios
carry over between machines and the microseconds do not. Per-call times are the median
over several repeats of many calls. No number here is typed in.
"""
from __future__ import annotations

import argparse
import copy
import functools
import json
import os
import platform
import random
import statistics
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from .core import hdc
from .core.grid import GridCML, shared_grid, train_grid_states
from .core.hierarchy import Agent, AgentConfig
from .core.kinds import room_grid_maze, room_grid_shape
from .core.mapping import ENCODINGS
from .core.world import MOVES, Maze, generate_paper_maze
from . import ros_io
from .launcher import stop_process

try:  # progress bars on long sweeps (tqdm is in requirements.txt)
    from tqdm import tqdm as _tqdm
except ImportError:  # pragma: no cover
    _tqdm = None

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO_ROOT / 'docs' / 'benchmarks.md'
SECTIONS = ('quality', 'latency', 'scale', 'batch', 'ros')

# Targets of issue 4, checked (and marked) in the report.
TARGETS = {'success': 1.0, 'ratio_mean': 1.05, 'ratio_max': 1.25, 'grid_step_us': 20.0,
           'batch_1000_s': 5.0, 'ros_moves_per_s': 500.0, 'ros_of_bound': 0.5}


def progress(iterable, desc: str, total: int | None = None):
    """tqdm on a terminal (stderr), a plain iterable otherwise."""
    if _tqdm is None:
        return iterable
    return _tqdm(iterable, desc=desc, total=total, leave=False, disable=None, file=sys.stderr)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ======================================================================================
# maze generators for the scale runs
# ======================================================================================

# Object-count sweep: (objects, rooms); rooms of 4x6 cells. 8 objects on 2x3 rooms gives
# a 9x20 grid, close to the paper's 10x20.
OBJECT_SCALES = ((8, (2, 3)), (16, (3, 4)), (26, (4, 4)), (32, (5, 5)), (64, (7, 7)))


# ======================================================================================
# small helpers
# ======================================================================================

def per_call_us(fn, number: int = 200, repeat: int = 7, setup=None) -> float:
    """Median over ``repeat`` batches of the mean time of ``number`` calls, in µs.

    ``setup`` (optional) runs before every call, outside the timing (for calls that
    change state, e.g. the planner's inhibition)."""
    times = []
    for _ in range(repeat):
        if setup is None:
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            times.append((time.perf_counter() - t0) / number)
        else:
            total = 0.0
            for _ in range(number):
                setup()
                t0 = time.perf_counter()
                fn()
                total += time.perf_counter() - t0
            times.append(total / number)
    return statistics.median(times) * 1e6


def stats(values) -> dict:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return {'n': 0, 'mean': None, 'p95': None, 'max': None}
    return {'n': int(v.size), 'mean': float(v.mean()), 'p95': float(np.percentile(v, 95)),
            'max': float(v.max()), 'min': float(v.min())}


def fmt(x, spec: str = '.3f', none: str = 'n/a') -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return none
    return format(x, spec)


def fmt_bytes(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.0f} {unit}' if unit == 'B' else f'{n:.1f} {unit}'
        n /= 1024
    return f'{n:.1f} GiB'


def md_table(headers, rows) -> str:
    out = ['| ' + ' | '.join(headers) + ' |', '|' + '|'.join('---' for _ in headers) + '|']
    out += ['| ' + ' | '.join(str(c) for c in row) + ' |' for row in rows]
    return '\n'.join(out)


def mark(ok: bool) -> str:
    return 'yes' if ok else '**NO**'


def grid_graph(maze: Maze):
    """networkx graph of the free cells of ``maze`` (4-neighbour moves)."""
    import networkx as nx
    G = nx.Graph()
    free = [(r, c) for r in range(maze.rows) for c in range(maze.cols) if maze.is_free(r, c)]
    G.add_nodes_from(free)
    for r, c in free:
        for nr, nc in ((r + 1, c), (r, c + 1)):
            if maze.is_free(nr, nc):
                G.add_edge((r, c), (nr, nc))
    return G


def manhattan(a, b) -> int:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def object_graph(maze: Maze):
    """The line-of-sight object graph weighted by room distances (networkx)."""
    import networkx as nx
    G = nx.Graph()
    G.add_nodes_from(maze.object_names)
    for a, b in maze.edges:
        G.add_edge(a, b, weight=maze.room_distance(a, b) or 1)
    return G


def memory_of(agent: Agent) -> dict:
    cml = agent.planner.cml
    return {'P': agent.grid.P.nbytes, 'A_grid': agent.grid.A.nbytes, 'S': cml.S.nbytes,
            'A_obj': cml.A.nbytes, 'A_pinv': cml.A_pinv.nbytes, 'G': cml.G.nbytes,
            'keys': agent.map.keys.nbytes}


def split_legs(result, maze: Maze):
    """Cut an episode into object legs: [(from, to, grid moves)] in the order walked."""
    cells = [maze.objects[o] for o in result.object_path]
    legs, start, k = [], 0, 1
    for i, cell in enumerate(result.path):
        if k < len(cells) and i > start and tuple(cell) == tuple(cells[k]):
            legs.append((result.object_path[k - 1], result.object_path[k], i - start))
            start, k = i, k + 1
    return legs


def goal_segments(result):
    """Object path cut at the goals: one object sequence per goal of the policy."""
    segs, cur = [], 0
    op = result.object_path
    for g in result.goals_reached:
        try:
            nxt = op.index(g, cur + 1)
        except ValueError:
            break
        segs.append(op[cur:nxt + 1])
        cur = nxt
    return segs


# ======================================================================================
# 1. quality
# ======================================================================================

def episode_analysis(maze: Maze, result, og, bfs_cache: dict) -> dict:
    """Object-level route vs Dijkstra, grid legs vs BFS legs, for one successful episode."""
    import networkx as nx
    out = {'obj_cost_ratio': [], 'obj_optimal': [], 'obj_hops_optimal': [],
           'leg_ratio': [], 'leg_optimal': []}
    for seg in goal_segments(result):
        if len(seg) < 2:
            continue
        try:
            cost = sum(og[a][b]['weight'] for a, b in zip(seg, seg[1:]))
        except KeyError:             # consecutive objects that are not graph neighbours
            cost = float('nan')
        best = nx.dijkstra_path_length(og, seg[0], seg[-1])
        hops = nx.shortest_path_length(og, seg[0], seg[-1])
        out['obj_cost_ratio'].append(cost / best if best else 1.0)
        out['obj_optimal'].append(bool(abs(cost - best) < 1e-9))
        out['obj_hops_optimal'].append(len(seg) - 1 == hops)
    for a, b, moves in split_legs(result, maze):
        if a not in bfs_cache:
            bfs_cache[a] = maze.bfs_distances(maze.objects[a])
        best = int(bfs_cache[a][maze.objects[b]])
        if best > 0:
            out['leg_ratio'].append(moves / best)
            out['leg_optimal'].append(moves == best)
    return out


def quality(n_mazes: int = 2000, encodings=ENCODINGS, policy: str = 'k t h', seed0: int = 0,
            d: int = 1000) -> dict:
    """Run ``policy`` from home on mazes generate_paper_maze(seed0 .. seed0+n-1)."""
    res = {}
    for enc in encodings:
        config = AgentConfig(d=d, encoding=enc)
        rec = {'success': 0, 'viable': 0, 'success_viable': 0, 'ratios': [], 'reasons': Counter(),
               'obj_cost_ratio': [], 'obj_optimal': [], 'obj_hops_optimal': [],
               'leg_ratio': [], 'leg_optimal': [], 'seconds': 0.0, 'worst': None}
        t0 = time.perf_counter()
        for s in progress(range(seed0, seed0 + n_mazes), f'quality[{enc}]'):
            maze = generate_paper_maze(s)
            agent = Agent(maze, config)
            viable = agent.map.viable()
            r = agent.run(policy)
            rec['viable'] += viable
            if not r.success:
                rec['reasons'][r.reason.split(':')[0]] += 1
                continue
            rec['success'] += 1
            rec['success_viable'] += viable
            rec['ratios'].append(r.ratio)
            if rec['worst'] is None or r.ratio > rec['worst'][1]:
                rec['worst'] = (s, r.ratio, r.moves, r.optimal_moves)
            a = episode_analysis(maze, r, object_graph(maze), {})
            for k, v in a.items():
                rec[k].extend(v)
        rec['seconds'] = time.perf_counter() - t0
        rec['n'] = n_mazes
        rec['ratio'] = stats(rec['ratios'])
        rec['leg'] = stats(rec['leg_ratio'])
        rec['obj'] = stats(rec['obj_cost_ratio'])
        res[enc] = rec
    return res


def quality_markdown(q: dict, n: int) -> str:
    rows = []
    for enc, r in q.items():
        n_ok = r['success']
        rows.append([f'`{enc}`', f'{r["viable"] / n:.3f}', f'{n_ok / n:.4f}',
                     f'{r["success_viable"] / max(1, r["viable"]):.4f}',
                     fmt(r['ratio']['mean'], '.4f'), fmt(r['ratio']['p95'], '.3f'),
                     fmt(r['ratio']['max'], '.3f'),
                     fmt(np.mean(r['obj_optimal']) if r['obj_optimal'] else None, '.4f'),
                     fmt(r['obj']['mean'], '.4f'), fmt(r['obj']['max'], '.3f'),
                     fmt(np.mean(r['leg_optimal']) if r['leg_optimal'] else None, '.4f'),
                     fmt(r['leg']['mean'], '.4f'), fmt(r['leg']['max'], '.3f'),
                     f'{r["seconds"] / n * 1e3:.1f}'])
    t = md_table(['encoding', 'map viable', 'success', 'success if viable',
                  'moves/BFS mean', 'p95', 'max',
                  'object legs shortest', 'object cost/Dijkstra mean', 'max',
                  'grid legs = BFS', 'grid leg/BFS mean', 'max', 'ms/episode'], rows)
    notes = []
    for enc, r in q.items():
        if r['reasons']:
            notes.append(f'* `{enc}` failures: ' + ', '.join(f'{k} x{v}' for k, v in r['reasons'].most_common()))
        if r['worst']:
            s, ratio, moves, opt = r['worst']
            notes.append(f'* `{enc}` worst episode: maze seed {s}, {moves} moves vs {opt} optimal '
                         f'(ratio {ratio:.3f})')
    return t + '\n\n' + '\n'.join(notes)


# ======================================================================================
# 2. latency and goal change
# ======================================================================================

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
    """Per-call times of the planners and the map vs networkx on the same mazes."""
    import networkx as nx
    acc = {}

    def add(name, value):
        acc.setdefault(name, []).append(value)

    for ms in maze_seeds:
        maze = generate_paper_maze(ms)
        agent = Agent(maze, AgentConfig(d=d))
        grid, planner, omap = agent.grid, agent.planner, agent.map
        idx = {n: i for i, n in enumerate(agent.names)}
        sym = agent.symbols
        h, k, t = maze.objects['h'], maze.objects['k'], maze.objects['t']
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

        def reset():
            planner._inhibited, planner._inhibit_key = set(), None
        add('object_plan', per_call_us(lambda: planner.plan(sym[idx['t']], sym[idx['h']]),
                                       number, repeat, setup=reset))
        add('map_query_position', per_call_us(lambda: omap.query_position(sym[idx['k']]), number, repeat))
        add('map_object_at', per_call_us(lambda: omap.object_at(k), number, repeat))
        # networkx on the same maze: whole path h -> k -> t -> h
        t0 = time.perf_counter()
        for _ in range(5):
            G = grid_graph(maze)
        add('nx_graph_build', (time.perf_counter() - t0) / 5 * 1e6)
        legs = [(h, k), (k, t), (t, h)]
        add('nx_bfs_path', per_call_us(lambda: [nx.shortest_path(G, a, b) for a, b in legs], 20, repeat))
        add('nx_astar_path', per_call_us(
            lambda: [nx.astar_path(G, a, b, heuristic=manhattan) for a, b in legs], 20, repeat))
        add('core_bfs_optimal', per_call_us(lambda: maze.optimal_moves(h, [k, t, h]), 50, repeat))
        # a whole in-process episode (fresh agents, run() only)
        agents = [Agent(maze, AgentConfig(d=d)) for _ in range(episode_reps)]
        t0 = time.perf_counter()
        moves = 0
        for a in agents:
            moves += a.run('k t h').moves
        el = time.perf_counter() - t0
        add('episode_run', el / episode_reps * 1e6)
        add('episode_per_move', el / moves * 1e6)
        add('episode_moves', moves / episode_reps)
        # goal change mid-leg: new policy 't h' after 5 moves of 'k t h'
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
        goal_t = maze.objects['t']
        add('astar_replan_first_goal', per_call_us(
            lambda: nx.astar_path(G, pos, goal_t, heuristic=manhattan), 50, repeat))
        add('astar_replan_full', per_call_us(
            lambda: (nx.astar_path(G, pos, goal_t, heuristic=manhattan),
                     nx.astar_path(G, goal_t, h, heuristic=manhattan)), 50, repeat))
        add('astar_replan_with_graph', per_call_us(
            lambda: nx.astar_path(grid_graph(maze), pos, goal_t, heuristic=manhattan), 10, 3))
    return {k: float(np.median(v)) for k, v in acc.items()}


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


# ======================================================================================
# 4. scale
# ======================================================================================

def _run_configs(mazes, config: AgentConfig, grid: GridCML | None, desc: str) -> dict:
    ok, ratios, moves, run_s, viable, reasons = 0, [], 0, 0.0, 0, Counter()
    agent = None
    for maze in progress(mazes, desc):
        agent = Agent(maze, config, grid=grid)
        viable += agent.map.viable()
        t0 = time.perf_counter()
        r = agent.run('k t h')
        run_s += time.perf_counter() - t0
        moves += r.moves
        if r.success:
            ok += 1
            ratios.append(r.ratio)
        else:
            reasons[r.reason.split(':')[0]] += 1
    return {'n': len(mazes), 'success': ok / max(1, len(mazes)), 'viable': viable / max(1, len(mazes)),
            'ratio': stats(ratios), 'run_ms': run_s / max(1, len(mazes)) * 1e3,
            'us_per_move': run_s / max(1, moves) * 1e6, 'reasons': dict(reasons),
            'bundles': int(agent.map.vectors.shape[0]) if agent else None,
            'memory': memory_of(agent) if agent else {}, 'agent': agent}


def _step_times(agent: Agent, number: int, repeat: int) -> dict:
    grid, planner, maze = agent.grid, agent.planner, agent.maze
    idx = {n: i for i, n in enumerate(agent.names)}
    h, k, t = maze.objects['h'], maze.objects['k'], maze.objects['t']
    p_star, p_t = np.ascontiguousarray(grid.state(t)), grid.state(h) + 0.0
    touch = maze.touch(h)
    cml = planner.cml
    s_t, s_h = cml.S[:, idx['t']].copy(), cml.S[:, idx['h']].copy()
    sym = agent.symbols

    def reset():
        planner._inhibited, planner._inhibit_key = set(), None
    return {
        'grid_step': per_call_us(lambda: grid.step(p_star, p_t, touch, [False] * 4, bounded=True),
                                 number * 3, repeat),
        'object_cml_step': per_call_us(lambda: cml.step(s_t, s_h), number, repeat),
        'object_utilities': per_call_us(lambda: cml.utilities(s_t, s_h), number, repeat),
        'object_plan': per_call_us(lambda: planner.plan(sym[idx['t']], sym[idx['h']]), max(5, number // 4),
                                   repeat, setup=reset),
        'map_query': per_call_us(lambda: agent.map.query_position(sym[idx['k']]), number, repeat),
        'e': len(cml.edges), 'nodes': cml.n,
    }


def scale_grid(sizes=((10, 20), (50, 50), (100, 100)), d: int = 1000, n_mazes=(200, 100, 30),
               number: int = 200, repeat: int = 5, extra=((100, 100, 10000, 10),)) -> list:
    """Paper-class mazes on bigger grids (generate_paper_maze takes rows/cols): 4 rooms,
    5 doors, so the object graph stays the paper's. The grid CML is the computed lattice
    (GridCML(trained=False)): see grid_training_cost for why training does not scale."""
    out = []
    configs = [(r, c, d, n) for (r, c), n in zip(sizes, n_mazes)] + list(extra)
    for rows, cols, dd, n in configs:
        t0 = time.perf_counter()
        grid = GridCML(rows, cols, dd, seed=0, trained=False)
        build = time.perf_counter() - t0
        mazes = [generate_paper_maze(s, rows, cols) for s in range(n)]
        res = _run_configs(mazes, AgentConfig(d=dd), grid, f'scale grid {rows}x{cols} d={dd}')
        res.update(_step_times(res.pop('agent'), number, repeat))
        res.update({'rows': rows, 'cols': cols, 'd': dd, 'grid_build_s': build})
        out.append(res)
        del grid, mazes
    return out


def scale_objects(scales=OBJECT_SCALES, d: int = 1000, n_mazes: int = 100, number: int = 100,
                  repeat: int = 5, extra=((26, 10000, 0.1), (32, 10000, 0.1), (64, 10000, 0.1),
                                          (64, 10000, 0.05)),
                  room_size=(4, 6)) -> list:
    """Room-lattice mazes with 8 .. 64 objects (h, k, t + doors) at ``d`` and θ = 0.1; rows
    beyond 26 objects use Greek/Cyrillic door letters. ``extra``: (objects, d, θ) rows on
    top (bigger d, lower θ) to show where the map's capacity comes from."""
    out = []
    rooms_of = dict(scales)
    configs = [(n_obj, rooms, d, 0.1) for n_obj, rooms in scales]
    configs += [(n_obj, rooms_of[n_obj], dd, th) for n_obj, dd, th in extra if n_obj in rooms_of]
    for n_obj, rooms, dd, theta in configs:
        rows, cols = room_grid_shape(rooms, room_size)
        grid = GridCML(rows, cols, dd, seed=0, trained=False)
        mazes = [room_grid_maze(s, rooms, room_size, n_obj) for s in range(n_mazes)]
        res = _run_configs(mazes, AgentConfig(d=dd, theta=theta), grid,
                           f'scale objects n={n_obj} d={dd} theta={theta}')
        res.update(_step_times(res.pop('agent'), number, repeat))
        res.update({'objects': n_obj, 'rooms': rooms, 'rows': rows, 'cols': cols, 'd': dd,
                    'theta': theta, 'edges': res['e']})
        out.append(res)
    return out


def scale_d(ds=(256, 1000, 4000, 10000), n_mazes: int = 200, number: int = 200, repeat: int = 5) -> list:
    """The default 10x20 paper-class setting (trained grid CML) at several d."""
    out = []
    for d in ds:
        mazes = [generate_paper_maze(s) for s in range(n_mazes)]
        res = _run_configs(mazes, AgentConfig(d=d), None, f'scale d={d}')
        res.update(_step_times(res.pop('agent'), number, repeat))
        res['d'] = d
        out.append(res)
    return out


def step_cost_curve(ds=(256, 512, 1000, 2000, 4000, 10000), number: int = 300, repeat: int = 7,
                    maze_seed: int = 0) -> list:
    """Per-call cost of each planner operation against d·e (e = 4 grid actions, e = 26
    object edges on a paper-class maze)."""
    out = []
    maze = generate_paper_maze(maze_seed)
    for d in ds:
        agent = Agent(maze, AgentConfig(d=d))
        row = _step_times(agent, number, repeat)
        row['d'] = d
        out.append(row)
    return out


def grid_training_cost(sizes=((10, 20), (15, 30), (20, 40)), d: int = 1000) -> list:
    """Delta-rule training of P (train_grid_states): epochs and time grow with the grid;
    its dense (E x n) scatter matrix alone is E·n·8 bytes."""
    out = []
    for rows, cols in sizes:
        rng = np.random.default_rng(0)
        a_s, a_e = hdc.random_bipolar(rng, 2, d).astype(float)
        from .core.grid import grid_actions, grid_edges
        A = grid_actions(a_s, a_e)
        t0 = time.perf_counter()
        _P, epochs = train_grid_states(A, rows, cols)
        el = time.perf_counter() - t0
        E = len(grid_edges(rows, cols))
        out.append({'rows': rows, 'cols': cols, 'epochs': epochs, 'seconds': el,
                    'scatter_bytes': E * rows * cols * 8})
    for rows, cols in ((50, 50), (100, 100)):
        E = 4 * rows * cols - 2 * (rows + cols)
        out.append({'rows': rows, 'cols': cols, 'epochs': None, 'seconds': None,
                    'scatter_bytes': E * rows * cols * 8})
    return out


def _mem_cell(m: dict) -> str:
    return (f'P {fmt_bytes(m["P"])}, S {fmt_bytes(m["S"])}, A {fmt_bytes(m["A_obj"])}, '
            f'A⁺ {fmt_bytes(m["A_pinv"])}, keys {fmt_bytes(m["keys"])}')


def scale_markdown(sg, so, sd, curve, train) -> str:
    parts = []
    if sg:
        rows = [[f'{r["rows"]}x{r["cols"]}', r['d'], r['n'], f'{r["success"]:.3f}',
                 fmt(r['ratio']['mean'], '.4f'), fmt(r['ratio']['max'], '.3f'),
                 f'{r["grid_step"]:.1f}', f'{r["us_per_move"]:.1f}', f'{r["run_ms"]:.1f}',
                 f'{r["grid_build_s"]:.2f}', _mem_cell(r['memory'])] for r in sg]
        parts.append('**Grid size** (paper-class mazes: 4 rooms, 5 doors, 8 objects; grid CML = '
                     'computed lattice)\n\n' + md_table(
                         ['grid', 'd', 'mazes', 'success', 'moves/BFS mean', 'max', 'grid step µs',
                          'µs/move (whole run)', 'ms/episode', 'grid CML build s', 'memory'], rows))
    if so:
        rows = [[r['objects'], f'{r["rooms"][0]}x{r["rooms"][1]}', f'{r["rows"]}x{r["cols"]}', r['d'],
                 r['theta'], r['edges'], r.get('bundles', 1), r['n'], f'{r["viable"]:.3f}',
                 f'{r["success"]:.3f}',
                 fmt(r['ratio']['mean'], '.4f'), fmt(r['ratio']['max'], '.3f'),
                 f'{r["object_cml_step"]:.1f}', f'{r["object_plan"]:.0f}', f'{r["map_query"]:.1f}',
                 f'{r["run_ms"]:.1f}', _mem_cell(r['memory']),
                 ', '.join(f'{k} x{v}' for k, v in r['reasons'].items()) or '-'] for r in so]
        parts.append('**Objects** (room-lattice mazes, rooms of 4x6 cells; e = directed object-graph '
                     'edges)\n\n' + md_table(
                         ['objects', 'rooms', 'grid', 'd', 'θ', 'e', 'map bundles', 'mazes',
                          'map viable', 'success',
                          'moves/BFS mean', 'max', 'CML.step µs', 'plan µs', 'map query µs',
                          'ms/episode', 'memory', 'failures'], rows))
    if sd:
        rows = [[r['d'], r.get('bundles', 1), r['n'], f'{r["viable"]:.3f}', f'{r["success"]:.3f}',
                 fmt(r['ratio']['mean'], '.4f'),
                 fmt(r['ratio']['max'], '.3f'), f'{r["grid_step"]:.1f}', f'{r["object_cml_step"]:.1f}',
                 f'{r["object_plan"]:.0f}', f'{r["map_query"]:.1f}', f'{r["us_per_move"]:.1f}',
                 _mem_cell(r['memory'])] for r in sd]
        parts.append('**Hypervector length d** (10x20 paper-class mazes, trained grid CML)\n\n' + md_table(
            ['d', 'map bundles', 'mazes', 'map viable', 'success', 'moves/BFS mean', 'max', 'grid step µs',
             'CML.step µs', 'plan µs', 'map query µs', 'µs/move', 'memory'], rows))
    if curve:
        parts.append(curve_markdown(curve))
    if train:
        rows = [[f'{r["rows"]}x{r["cols"]}', r['epochs'] if r['epochs'] else 'not run',
                 fmt(r['seconds'], '.2f', 'not run'), fmt_bytes(r['scatter_bytes'])] for r in train]
        parts.append('**Training the grid CML by the delta rule** (`train_grid_states`, d=1000)\n\n'
                     + md_table(['grid', 'epochs to converge', 'seconds', 'dense scatter matrix'], rows))
    return '\n\n'.join(parts)


def curve_markdown(curve) -> str:
    rows = []
    for r in curve:
        rows.append([r['d'], 4 * r['d'], f'{r["grid_step"]:.2f}', r['e'] * r['d'],
                     f'{r["object_utilities"]:.2f}', f'{r["object_cml_step"]:.2f}',
                     f'{r["object_plan"]:.1f}', f'{r["map_query"]:.2f}'])
    t = md_table(['d', 'd·e grid (e=4)', 'grid step µs', 'd·e object (e=%d)' % curve[0]['e'],
                  'A⁺(s*−s_t) µs', 'CML.step µs', 'plan µs', 'map query µs'], rows)
    return '**Cost per step against d·e**\n\n' + t + '\n\n' + curve_analysis(curve)


def curve_analysis(curve) -> str:
    """Words for the curve: fitted slope on log-log and where it bends."""
    d = np.array([r['d'] for r in curve], dtype=float)
    lines = []
    for key, label, e in (('grid_step', 'grid step', 4), ('object_utilities', 'A⁺(s*−s_t) matvec', curve[0]['e']),
                          ('object_cml_step', 'object CML.step', curve[0]['e']),
                          ('map_query', 'map query', None), ('object_plan', 'object planner', curve[0]['e'])):
        y = np.array([r[key] for r in curve], dtype=float)
        slope = np.polyfit(np.log(d), np.log(y), 1)[0]
        # fixed cost: intercept of a straight line through the points (y = a + b·d)
        b, a = np.polyfit(d, y, 1)
        half = a / b if b > 0 else float('inf')   # d at which the d-proportional part equals the fixed part
        lines.append(f'* {label}: {y[0]:.1f} µs at d={int(d[0])} -> {y[-1]:.1f} µs at d={int(d[-1])} '
                     f'({y[-1] / y[0]:.1f}x for {d[-1] / d[0]:.0f}x d·e); log-log slope {slope:.2f} '
                     f'(1 = linear); linear fit {a:.1f} µs + {b * 1000:.2f} µs per 1000 d'
                     + (f', the fixed part dominates below d ≈ {half:.0f}' if np.isfinite(half) and half > d[0] else ''))
    return '\n'.join(lines)


def plot_step_cost(curve, path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    d = np.array([r['d'] for r in curve], dtype=float)
    e_obj = curve[0]['e']
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for key, label, e, style in (('grid_step', 'grid CML step (e=4)', 4, 'o-'),
                                 ('object_utilities', f'A⁺(s*−s_t) matvec (e={e_obj})', e_obj, 's-'),
                                 ('object_cml_step', f'object CML.step (e={e_obj})', e_obj, '^-'),
                                 ('map_query', 'map query (n=8 keys)', e_obj, 'd-')):
        y = np.array([r[key] for r in curve])
        ax.loglog(d * e, y, style, label=label)
        ax.loglog(d * e, y[0] * (d * e) / (d[0] * e), ':', color=ax.lines[-1].get_color(), alpha=0.5)
    ax.set_xlabel('d · e')
    ax.set_ylabel('µs per call')
    ax.set_title('Cost per step vs d·e (dotted: linear from the first point)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ======================================================================================
# 5. batch throughput
# ======================================================================================

def batch(n: int = 1000, d: int = 1000, seed0: int = 0) -> dict:
    """n full episodes in-process: generate_paper_maze + Agent + run('k t h')."""
    shared_grid(10, 20, d, 0)                       # learned once per process, not per episode
    t_maze = t_agent = t_run = 0.0
    ok = 0
    t0 = time.perf_counter()
    for s in progress(range(seed0, seed0 + n), f'batch {n} episodes'):
        a = time.perf_counter()
        maze = generate_paper_maze(s)
        b = time.perf_counter()
        agent = Agent(maze, AgentConfig(d=d))
        c = time.perf_counter()
        ok += agent.run('k t h').success
        t_maze += b - a
        t_agent += c - b
        t_run += time.perf_counter() - c
    wall = time.perf_counter() - t0
    return {'n': n, 'wall_s': wall, 'success': ok / n, 'episodes_per_s': n / wall,
            'maze_ms': t_maze / n * 1e3, 'agent_ms': t_agent / n * 1e3, 'run_ms': t_run / n * 1e3,
            'wall_1000_s': wall / n * 1000}


def batch_markdown(B: dict) -> str:
    rows = [[B['n'], f'{B["wall_s"]:.2f}', f'{B["wall_1000_s"]:.2f}', f'{B["episodes_per_s"]:.0f}',
             f'{B["maze_ms"]:.2f}', f'{B["agent_ms"]:.2f}', f'{B["run_ms"]:.2f}', f'{B["success"]:.3f}',
             mark(B['wall_1000_s'] <= TARGETS['batch_1000_s'])]]
    return md_table(['episodes', 'wall s', 's per 1000', 'episodes/s', 'maze gen ms', 'Agent() ms',
                     'run() ms', 'success', '<= 5 s / 1000'], rows)


# ======================================================================================
# 3. the ROS graph: moves/s through four processes vs a DDS round trip
# ======================================================================================

_ECHO = r'''
import sys, rclpy
from rclpy.node import Node
from std_msgs.msg import String
from cml_maze_ros import ros_io
rclpy.init()
node = Node('cml_bench_echo')
pub = node.create_publisher(String, 'cml_bench_pong', 10)
node.create_subscription(String, 'cml_bench_ping', lambda m: pub.publish(m), 10)
executor = ros_io.make_executor(sys.argv[1])
executor.add_node(node)
print('ready', flush=True)
try:
    while rclpy.ok():
        executor.spin_once(timeout_sec=1.0)
except BaseException:
    pass
'''


def ros_available() -> str | None:
    """None if the ROS graph can be measured, else why not."""
    here = Path(__file__).resolve().parent
    nodes = sorted(p.name for p in (here / 'nodes').glob('*.py') if p.name != '__init__.py')
    if not (here / 'launcher.py').exists() or not nodes:
        return 'cml_maze_ros/launcher.py or cml_maze_ros/nodes/*.py missing'
    try:
        import rclpy  # noqa: F401
        import std_msgs  # noqa: F401
    except ImportError as err:
        return f'rclpy not importable: {err}'
    return None


def _ros_env() -> dict:
    env = os.environ.copy()
    env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() ^ time.time_ns()).randrange(101, 200))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('ROS_STATIC_PEERS', None)
    pkg_parent = str(Path(__file__).resolve().parents[1])
    env['PYTHONPATH'] = os.pathsep.join([pkg_parent] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    env['PYTHONUNBUFFERED'] = '1'
    return env


def dds_round_trip(n: int = 300, payload: int = 120, executor: str = 'single') -> dict:
    """Ping-pong over two topics to an echo process on the same machine (std_msgs/String),
    both ends spinning the rclpy executor ``executor`` (ros_io.make_executor)."""
    env = _ros_env()
    proc = subprocess.Popen([sys.executable, '-c', _ECHO, executor], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, start_new_session=True)
    old = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import String
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        proc.stdout.readline()                   # 'ready'
        node = rclpy.create_node('cml_bench_ping', context=ctx)
        ex = ros_io.make_executor(executor, context=ctx)
        ex.add_node(node)
        got = []
        pub = node.create_publisher(String, 'cml_bench_ping', 10)
        node.create_subscription(String, 'cml_bench_pong', lambda m: got.append(m.data), 10)
        msg = String()
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:    # discovery
            msg.data = 'hello'
            pub.publish(msg)
            ex.spin_once(timeout_sec=0.1)
        if not got:
            raise RuntimeError('no echo within 30 s (DDS discovery failed?)')
        for _ in range(20):
            ex.spin_once(timeout_sec=0.01)
        rtts = []
        body = 'x' * payload
        for i in range(n):
            got.clear()
            msg.data = f'{i} {body}'
            t0 = time.perf_counter()
            pub.publish(msg)
            while not any(g.startswith(f'{i} ') for g in got):
                ex.spin_once(timeout_sec=1.0)
                if time.perf_counter() - t0 > 5:
                    break
            rtts.append(time.perf_counter() - t0)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        stop_process(proc)
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    r = np.array(rtts) * 1e3
    return {'n': n, 'executor': executor, 'median_ms': float(np.median(r)),
            'p95_ms': float(np.percentile(r, 95)), 'min_ms': float(r.min())}


# The step path is traced in the node processes by a sitecustomize module on PYTHONPATH
# (written to a temporary folder by ros_trace_run; active only with CML_BENCH_TRACE set):
# it timestamps every rclpy publish (start, end) and every subscription callback (start,
# end) with time.monotonic(), which is one clock for all processes of the machine, and
# writes them at exit. No node file is changed for it.
_TRACE_SITECUSTOMIZE = r'''
import os
if os.environ.get('CML_BENCH_TRACE'):
    try:
        import atexit, sys, time
        import rclpy.node, rclpy.publisher
    except ImportError:
        pass
    else:
        _events, _mono = [], time.monotonic

        def _dump():
            mod = next((a for a in getattr(sys, 'orig_argv', sys.argv) if a.startswith('cml_maze_ros.')), 'other')
            path = os.path.join(os.environ['CML_BENCH_TRACE'], f'{mod}.{os.getpid()}.trace')
            with open(path, 'w') as fh:
                fh.write(f'# {mod}\n')
                fh.writelines(f'{t:.9f} {k} {topic}\n' for t, k, topic in _events)
        atexit.register(_dump)
        _publish = rclpy.publisher.Publisher.publish

        def publish(self, msg):
            _events.append((_mono(), 'pub', self.topic_name))
            try:
                return _publish(self, msg)
            finally:
                _events.append((_mono(), 'pubend', self.topic_name))
        rclpy.publisher.Publisher.publish = publish
        _create = rclpy.node.Node.create_subscription

        def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
            def traced(msg, _cb=callback, _topic=topic):
                _events.append((_mono(), 'cb', _topic))
                try:
                    return _cb(msg)
                finally:
                    _events.append((_mono(), 'end', _topic))
            return _create(self, msg_type, topic, traced, *args, **kwargs)
        rclpy.node.Node.create_subscription = create_subscription
'''

LONG_POLICY = ' '.join(['k t h'] * 8)       # 24 goals, 416 moves on maze seed 0


def ros_episode(maze_seed: int, timeout: float = 120.0, policy: str | None = None,
                env_extra: dict | None = None, prefix=(), launcher_args=()) -> dict:
    """One launcher run (four node processes) with --exit-on-complete; parse its status.

    The rate is taken between the first status that carries a move count (normally
    policy_accepted at 0 moves) and the final one, from the executive's own stamps."""
    env = _ros_env()
    env.update(env_extra or {})
    cmd = list(prefix) + [sys.executable, '-m', 'cml_maze_ros.launcher', '--exit-on-complete',
                          '--output', 'null', '--timeout', str(timeout), '-p', f'maze_seed:={maze_seed}',
                          *launcher_args]
    if policy:
        cmd += ['-p', f'policy:={policy}']
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            stdin=subprocess.DEVNULL, start_new_session=True, text=True)
    statuses = []
    first_status = None
    rc = None
    try:
        for line in proc.stdout:
            if line.startswith('[status] '):
                state, _, rest = line[len('[status] '):].partition(' ')
                try:
                    body = json.loads(rest)
                except json.JSONDecodeError:
                    continue
                body['state'] = state
                statuses.append(body)
                if first_status is None:
                    first_status = time.perf_counter() - t0
        rc = proc.wait(timeout=timeout + 30)
    finally:
        stop_process(proc)
    wall = time.perf_counter() - t0
    counted = [s for s in statuses if 'moves' in s and 'stamp' in s and
               s['state'] in ('policy_accepted', 'subgoal', 'subgoal_reached', 'goal_reached')]
    end = [s for s in statuses if s['state'] in ('complete', 'failed')]
    if not counted or not end:
        return {'maze_seed': maze_seed, 'rc': rc, 'ok': False, 'wall_s': wall, 'policy': policy,
                'reason': 'no policy_accepted/complete status', 'statuses': len(statuses)}
    moves = int(end[-1].get('moves', 0))
    timed = moves - int(counted[0]['moves'])
    run_s = float(end[-1]['stamp']) - float(counted[0]['stamp'])
    return {'maze_seed': maze_seed, 'rc': rc, 'ok': end[-1]['state'] == 'complete', 'moves': moves,
            'run_s': run_s, 'moves_per_s': timed / run_s if run_s > 0 else None,
            'ms_per_move': run_s / timed * 1e3 if timed else None, 'wall_s': wall,
            'startup_s': first_status, 'policy': policy, 'goals': len((policy or 'k t h').split())}


def read_traces(folder) -> dict:
    """{node: [(t, kind, topic)]} from the .trace files of a traced run."""
    out = {}
    for f in sorted(Path(folder).glob('*.trace')):
        lines = f.read_text(encoding='utf-8').splitlines()
        if not lines:
            continue
        node = lines[0].lstrip('# ').strip().rsplit('.', 1)[-1]
        events = []
        for line in lines[1:]:
            t, kind, topic = line.split(' ', 2)
            events.append((float(t), kind, topic.rsplit('/', 1)[-1]))
        out[node] = events
    return out


def analyse_trace(ev: dict) -> dict:
    """Cut each move into its four segments on the critical path and account for the rest.

    Per move i: grid_planner publishes move_i -> maze_sim's move callback starts (hop 1:
    publish + DDS + wake-up + rclpy take) -> maze_sim publishes move_result (its work) ->
    grid_planner's move_result callback starts (hop 2) -> grid_planner publishes move_i+1
    (its work, or the wait for a new grid_target after an arrival: the executive and
    object_planner round of a subgoal). Also callbacks, busy time and publishes per move
    in every process over the same window."""
    def times(node, kind, topic):
        return np.array([t for t, k, tp in ev.get(node, ()) if k == kind and tp == topic])
    gp_pub = times('grid_planner', 'pub', 'move')
    ms_cb = times('maze_sim', 'cb', 'move')
    ms_pub = times('maze_sim', 'pub', 'move_result')
    gp_cb = times('grid_planner', 'cb', 'move_result')
    gp_target = times('grid_planner', 'cb', 'grid_target')
    n = min(len(gp_pub), len(ms_cb), len(ms_pub), len(gp_cb))
    if n < 3:
        return {'moves': n}
    gp_pub, ms_cb, ms_pub, gp_cb = gp_pub[:n], ms_cb[:n], ms_pub[:n], gp_cb[:n]
    t0, t1 = gp_pub[0], gp_pub[-1]
    hop1, ms_work, hop2 = ms_cb - gp_pub, ms_pub - ms_cb, gp_cb - ms_pub
    gap = gp_pub[1:] - gp_cb[:-1]                        # result received -> next move sent
    # a gap with a grid_target callback inside it waited for the next subgoal
    waited = np.array([bool(((gp_target > a) & (gp_target < b)).any())
                       for a, b in zip(gp_cb[:-1], gp_pub[1:])])
    per_move = (t1 - t0) / (n - 1)

    def st(x):
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return {'median_ms': None, 'mean_ms': None, 'per_move_ms': 0.0, 'n': 0}
        return {'median_ms': float(np.median(x) * 1e3), 'mean_ms': float(x.mean() * 1e3),
                'p90_ms': float(np.percentile(x, 90) * 1e3), 'n': int(x.size),
                'per_move_ms': float(x.sum() / (n - 1) * 1e3)}
    segments = {'hop1': st(hop1[:-1]), 'maze_sim': st(ms_work[:-1]), 'hop2': st(hop2[:-1]),
                'grid_planner': st(gap[~waited]), 'subgoal_wait': st(gap[waited])}
    nodes = {}
    for node, events in ev.items():
        calls, busy, pubs, pub_s, start, pstart = Counter(), Counter(), Counter(), Counter(), {}, {}
        for t, kind, topic in events:
            if not t0 <= t <= t1:
                continue
            if kind == 'cb':
                start[topic] = t
                calls[topic] += 1
            elif kind == 'end' and topic in start:
                busy[topic] += t - start.pop(topic)
            elif kind == 'pub':
                pstart[topic] = t
                pubs[topic] += 1
            elif kind == 'pubend' and topic in pstart:
                pub_s[topic] += t - pstart.pop(topic)
        nodes[node] = {'callbacks': {k: v / (n - 1) for k, v in calls.items()},
                       'busy_ms': {k: v / (n - 1) * 1e3 for k, v in busy.items()},
                       'publishes': {k: v / (n - 1) for k, v in pubs.items()},
                       'publish_ms': {k: v / (n - 1) * 1e3 for k, v in pub_s.items()}}
    return {'moves': n, 'ms_per_move': per_move * 1e3, 'segments': segments,
            'subgoal_waits': int(waited.sum()), 'nodes': nodes}


def ros_trace_run(maze_seed: int = 0, policy: str = LONG_POLICY) -> dict:
    """One long launcher run with the tracing sitecustomize on PYTHONPATH."""
    import tempfile
    with tempfile.TemporaryDirectory(prefix='cml_bench_trace_') as tmp:
        hook, out = Path(tmp) / 'hook', Path(tmp) / 'trace'
        hook.mkdir()
        out.mkdir()
        (hook / 'sitecustomize.py').write_text(_TRACE_SITECUSTOMIZE, encoding='utf-8')
        env = _ros_env()
        extra = {'CML_BENCH_TRACE': str(out),
                 'PYTHONPATH': os.pathsep.join([str(hook), env['PYTHONPATH']])}
        run = ros_episode(maze_seed, timeout=60.0, policy=policy, env_extra=extra,
                          launcher_args=('--view', 'none'))
        trace = analyse_trace(read_traces(out))
    trace['run'] = run
    return trace


def _pyspy() -> str | None:
    import shutil
    exe = Path(sys.executable).with_name('py-spy')
    return str(exe) if exe.exists() else shutil.which('py-spy')


@functools.lru_cache(maxsize=None)
def _node_spin_frame() -> str:
    """The py-spy frame of the nodes' ``executor.spin_once(...)`` line (nodes/common.py). With
    the C++ EventsExecutor py-spy sees no deeper Python frame while it waits, so samples that
    end here are the wait plus the executor's own C++ work (take, deserialise, dispatch)."""
    try:
        import inspect
        from .nodes import common
        lines, first = inspect.getsourcelines(common.spin)
        k = next(i for i, line in enumerate(lines) if 'executor.spin_once(' in line)
        return f'spin (cml_maze_ros/nodes/common.py:{first + k})'
    except Exception:                                         # pragma: no cover
        return 'spin (cml_maze_ros/nodes/common.py:?)'


@functools.lru_cache(maxsize=None)
def _rcl_wait_frame() -> str:
    """The py-spy frame of rclpy's blocking ``wait_set.wait(...)`` line (idle time)."""
    try:
        import inspect
        import rclpy.executors as ex
        lines, first = inspect.getsourcelines(ex.Executor._wait_for_ready_callbacks)
        k = next(i for i, line in enumerate(lines) if 'wait_set.wait(' in line)
        return f'Executor._wait_for_ready_callbacks (rclpy/executors.py:{first + k})'
    except Exception:                                         # pragma: no cover
        return 'Executor._wait_for_ready_callbacks (rclpy/executors.py:?)'


PROFILE_CATEGORIES = (
    # (category, test on a frame 'function (file:line)'), first match from the leaf up wins
    ('wait (rcl_wait: idle until a message)', lambda f: f == _rcl_wait_frame()),
    ('wait + C++ EventsExecutor (idle, take, dispatch)',
     lambda f: f.startswith('spin (') and f.endswith(_node_spin_frame()[len('spin ('):])),
    ('publish (rclpy + DDS write)', lambda f: f.startswith('Publisher.publish (rclpy/')),
    ('message <-> numpy/JSON (ros_io)', lambda f: 'cml_maze_ros/ros_io.py' in f),
    ('core compute (cml_maze_ros/core)', lambda f: 'cml_maze_ros/core/' in f),
    ('node callback code (cml_maze_ros/nodes)', lambda f: 'cml_maze_ros/nodes/' in f and 'common.py' not in f),
    ('rclpy executor (wait set, take, tasks)', lambda f: 'rclpy/' in f),
)


@functools.lru_cache(maxsize=None)
def _classify_frame(frame: str) -> str | None:
    return next((name for name, test in PROFILE_CATEGORIES if test(frame)), None)


def classify_stack(frames) -> str:
    """Category of one sampled stack (outermost first), judged from the leaf upwards."""
    for frame in reversed(frames):
        name = _classify_frame(frame)
        if name:
            return name
    return 'other (Python, numpy, json)'


def aggregate_pyspy(raw_text: str) -> dict:
    """py-spy --format raw (collapsed stacks, with --subprocesses and --idle): per node, the
    samples taken while it spins (start-up and imports left out), split into categories."""
    out = {}
    spin_line = _node_spin_frame()[len('spin ('):]
    for line in raw_text.splitlines():
        stack, _, count = line.rpartition(' ')
        if not stack or not count.isdigit():
            continue
        frames = stack.split(';')
        node = next((f.split('cml_maze_ros.nodes.')[1].split(' ')[0].split('"')[0]
                     for f in frames[:3] if 'cml_maze_ros.nodes.' in f), None)
        if node is None or not any(f.startswith('spin (rclpy/') or
                                   (f.startswith('spin (') and f.endswith(spin_line)) for f in frames):
            continue
        cat = classify_stack(frames)
        rec = out.setdefault(node, Counter())
        rec[cat] += int(count)
    return {k: dict(v) for k, v in out.items()}


def ros_profile_run(maze_seed: int = 0, policy: str = LONG_POLICY, rate: int = 250) -> dict:
    """One long launcher run under py-spy (all four node processes, idle included)."""
    exe = _pyspy()
    if exe is None:
        return {'skipped': 'py-spy not installed (pip install -r requirements.txt)'}
    import tempfile
    with tempfile.TemporaryDirectory(prefix='cml_bench_pyspy_') as tmp:
        raw = Path(tmp) / 'profile.txt'
        prefix = [exe, 'record', '--subprocesses', '--idle', '--nonblocking', '--rate', str(rate),
                  '--format', 'raw', '--output', str(raw), '--']
        run = ros_episode(maze_seed, timeout=60.0, policy=policy, prefix=prefix,
                          launcher_args=('--view', 'none'))
        if not raw.exists():
            return {'skipped': 'py-spy wrote no profile (needs ptrace permission)', 'run': run}
        prof = aggregate_pyspy(raw.read_text(encoding='utf-8'))
    return {'run': run, 'rate': rate, 'nodes': prof}


def inprocess_step_path(n: int = 2000) -> dict:
    """The Python work of one move without DDS: grid_planner.maybe_step (step + move
    publish) and maze_sim.on_move (move, touch, move_result/pose/touch publishes) and
    grid_planner.on_result, on real node objects in this process (publishers matched by
    nobody, so a publish costs its serialisation only)."""
    import rclpy
    from .nodes.grid_planner import GridPlanner
    from .nodes.maze_sim import MazeSim
    ctx_env = _ros_env()
    old = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    os.environ['ROS_DOMAIN_ID'] = ctx_env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init(args=['bench', '--ros-args', '-r', '__ns:=/cml_maze_bench', '--log-level', 'error'])
    try:
        gp, ms = GridPlanner(), MazeSim()
        home, goal = ms.maze.objects['h'], ms.maze.objects['t']
        gp.target = (1, gp.grid.state(goal).astype(float))
        gp.layout_seq = ms.layout_seq            # the layout is in (it gates the first step)
        t_step = t_sim = t_result = 0.0
        for _ in range(n):
            ms.robot = home
            gp.pending, gp.cell, gp.visited = None, home, set()
            gp.touch, gp.p_t, gp.immediate = ms.maze.touch(home), gp.grid.state(home), True
            a = time.perf_counter()
            gp.maybe_step()
            b = time.perf_counter()
            seq, move, _pred, _sent = gp.pending
            req = ros_io.json_to_msg({'move': MOVES[move], 'seq': seq, 'target_seq': 1,
                                      'session': gp.session}, 'move')
            c = time.perf_counter()
            ms.on_move(req)
            d = time.perf_counter()
            res = ros_io.json_to_msg(ms.last_result, 'move_result')
            gp.immediate = False                 # on_result without starting the next step
            e = time.perf_counter()
            gp.on_result(res)
            f = time.perf_counter()
            t_step += b - a
            t_sim += d - c
            t_result += f - e
        gp.destroy_node()
        ms.destroy_node()
    finally:
        rclpy.try_shutdown()
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return {'n': n, 'grid_step_us': t_step / n * 1e6, 'maze_sim_us': t_sim / n * 1e6,
            'grid_result_us': t_result / n * 1e6,
            'total_us': (t_step + t_sim + t_result) / n * 1e6}


def _message_sizes() -> dict:
    move = ros_io.json_to_msg({'move': 'E', 'seq': 412, 'target_seq': 57, 'session': 'a1b2c3d4'}, 'move')
    result = ros_io.json_to_msg({'seq': 412, 'row': 3, 'col': 15, 'touch': [1, 0, 1, 1], 'accepted': True,
                                 'error': None, 'moves': 412, 'session': 'a1b2c3d4'}, 'move_result')
    return {'move': len(move.data), 'move_result': len(result.data)}


def ros_graph(maze_seeds=(0, 1, 2), rtt_n: int = 300, long_runs: int = 2, trace: bool = True,
              profile: bool = True) -> dict:
    why = ros_available()
    if why:
        return {'skipped': why}
    sizes = _message_sizes()
    log(f'[bench] ros: DDS round trip, {rtt_n} pings of {sizes["move_result"]} bytes, per executor')
    rtts = {ex: dds_round_trip(rtt_n, payload=sizes['move_result'] - 4, executor=ex)
            for ex in ros_io.EXECUTORS}
    rtt = min(rtts.values(), key=lambda r: r['median_ms'])   # the bound: the faster one
    log(f'[bench] ros: {len(maze_seeds)} short + {long_runs} x 3 long launcher runs')
    # The launcher listens to status only (--view none): the view is a sixth consumer of
    # every move on two cores; one long run with it is reported beside the others.
    quiet = ('--view', 'none')
    runs = [ros_episode(s, launcher_args=quiet) for s in maze_seeds]
    long, long_single, long_view = [], [], []
    for _ in range(long_runs):              # interleaved, so load changes hit all three
        long.append(ros_episode(0, timeout=60.0, policy=LONG_POLICY, launcher_args=quiet))
        long_single.append(ros_episode(0, timeout=60.0, policy=LONG_POLICY,
                                       launcher_args=quiet + ('-p', 'executor:=single')))
        long_view.append(ros_episode(0, timeout=60.0, policy=LONG_POLICY,
                                     launcher_args=('--view', 'plain')))
    for run, executor, view in ([(r, 'events', 'none') for r in runs + long]
                                + [(r, 'single', 'none') for r in long_single]
                                + [(r, 'events', 'plain') for r in long_view]):
        run['executor'], run['view'] = executor, view
    inproc = []
    for s in maze_seeds:
        agent = Agent(generate_paper_maze(s), AgentConfig())
        t0 = time.perf_counter()
        r = agent.run('k t h')
        inproc.append({'moves': r.moves, 's': time.perf_counter() - t0})
    out = {'rtt': rtt, 'rtts': rtts, 'runs': runs, 'long': long, 'long_single': long_single,
           'long_view': long_view, 'inproc': inproc, 'sizes': sizes}
    try:
        out['step_path'] = inprocess_step_path()
    except Exception as err:                                  # pragma: no cover
        out['step_path'] = {'skipped': repr(err)}
    if trace:
        log('[bench] ros: traced run')
        out['trace'] = ros_trace_run()
    if profile:
        log('[bench] ros: py-spy run')
        out['profile'] = ros_profile_run()
    ok = [r['moves_per_s'] for r in long if r.get('ok') and r.get('moves_per_s')]
    out['moves_per_s'] = float(np.median(ok)) if ok else None
    for key in ('long_single', 'long_view'):
        got = [r['moves_per_s'] for r in out[key] if r.get('ok') and r.get('moves_per_s')]
        out[f'{key}_moves_per_s'] = float(np.median(got)) if got else None
    out['bound_moves_per_s'] = 1e3 / rtt['median_ms']
    out['of_bound'] = out['moves_per_s'] / out['bound_moves_per_s'] if ok else None
    return out


SEGMENT_LABELS = {
    'hop1': 'hop 1: grid_planner publishes `move` -> maze_sim callback starts',
    'maze_sim': 'maze_sim: move callback start -> `move_result` published',
    'hop2': 'hop 2: maze_sim publishes `move_result` -> grid_planner callback starts',
    'grid_planner': 'grid_planner: `move_result` callback -> next `move` published',
    'subgoal_wait': 'arrivals: `move_result` -> next `move` via the executive\'s `grid_target`',
}


def trace_markdown(T: dict) -> str:
    if T.get('moves', 0) < 3 or 'segments' not in T:
        return f'Trace: too few moves traced ({T.get("moves", 0)}); run: {T.get("run")}.'
    rows = []
    total = T['ms_per_move']
    for key, label in SEGMENT_LABELS.items():
        s = T['segments'][key]
        rows.append([label, s['n'], fmt(s['median_ms'], '.3f'), fmt(s['mean_ms'], '.3f'),
                     f'{s["per_move_ms"]:.3f}', f'{s["per_move_ms"] / total * 100:.0f} %'])
    t1 = md_table(['segment of the critical path', 'count', 'median ms', 'mean ms', 'ms per move',
                   'share'], rows)
    rows = []
    for node in ('grid_planner', 'maze_sim', 'executive', 'object_planner', 'launcher'):
        rec = T['nodes'].get(node)
        if not rec:
            continue
        cbs = ', '.join(f'{k} {v:.2f}' for k, v in sorted(rec['callbacks'].items()))
        busy = sum(rec['busy_ms'].values())
        pubs = ', '.join(f'{k} {v:.2f}' for k, v in sorted(rec['publishes'].items()))
        pub_ms = sum(rec['publish_ms'].values())
        rows.append([node, cbs or '-', f'{busy:.3f}', pubs or '-', f'{pub_ms:.3f}'])
    t2 = md_table(['process', 'callbacks per move', 'ms in callbacks per move', 'publishes per move',
                   'ms in publish per move'], rows)
    run = T.get('run') or {}
    if not run.get('ok', True):
        t2 += (f'\n\n**This traced run did not complete** ({run.get("reason")}, launcher rc '
               f'{run.get("rc")}); the table covers the {T["moves"]} moves it made.')
    seg = T['segments']
    hops = seg['hop1']['per_move_ms'] + seg['hop2']['per_move_ms']
    work = seg['maze_sim']['per_move_ms'] + seg['grid_planner']['per_move_ms']
    arr = seg['subgoal_wait']['per_move_ms']
    words = (f'Where the time of a move goes: **{hops / total * 100:.0f} %** in the two DDS hops of '
             f'the move round trip ({hops:.2f} ms per move, against {total:.2f} ms in all), '
             f'**{arr / total * 100:.0f} %** in the arrivals at objects ({T["subgoal_waits"]} of '
             f'{T["moves"]} moves wait for the next `grid_target`, '
             f'{fmt(seg["subgoal_wait"]["median_ms"], ".1f")} ms each: the executive sees the '
             'arrival on `move_result` and sends the target at once, as it asked object_planner '
             'for that subgoal a leg ahead), and '
             f'**{work / total * 100:.0f} %** in the two nodes\' own work on the path. A hop costs more '
             'than half the bare round trip because every move also fans out off the critical '
             'path (move_result to the executive, pose and touch from maze_sim), and those '
             'wake-ups and publishes compete for the same two cores.')
    return (f'Traced run ({T["moves"]} moves, {total:.2f} ms per move with tracing on):\n\n' + t1
            + '\n\n' + t2 + '\n\n' + words)


def profile_markdown(P: dict) -> str:
    if 'skipped' in P:
        return f'py-spy profile skipped: {P["skipped"]}.'
    cats = [c for c, _ in PROFILE_CATEGORIES] + ['other (Python, numpy, json)']
    nodes = [n for n in ('grid_planner', 'maze_sim', 'executive', 'object_planner') if n in P['nodes']]
    rows = []
    for cat in cats:
        row = [cat]
        for n in nodes:
            tot = sum(P['nodes'][n].values()) or 1
            row.append(f'{P["nodes"][n].get(cat, 0) / tot * 100:.1f} %')
        rows.append(row)
    rows.append(['samples while spinning'] + [str(sum(P['nodes'][n].values())) for n in nodes])
    run = P.get('run', {})
    if not run.get('ok'):
        return (f'py-spy profile: the profiled run did not complete ({run.get("reason")}, launcher rc '
                f'{run.get("rc")}); no table.')
    return (f'py-spy (`py-spy record --subprocesses --idle --nonblocking --rate {P["rate"]}`) over one '
            f'run of {run.get("moves", "?")} moves ({fmt(run.get("moves_per_s"), ".0f")} moves/s under the '
            'profiler); share of each process\'s wall time after start-up:\n\n'
            + md_table(['where'] + nodes, rows))


def ros_markdown(R: dict) -> str:
    if 'skipped' in R:
        return f'Skipped: {R["skipped"]}.'
    rtt = R['rtt']
    rows = []
    longs = R.get('long', []) + R.get('long_single', []) + R.get('long_view', [])
    for run, ip in zip(R['runs'] + longs, R['inproc'] + [None] * len(longs)):
        setup = f'{run.get("executor", "single")} / {run.get("view", "plain")}'
        if not run.get('ok'):
            rows.append([run['maze_seed'], setup, run.get('goals', ''), 'FAILED',
                         run.get('reason', f'rc {run.get("rc")}'), '', '', '', '', ''])
            continue
        rows.append([run['maze_seed'], setup, run['goals'], run['moves'], f'{run["run_s"]:.3f}',
                     f'{run["moves_per_s"]:.0f}', f'{run["ms_per_move"]:.2f}',
                     f'{run["ms_per_move"] / rtt["median_ms"]:.1f}',
                     f'{ip["moves"] / ip["s"]:.0f}' if ip else '',
                     f'{run["startup_s"]:.1f} / {run["wall_s"]:.1f}'])
    t = md_table(['maze seed', 'executor / view', 'goals', 'moves', 'run s (first status -> complete)',
                  'moves/s (4 processes)',
                  'ms per move', 'DDS round trips per move', 'moves/s in-process',
                  'first status / launcher wall s'], rows)
    each = '; '.join(f'`{ex}` executor: median {r["median_ms"]:.3f} ms, p95 {r["p95_ms"]:.3f} ms, '
                     f'min {r["min_ms"]:.3f} ms' for ex, r in R.get('rtts', {'single': rtt}).items())
    head = (f'DDS round trip (rclpy, std_msgs/String of {R["sizes"]["move_result"]} bytes = one '
            f'`move_result`, reliable, two processes, localhost, {rtt["n"]} pings; both ends spin '
            f'the same executor): {each}. A move needs one such round trip (`move` out, '
            '`move_result` back), so the bound is the faster median, '
            f'**{R["bound_moves_per_s"]:.0f} moves/s**. The long runs (24 goals, nodes on the '
            'default `events` executor, launcher listening to status only) make '
            f'**{fmt(R.get("moves_per_s"), ".0f")} moves/s** (median), '
            f'**{fmt((R.get("of_bound") or 0) * 100, ".0f")} %** of the bound; the same runs with '
            f'`-p executor:=single` make {fmt(R.get("long_single_moves_per_s"), ".0f")} moves/s, and with '
            f'the launcher\'s plain view drawing the path {fmt(R.get("long_view_moves_per_s"), ".0f")} '
            'moves/s.\n\n')
    parts = [head + t]
    sp = R.get('step_path')
    if sp and 'skipped' not in sp:
        parts.append(f'Python work of one move without DDS (real node objects in one process, '
                     f'{sp["n"]} moves): grid_planner step + `move` publish {sp["grid_step_us"]:.0f} µs, '
                     f'maze_sim `on_move` (move, touch, 3 publishes) {sp["maze_sim_us"]:.0f} µs, '
                     f'grid_planner `on_result` {sp["grid_result_us"]:.0f} µs: **{sp["total_us"]:.0f} µs** '
                     'per move in all.')
    if R.get('trace'):
        parts.append(trace_markdown(R['trace']))
    if R.get('profile'):
        parts.append(profile_markdown(R['profile']))
    return '\n\n'.join(parts)


# ======================================================================================
# report
# ======================================================================================

def environment() -> dict:
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {'python': platform.python_version(), 'numpy': np.__version__, 'platform': platform.platform(),
            'cpus': os.cpu_count(), 'load': load,
            'blas_threads': {k: os.environ[k] for k in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS',
                                                        'MKL_NUM_THREADS') if k in os.environ}}


def summary_markdown(results: dict) -> str:
    rows = []
    q = results.get('quality', {}).get('ours')
    if q:
        rows.append(['success (`ours`)', '100 %', f'{q["success"] / q["n"] * 100:.2f} %',
                     mark(q['success'] == q['n'])])
        rows.append(['moves / BFS-optimal, mean', '<= 1.05', fmt(q['ratio']['mean'], '.4f'),
                     mark(q['ratio']['mean'] is not None and q['ratio']['mean'] <= TARGETS['ratio_mean'])])
        rows.append(['moves / BFS-optimal, max', '<= 1.25', fmt(q['ratio']['max'], '.3f'),
                     mark(q['ratio']['max'] is not None and q['ratio']['max'] <= TARGETS['ratio_max'])])
    L = results.get('latency')
    if L:
        rows.append(['grid-CML step', '<= 20 µs', f'{L["grid_step"]:.1f} µs',
                     mark(L['grid_step'] <= TARGETS['grid_step_us'])])
    R = results.get('ros')
    if R and 'skipped' not in R:
        mps = R.get('moves_per_s')
        rows.append(['moves/s through the ROS graph (4 processes, median of the long runs)', '>= 500',
                     fmt(mps, '.0f'), mark(mps is not None and mps >= TARGETS['ros_moves_per_s'])])
        ob = R.get('of_bound')
        rows.append(['... as a share of the DDS-latency bound (1 / round trip)', '>= 50 %',
                     f'{ob * 100:.0f} % of {R["bound_moves_per_s"]:.0f}/s' if ob else 'n/a',
                     mark(ob is not None and ob >= TARGETS['ros_of_bound'])])
    B = results.get('batch')
    if B:
        rows.append([f'1000 episodes (measured {B["n"]})', '<= 5 s', f'{B["wall_1000_s"]:.2f} s',
                     mark(B['wall_1000_s'] <= TARGETS['batch_1000_s'])])
    return md_table(['target', 'wanted', 'measured', 'met'], rows) if rows else ''


def render_markdown(results: dict, args, command: str) -> str:
    env = results['environment']
    out = ['# Benchmarks', '',
           'Generated by `cml_maze_ros/bench.py` (issue 4). Reproduce with:', '',
           '```', command, '```', '',
           f'Machine: {env["platform"]}, {env["cpus"]} CPUs, Python {env["python"]}, numpy {env["numpy"]}'
           + (f', load average at start {env["load"][0]:.2f}' if env['load'] else '')
           + (f', {env["blas_threads"]}' if env['blas_threads'] else ', BLAS threads: library default')
           + f'. Total bench time {results["seconds"]:.0f} s.', '',
           'Absolute times are wall-clock on that machine (shared, so they move by ±30 % between '
           'runs); each one is set against a baseline measured in the same process, and the ratios '
           'are what carries over.', '']
    s = summary_markdown(results)
    if s:
        out += ['## Targets', '', s, '']
    if 'quality' in results:
        n = results['quality_n']
        out += ['## 1. Quality', '',
                f'{n} random paper-class mazes (`generate_paper_maze(seed)`, seeds 0..{n - 1}), policy '
                'h → k → t → h (`Agent(maze, AgentConfig(encoding=...)).run("k t h")`), d = 1000. '
                '"Moves/BFS" is over successful episodes; "object legs shortest" is the fraction of goal '
                'legs (h→k, k→t, t→h) whose object route has the Dijkstra length on the object graph '
                'weighted by `Maze.room_distance`; "grid legs = BFS" is the fraction of object-to-object '
                'legs walked in exactly the BFS distance.', '',
                quality_markdown(results['quality'], n), '']
    if 'latency' in results:
        out += ['## 2. Planning latency', '', latency_markdown(results['latency'], 1000), '',
                'A CML step is a local decision (one move / one subgoal) and costs a few µs; a '
                'networkx search computes the whole path. An episode needs ~50 grid steps and ~8 '
                'object steps, so the in-process run per move is what compares with a planner that '
                'is re-run per move, and the whole episode with one that plans once.', '']
    if 'ros' in results:
        out += ['## 3. The ROS graph', '', ros_markdown(results['ros']), '']
    if 'scale' in results:
        sc = results['scale']
        out += ['## 4. Scale', '', scale_markdown(sc.get('grid'), sc.get('objects'), sc.get('d'),
                                                  sc.get('curve'), sc.get('train')), '']
        if sc.get('curve_png'):
            out += [f'![cost per step vs d·e]({sc["curve_png"]})', '']
        out += [SCALE_NOTES, '']
    if 'batch' in results:
        out += ['## 5. Batch throughput', '', batch_markdown(results['batch']), '']
    figs = sorted((REPO_ROOT / 'docs' / 'figures').glob('*.png'))
    if figs:
        out += ['## Figures', '', 'Made by `cml-maze figures` (`python -m cml_maze_ros.figures`, '
                'from the core library; `step_cost.png` by this bench):', '']
        out += [f'* [`{f.name}`](figures/{f.name})' for f in figs] + ['']
    out += ['## Performance work', '', PERF_NOTES, '']
    if results.get('perf_notes'):
        out += [results['perf_notes'], '']
    return '\n'.join(out).rstrip() + '\n'


PERF_NOTES = """Changes made for the targets (commit dc9c5ff), with before/after as measured once while
making them (not re-measured by this bench: the "before" code is gone):

* **In-process Python per move on the ROS step path** (`inprocess_step_path`: grid_planner step +
  `move` publish, maze_sim `on_move`, grid_planner `on_result`, real node objects, no DDS):
  ~300 µs -> ~140 µs. Causes found with a profiler: `np.isin` in the touch check of every `touch`
  and `move_result` message (~50 µs each -> ~2 µs), and a `grid_state` message (d floats, converted
  and published) that nobody subscribes to (now only sent while someone listens).
* **Fewer wake-ups per move**: the executive drops its `pose` subscription once the start cell is
  known (its handler was a no-op for every later pose); grid_planner's timer runs at 100 ms instead
  of 10 ms when moves are driven by `move_result`. (Serving `move_result` before `pose`/`touch` in
  grid_planner was tried and reverted: grid_planner re-synchronises its cell to any pose that
  arrives while no move is pending, so a pose of the previous move served after the next
  `move_result` - robot waiting at a subgoal - set the cell and p_t one move back, and about one
  long run in three dithered. The old order makes that race rare, not impossible: `pose` carries
  no sequence number, so on_pose cannot tell a stale pose from a teleport.)
* **Arrivals**: the executive sends `object_query` (and `grid_target`) before its status lines, and
  object_planner publishes `subgoal` before `edge_action`.
* **Graph-level effect: within the noise.** Five alternating runs of the 24-goal policy on this
  2-core machine shared with other jobs: before 336/398/342/355/340 moves/s (median 342), after
  254/398/319/368/462 (median 368). The Python work is a few per cent of a move (see the trace and
  the py-spy table); the time is in DDS hops and the per-arrival round trip.
* **What would reach the target** (outside the files of this change): (1) maze_sim publishes
  `pose` and `touch` after every move (two extra publishes on its side, two extra wake-ups of
  grid_planner) although `move_result` carries both: publishing them only on world edits and at
  start, or at a lower rate, takes them off the hop; (2) pipelining the object level: the executive
  can send the next `object_query` (o*, ô_{t+1}) as soon as it accepts a subgoal, so the answer is
  there when the robot arrives, removing the arrival round trip (~25-30 % of the time per move in
  the traced run); (3) an executor with less per-callback Python than rclpy's SingleThreadedExecutor
  (which rebuilds its wait set in Python on every spin)."""


SCALE_NOTES = """Notes on the scale runs:

* **Object names.** `Maze` takes single lowercase letters as object names, so with ASCII a maze
  holds at most 26 objects (h, k, t and 23 doors). The check is `str.islower()/isalpha()`, which
  Greek and Cyrillic lowercase letters pass as well, and `object_symbol` seeds on `ord(letter)`:
  the 32- and 64-object rows use those letters with the unchanged core. To go further (or to
  keep names ASCII) `Maze` would need multi-character names: the text format would need a legend
  (for example `; object d12 at 3,4` comment lines) instead of one character per object,
  `object_symbol` would seed on a hash of the name instead of `ord`, and the CLI and ROS
  messages that spell objects as single characters would take names.
* **Map capacity.** One sign-bundle of n terms recovers each at δ ≈ sqrt(2/(π n)): ~0.28 for 8,
  ~0.14 for 32 and ~0.10 for 64 objects, against θ = 0.1 and noise ~1/sqrt(d). In one bundle
  (the paper's map, still used in paper mode) map misses start near 26 objects at d = 1000 and
  near 64 at any d. `ours` splits the objects over k = ceil(n / map_capacity(d, θ)) bundles
  (capacity 12 at d = 1000, θ = 0.1; 32 at d = 10000; the "map bundles" column), each queried
  over its own entries, which keeps every row above at full viability. The per-position query
  of an empty cell still matches some object in about 2-3 % of cells with 32 objects at
  d = 1000 (max of n noise similarities above θ); runs only read it at the start cell.
* **Grid size.** Eq. 20's utilities carry crosstalk Δrow · a_s·a_e (~√d per row of
  distance); on 50x50 and 100x100 grids at d = 1000 it exceeded |a|² and sent the robot the
  wrong way out of a door, so `ours` bounds it at |a|²/2 (`GridCML.bounded_utilities`): the
  10x20 paths are unchanged, and the big grids stop dithering.
* **Grid CML training.** `train_grid_states` builds a dense (E x n) scatter matrix and needs more
  epochs on bigger grids, so the 50x50 and 100x100 rows use the computed lattice
  (`GridCML(trained=False)`, the fixed point of the same delta rule). A sparse scatter
  (`np.add.at`) would remove the memory wall; the epoch count still grows with the grid.
* **Memory.** P is d x cells float64: 100x100 at d=10000 is 763 MiB. `ours` keys are int8
  (cells x d); `paper` keys are a float64 copy of P."""


# ======================================================================================
# main
# ======================================================================================

QUICK = dict(quality_n=100, latency_seeds=(0,), latency_number=100, latency_repeat=3, episode_reps=5,
             grid_sizes=((10, 20), (50, 50)), grid_mazes=(10, 4), grid_extra=(),
             object_scales=OBJECT_SCALES[:3], object_mazes=6, object_extra=(),
             ds=(256, 1000, 4000), d_mazes=10, curve_ds=(256, 1000, 4000), scale_number=60,
             scale_repeat=3, batch_n=200, train_sizes=((10, 20),), ros_seeds=(0,), rtt_n=50, ros_long=1, ros_trace=False,
             ros_profile=False)
FULL = dict(quality_n=2000, latency_seeds=(0, 1, 2, 3, 4), latency_number=300, latency_repeat=7,
            episode_reps=20, grid_sizes=((10, 20), (50, 50), (100, 100)), grid_mazes=(200, 100, 30),
            grid_extra=((100, 100, 10000, 10),), object_scales=OBJECT_SCALES, object_mazes=100,
            object_extra=((26, 10000, 0.1), (32, 10000, 0.1), (64, 10000, 0.1), (64, 10000, 0.05)), ds=(256, 1000, 4000, 10000), d_mazes=200,
            curve_ds=(256, 512, 1000, 2000, 4000, 10000), scale_number=200, scale_repeat=5,
            batch_n=1000, train_sizes=((10, 20), (15, 30), (20, 40)), ros_seeds=(0, 1, 2), rtt_n=300, ros_long=3, ros_trace=True,
            ros_profile=True)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='cml-maze bench', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--quick', action='store_true',
                   help='small sizes (CI smoke, < 60 s); prints the report, writes no file unless --out')
    p.add_argument('--sections', default=','.join(SECTIONS),
                   help=f'comma-separated subset of {",".join(SECTIONS)} (default: all; '
                        '--quick leaves out ros unless named)')
    p.add_argument('--out', help=f'markdown report to write (full run default: {DEFAULT_OUT.relative_to(REPO_ROOT)})')
    p.add_argument('--no-write', action='store_true', help='print only, write no report')
    p.add_argument('--json', metavar='FILE', help='also write the raw results as JSON')
    p.add_argument('--mazes', type=int, help='number of mazes for the quality section')
    p.add_argument('--figure', default=None,
                   help='cost-per-step figure (full run default: docs/figures/step_cost.png)')
    return p


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items() if k != 'agent'}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    cfg = QUICK if args.quick else FULL
    sections = [s.strip() for s in args.sections.split(',') if s.strip()]
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        print(f'cml-maze bench: unknown section(s) {bad}; choose from {SECTIONS}', file=sys.stderr)
        return 2
    if args.quick and args.sections == ','.join(SECTIONS):
        sections = [s for s in sections if s != 'ros']
    command = 'cml-maze bench' + (' --quick' if args.quick else '') + \
        ('' if args.sections == ','.join(SECTIONS) else f' --sections {args.sections}') + \
        (f' --mazes {args.mazes}' if args.mazes else '')
    results = {'environment': environment()}
    t_all = time.perf_counter()
    shared_grid(10, 20, 1000, 0)
    if 'quality' in sections:
        n = args.mazes or cfg['quality_n']
        log(f'[bench] quality: {n} mazes x {len(ENCODINGS)} encodings')
        results['quality'] = quality(n)
        results['quality_n'] = n
        print('\n## Quality\n\n' + quality_markdown(results['quality'], n), flush=True)
    if 'latency' in sections:
        log('[bench] latency')
        results['latency'] = latency(1000, cfg['latency_seeds'], cfg['latency_number'], cfg['latency_repeat'],
                                     cfg['episode_reps'])
        print('\n## Latency\n\n' + latency_markdown(results['latency'], 1000), flush=True)
    if 'ros' in sections:
        log('[bench] ros graph')
        try:
            results['ros'] = ros_graph(cfg['ros_seeds'], cfg['rtt_n'], cfg['ros_long'],
                                         cfg['ros_trace'], cfg['ros_profile'])
        except Exception as err:       # a broken graph must not lose the other sections
            results['ros'] = {'skipped': f'error: {err!r}'}
        print('\n## ROS graph\n\n' + ros_markdown(results['ros']), flush=True)
    if 'scale' in sections:
        log('[bench] scale')
        sc = {}
        sc['grid'] = scale_grid(cfg['grid_sizes'], 1000, cfg['grid_mazes'], cfg['scale_number'],
                                cfg['scale_repeat'], cfg['grid_extra'])
        sc['objects'] = scale_objects(cfg['object_scales'], 1000, cfg['object_mazes'], cfg['scale_number'] // 2,
                                      cfg['scale_repeat'], cfg['object_extra'])
        sc['d'] = scale_d(cfg['ds'], cfg['d_mazes'], cfg['scale_number'], cfg['scale_repeat'])
        sc['curve'] = step_cost_curve(cfg['curve_ds'], cfg['scale_number'], cfg['scale_repeat'])
        sc['train'] = grid_training_cost(cfg['train_sizes'])
        fig = args.figure or (None if args.quick else str(REPO_ROOT / 'docs' / 'figures' / 'step_cost.png'))
        if fig:
            plot_step_cost(sc['curve'], fig)
            try:
                sc['curve_png'] = os.path.relpath(fig, (Path(args.out).parent if args.out else DEFAULT_OUT.parent))
            except ValueError:
                sc['curve_png'] = fig
        results['scale'] = sc
        print('\n## Scale\n\n' + scale_markdown(sc['grid'], sc['objects'], sc['d'], sc['curve'], sc['train']),
              flush=True)
    if 'batch' in sections:
        log(f'[bench] batch: {cfg["batch_n"]} episodes')
        results['batch'] = batch(cfg['batch_n'])
        print('\n## Batch\n\n' + batch_markdown(results['batch']), flush=True)
    results['seconds'] = time.perf_counter() - t_all
    notes = REPO_ROOT / 'bench' / 'PERF.md'
    if notes.exists():
        results['perf_notes'] = notes.read_text(encoding='utf-8').strip()
    print('\n' + summary_markdown(results), flush=True)
    log(f'[bench] done in {results["seconds"]:.1f} s')
    out = args.out or (None if args.quick else str(DEFAULT_OUT))
    if out and not args.no_write:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(render_markdown(results, args, command), encoding='utf-8')
        log(f'[bench] wrote {out}')
    if args.json:
        Path(args.json).write_text(json.dumps(_jsonable(results), indent=1), encoding='utf-8')
        log(f'[bench] wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
