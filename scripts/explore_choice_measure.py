"""The frontier ranking against the nearest frontier, on a large sample of development mazes.

    .venv/bin/python scripts/explore_choice_measure.py [--jobs 2]

For each maze (kinds x sizes; seeds 1000-1119 at 10x20, 1000-1059 at 21x41, none of the
bench's 5000 on) it runs "k t h" at view radius 3 twice: with the ranking of
core/explore_choice (GAIN_WEIGHT as it is) and with the nearest frontier (weight 0), and
prints the 12-row mean of moves / full-knowledge optimum for each, with its standard error
(rows independent: sqrt(sum of row variances of the mean) / 12), and the paired difference.
"""
import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from cml_maze_ros.bench.common import rows_mean_se  # noqa: E402
from cml_maze_ros.core import explore_choice  # noqa: E402
from cml_maze_ros.core.explore import explore_policies  # noqa: E402
from cml_maze_ros.core.kinds import KINDS, generate_maze  # noqa: E402

SAMPLE = (((10, 20), range(1000, 1120)), ((21, 41), range(1000, 1060)))


def _row(args):
    """Moves / optimum of every maze of one (kind, size), at one gain weight."""
    kind, (rows, cols), seeds, weight = args
    explore_choice.GAIN_WEIGHT = weight
    out = []
    for seed in seeds:
        _, (res,) = explore_policies(generate_maze(kind, rows, cols, seed), ['k t h'], 3)
        assert res.success, (kind, rows, cols, seed, res.reason)
        out.append(res.moves / res.optimal_moves)
    return np.array(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--jobs', type=int, default=2)
    args = ap.parse_args(argv)
    cells = [(kind, size, seeds) for size, seeds in SAMPLE for kind in KINDS]
    weight = explore_choice.GAIN_WEIGHT
    with ProcessPoolExecutor(args.jobs) as pool:
        ranked = list(pool.map(_row, [c + (weight,) for c in cells]))
        nearest = list(pool.map(_row, [c + (0.0,) for c in cells]))
    for name, rows in ((f'ranked (gain weight {weight})', ranked), ('nearest frontier', nearest)):
        mean, se = rows_mean_se(rows)
        print(f'{name}: {mean:.3f} ± {se:.3f} over {sum(len(r) for r in rows)} mazes')
    diff, se = rows_mean_se([a - b for a, b in zip(ranked, nearest)])
    print(f'paired difference: {diff:+.3f} ± {se:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
