"""What knowing the walls is worth: the explore bench's mazes searched by a robot that is
given every wall in advance and not where the objects are.

    .venv/bin/python scripts/explore_bound_measure.py [--weights 0.05,0.5] [--jobs 2]

The mazes, policy and sensors of the explore bench (bench/explore.py: kinds x sizes, maze
seeds 5000 on, 30 per kind and size, "k t h" from home, view radius 3). The searcher's
belief starts with every wall and free cell known; only what stands on a cell is learned,
by the same view. While its goal has not been seen it walks a shortest path over the free
cells to the cell ranked best by the frontier ranking of core/explore_choice (moves less
``weight`` per cell its view would newly observe, that view now exact), choosing again when
that cell has nothing left to show; once the goal is seen it walks there. Prints the
12-row mean of moves / full-knowledge optimum for each weight, beside the exploring agent's
2.207 in docs/explore.md: the part of the gap to the optimum that is the search for the
objects, which no exploring strategy can remove.
"""
import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from cml_maze_ros.bench.explore import (EXPLORE_MAZES, EXPLORE_SEED0, EXPLORE_SIZES,  # noqa: E402
                                        POLICY, VIEW_RADIUS)
from cml_maze_ros.bench.common import rows_mean_se  # noqa: E402
from cml_maze_ros.core.belief import FREE, WALL, Belief, Grid, Sensors  # noqa: E402
from cml_maze_ros.core.explore import optimal_moves, policy_goals  # noqa: E402
from cml_maze_ros.core.explore_choice import gain_map  # noqa: E402
from cml_maze_ros.core.kinds import KINDS, generate_maze  # noqa: E402


def _to_see(belief, free, radius) -> np.ndarray:
    """For every free cell: the cells not yet observed that standing there shows."""
    return np.where(free, gain_map(belief, radius) + (free & ~belief.observed), 0)


def walls_known_search(maze, radius: int, weight: float) -> float:
    """Moves / optimum of the bench's policy for the searcher that knows the walls."""
    sensors, free = Sensors(maze, radius), ~np.asarray(maze.walls, dtype=bool)
    belief, grid = Belief(*maze.shape), Grid(free)
    belief.known[:] = np.where(free, FREE, WALL)
    pos, moves = tuple(maze.objects['h']), 0
    belief.update(sensors.sense(pos))
    goals = policy_goals(POLICY, maze)
    for goal in goals:
        while goal not in belief.objects:
            show, dist = _to_see(belief, free, radius), grid.distances(pos)
            ranked = [(grid.reach(dist, c) - weight * show[c], grid.reach(dist, c), c)
                      for c in map(tuple, np.argwhere(show > 0).tolist())]
            _, _, target = min(r for r in ranked if r[1] >= 0)
            for cell in grid.path(pos, target)[1:]:
                pos, moves = tuple(cell), moves + 1
                belief.update(sensors.sense(pos))
                if goal in belief.objects or not _to_see(belief, free, radius)[target]:
                    break
        path = grid.path(pos, belief.objects[goal])
        for cell in path[1:]:
            belief.update(sensors.sense(tuple(cell)))
        pos, moves = tuple(belief.objects[goal]), moves + len(path) - 1
    return moves / optimal_moves(maze, maze.objects['h'], goals)


def _row(args):
    kind, (rows, cols), seeds, weight = args
    return np.array([walls_known_search(generate_maze(kind, rows, cols, s), VIEW_RADIUS, weight)
                     for s in seeds])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--weights', default='0.05,0.5')
    ap.add_argument('--jobs', type=int, default=2)
    args = ap.parse_args(argv)
    cells = [(kind, size, range(EXPLORE_SEED0, EXPLORE_SEED0 + n))
             for size, n in zip(EXPLORE_SIZES, EXPLORE_MAZES) for kind in KINDS]
    with ProcessPoolExecutor(args.jobs) as pool:
        for weight in (float(w) for w in args.weights.split(',')):
            rows = list(pool.map(_row, [c + (weight,) for c in cells]))
            mean, se = rows_mean_se(rows)
            per = ', '.join(f'{k} {s[0]}x{s[1]} {r.mean():.2f}' for (k, s, _), r in zip(cells, rows))
            print(f'weight {weight}: {mean:.3f} ± {se:.3f} ({per})', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
