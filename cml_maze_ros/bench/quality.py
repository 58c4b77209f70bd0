"""Section quality: success, moves / BFS-optimal moves, object routes vs Dijkstra on the
object graph, grid legs vs BFS legs, per position encoding, on paper-class mazes."""
from __future__ import annotations

import time
from collections import Counter

import numpy as np

from ..core.hierarchy import Agent, AgentConfig
from ..core.mapping import ENCODINGS
from ..core.world import Maze, generate_paper_maze
from .common import fmt, goal_segments, md_table, object_graph, progress, split_legs, stats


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
