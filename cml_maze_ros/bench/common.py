"""Helpers shared by the bench sections: timing, statistics, markdown tables, progress bars,
and the networkx graphs of a maze that the baselines search."""
from __future__ import annotations

import statistics
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..core.hierarchy import Agent
from ..core.world import Maze
from ..workers import Workers

try:  # progress bars on long sweeps (tqdm is in requirements.txt)
    from tqdm import tqdm as _tqdm
except ImportError:  # pragma: no cover
    _tqdm = None

PACKAGE_DIR = Path(__file__).resolve().parents[1]          # cml_maze_ros/
REPO_ROOT = PACKAGE_DIR.parent
DEFAULT_OUT = REPO_ROOT / 'docs' / 'benchmarks.md'

# Targets the report checks and marks.
TARGETS = {'success': 1.0, 'ratio_mean': 1.05, 'ratio_max': 1.25, 'grid_step_us': 20.0,
           'batch_1000_s': 5.0, 'ros_moves_per_s': 500.0, 'ros_of_bound': 0.5,
           'kinds_success': 1.0, 'kinds_ratio_mean': 1.05, 'kinds_ratio_max': 1.3,
           'first_move_of_astar': 0.1, 'kinds_build_s': 2.0}


def progress(iterable, desc: str, total: int | None = None):
    """tqdm on a terminal (stderr), a plain iterable otherwise."""
    if _tqdm is None:
        return iterable
    return _tqdm(iterable, desc=desc, total=total, leave=False, disable=None, file=sys.stderr)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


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


def rows_mean_se(rows) -> tuple:
    """The mean over rows of each row's mean, and its standard error with the rows
    independent (sqrt of the summed variances of the row means, over the number of rows)."""
    return (float(np.mean([r.mean() for r in rows])),
            float(np.sqrt(sum(r.var(ddof=1) / len(r) for r in rows)) / len(rows)))


_SWEEPS = []          # the workers.Workers of ``cml-maze bench --cluster`` while it runs


@contextmanager
def sweeps_on(workers):
    """Every pool_map inside runs on ``workers`` (a workers.Workers: a Dask cluster)."""
    _SWEEPS.append(workers)
    try:
        yield workers
    finally:
        _SWEEPS.remove(workers)


def pool_map(fn, items, jobs: int = 1) -> list:
    """``[fn(x) for x in items]``, in this process when ``jobs`` <= 1, else spread over
    ``jobs`` worker processes, or on the cluster of sweeps_on (results in the order of
    ``items`` whichever runs them)."""
    if _SWEEPS and _SWEEPS[-1].client is not None:
        return _SWEEPS[-1].map(fn, items)
    return Workers(max(1, int(jobs))).map(fn, items)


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
