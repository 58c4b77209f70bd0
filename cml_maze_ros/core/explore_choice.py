"""Which frontier an exploring agent goes to next while its goal has not been seen.

The goal (and every goal after it) stands on a free cell the robot has not observed yet,
any such cell alike. A frontier is ranked by the moves to it over sensed cells less what
its view would reveal: ``gain_map`` counts, for every cell, the cells not yet observed
(and not known to be walls) that the view (core/belief.view_rays: radius, Euclidean,
line of sight through cells not known to be walls, unknown ones counted clear) would take
in from there. GAIN_WEIGHT is small: the nearest frontiers come first, and among those
about as near the one that looks into the most unobserved space.

Measured on 1080 development mazes ("k t h", view radius 3, 120 per kind at 10×20 and 60
at 21×41, seeds 1000 on): moves ÷ full-knowledge optimum 2.106 ± 0.036 against 2.253 ±
0.036 for the nearest frontier (paired difference -0.147 ± 0.037;
scripts/explore_choice_measure.py), nearly all of it at 21×41 (open fields and paper
mazes the most). Variants not kept measured no better: a weight of 0.15 the same, and a
tour over frontier regions weighted by their gain (nearest-neighbour, then 2-opt) less
(-0.099 ± 0.043, at three times the compute).
"""
from __future__ import annotations

import numpy as np

from .belief import WALL, view_rays

GAIN_WEIGHT = 0.05      # moves one newly observed cell is worth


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


def rank(moves: int, gain: int) -> tuple:
    """The rank of a frontier ``moves`` away whose view takes in ``gain`` new cells (lowest
    first; the nearer one among equals)."""
    return (moves - GAIN_WEIGHT * gain, moves)

