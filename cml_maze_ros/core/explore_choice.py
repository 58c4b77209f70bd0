"""Which frontier an exploring agent goes to next while its goal has not been seen, and
when it bets on a way through unknown cells.

The goal (and every goal after it) stands on a free cell the robot has not observed yet,
any such cell alike. A frontier is ranked by the moves to it over sensed cells less what
its view would reveal: ``gain_map`` counts, for every cell, the cells not yet observed
(and not known to be walls) that the view (core/belief.view_rays: radius, Euclidean,
line of sight through cells not known to be walls, unknown ones counted clear) would take
in from there, each worth ``gain_weight`` moves.

That weight is chosen online from what the robot has seen, not per kind of maze:
``openness`` is the share of sensed cells with three or four free neighbours (a corridor
or dead end has two or fewer). In open space (rooms, fields, caves) views overlap and a
frontier left for one that shows more is often seen later from elsewhere: there the
weight is GAIN_WEIGHT, the nearest frontiers first and among those about as near the one
that looks into the most unobserved space. In corridors (labyrinths, braids) a frontier
left behind must be walked back to: there the weight is nothing, the nearest frontier,
the classic baseline's choice. ``optimism_pays`` says whether a way to a seen goal
through unknown cells is worth trying: where the known maze is open or has a loop
(``loops``, the holes of the known free cells); a known tree of corridors, as in a
labyrinth, says an unknown passage most likely ends in a dead end.

Measured in docs/unknown_maze.md (`cml-maze bench --sections explore`). The fixed weight
0.05 before it measured, on 1080 development mazes (seeds 1000 on, six kinds, 10x20 and
21x41), 2.106 ± 0.036 x the optimum against 2.253 ± 0.036 for the nearest frontier, but
lost to the baseline in labyrinths (1.09-1.14x on seeds 7000-7019), where the openness
weight walks the baseline's cells exactly.
"""
from __future__ import annotations

import numpy as np

from .belief import FREE, WALL, view_rays
from .paths import flat_components, pad

GAIN_WEIGHT = 0.05      # moves one newly observed cell is worth, in open space
OPEN_LO, OPEN_HI = 0.2, 0.5     # openness below which the view counts nothing, above which fully
PRIOR_CELLS = 20        # corridor cells assumed before any is sensed


def gain_map(belief, radius: int) -> np.ndarray:
    """For every cell (rows x cols): how many cells not yet observed, and not known to be
    walls, the view of ``radius`` from there would take in."""
    rows, cols, r = belief.rows, belief.cols, max(int(radius), 0)
    clear = np.zeros((rows + 2 * r, cols + 2 * r), dtype=bool)
    clear[r:r + rows, r:r + cols] = belief.known != WALL
    todo = np.zeros_like(clear)
    todo[r:r + rows, r:r + cols] = (belief.known != WALL) & ~belief.observed
    gain = np.zeros((rows, cols), dtype=np.int32)

    def at(mask, dr, dc):
        return mask[r + dr:r + dr + rows, r + dc:r + dc + cols]

    for dr, dc, between in view_rays(r):
        seen = at(todo, dr, dc).copy()
        for br, bc in between:
            seen &= at(clear, br, bc)
        gain += seen
    return gain


def _free_neighbours(free: np.ndarray) -> np.ndarray:
    pad = np.zeros((free.shape[0] + 2, free.shape[1] + 2), dtype=np.int8)
    pad[1:-1, 1:-1] = free
    return pad[:-2, 1:-1] + pad[2:, 1:-1] + pad[1:-1, :-2] + pad[1:-1, 2:]


def openness(belief) -> float:
    """How open the maze seen so far is: the share of sensed cells (known free, every
    neighbour known) with three or four free neighbours, counting PRIOR_CELLS corridor
    cells besides. A corridor or a dead end has at most two free neighbours, a room or a
    field mostly more; the prior keeps the first junction or two of a labyrinth from
    reading as open space, where a view of open space soon outweighs it."""
    free = belief.known == FREE
    sensed = belief.sensed_mask()
    return float((sensed & (_free_neighbours(free) >= 3)).sum()) / (int(sensed.sum()) + PRIOR_CELLS)


def gain_weight(belief) -> float:
    """The weight of a newly observed cell for this belief: GAIN_WEIGHT where the known
    maze is open (openness >= OPEN_HI), nothing where it is corridors (<= OPEN_LO), linear
    between. In corridors the nearest frontier is the end of the corridor one is in, and a
    frontier left for one that shows more must be walked back to; in the open, views
    overlap and a frontier left behind is often seen from elsewhere."""
    share = (openness(belief) - OPEN_LO) / (OPEN_HI - OPEN_LO)
    return GAIN_WEIGHT * min(1.0, max(0.0, share))


def loops(belief) -> int:
    """Loops of the known free cells around something not free (a wall or unknown cells):
    bounded faces of the grid graph of known free cells (edges - vertices + components,
    Euler) less its 2x2 blocks of free cells. Zero while what is known is a tree of
    corridors, as in a labyrinth."""
    free = belief.known == FREE
    edges = int((free[1:, :] & free[:-1, :]).sum() + (free[:, 1:] & free[:, :-1]).sum())
    blocks = int((free[1:, 1:] & free[:-1, 1:] & free[1:, :-1] & free[:-1, :-1]).sum())
    return edges - int(free.sum()) + _components(free) - blocks


def optimism_pays(belief) -> bool:
    """Whether a way through unknown cells is worth betting on: the known maze has a loop,
    or is open (openness above OPEN_LO). A tree of corridors (no loop in what is known, as
    in a labyrinth) says an unknown passage most likely ends in a dead end."""
    return openness(belief) > OPEN_LO or loops(belief) > 0


def _components(free: np.ndarray) -> int:
    _, sizes = flat_components(pad(free, False), free.shape[1] + 2)
    return len(sizes)


def rank(moves: int, gain: int, weight: float | None = None) -> tuple:
    """The rank of a frontier ``moves`` away whose view takes in ``gain`` new cells, each
    worth ``weight`` moves (None: GAIN_WEIGHT); lowest first, the nearer one among equals."""
    return (moves - (GAIN_WEIGHT if weight is None else weight) * gain, moves)

