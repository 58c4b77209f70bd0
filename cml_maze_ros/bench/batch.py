"""Section batch: full episodes in-process (maze generation + agent + run)."""
from __future__ import annotations

import time

from ..core.grid import shared_grid
from ..core.hierarchy import Agent, AgentConfig
from ..core.world import generate_paper_maze
from .common import TARGETS, mark, md_table, progress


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
