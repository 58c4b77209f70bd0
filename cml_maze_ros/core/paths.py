"""Shortest paths, in one place: breadth-first search, 0-1 search and Dijkstra.

Two kinds of graph:

* **Flat grids** (the mazes' fast path). A 2-D mask framed by one blocked cell on every
  side and flattened row-major to a list (:func:`pad`): cell (r, c) is index
  ``(r + 1) * width + c + 1`` with ``width = cols + 2``, and its four neighbours are
  ``+1, +width, -width, -1`` (E, S, N, W: the touch-sensor order of Eq. 15), never
  wrapping around a row. :func:`flat_bfs`, :func:`flat_dijkstra`, :func:`flat_components`
  and :func:`flat_descend` work on such lists; :func:`grid_distances` and
  :func:`grid_components` take and give numpy arrays.
* **Any graph** given by a neighbour function: :func:`bfs`, :func:`bfs_order`,
  :func:`zero_one_bfs`, :func:`dijkstra` and :func:`dijkstra_scan`.

Ties are part of the contract, since the robot's moves depend on them: every search
expands a node's neighbours in the order the neighbour function (on a flat grid: E, S,
N, W) gives them; BFS is first in, first out; Dijkstra pops ``(cost, node)`` tuples off a
binary heap, so equal costs go to the smaller node; a node's distance and parent change
only on a strict improvement, so the first route found among equal ones is kept.

numpy and the standard library only (no rclpy): the core and the worlds share it.
"""
from __future__ import annotations

import heapq
import math
from collections import deque

import numpy as np

# --- flat padded grids ------------------------------------------------------------------


def pad(grid: np.ndarray, frame=False) -> list:
    """``grid`` framed by one ``frame`` cell on every side, flattened row-major to a list
    (the dtype is kept: a bool mask gives bools, an int grid ints)."""
    rows, cols = grid.shape
    out = np.full((rows + 2, cols + 2), frame, dtype=grid.dtype)
    out[1:-1, 1:-1] = grid
    return out.ravel().tolist()


def unpad(flat: list, shape, dtype=None) -> np.ndarray:
    """The inverse of :func:`pad`: the ``shape`` grid inside a flat framed list."""
    rows, cols = shape
    return np.array(flat, dtype=dtype).reshape(rows + 2, cols + 2)[1:-1, 1:-1].copy()


def flat_index(cell, width: int) -> int:
    """Flat index of ``cell`` (row, col) in a padded grid ``width`` (= cols + 2) wide."""
    return (int(cell[0]) + 1) * width + int(cell[1]) + 1


def flat_cell(i: int, width: int):
    """(row, col) of flat index ``i``: the inverse of :func:`flat_index`."""
    return (i // width - 1, i % width - 1)


def flat_bfs(free: list, start, width: int, goal: int | None = None) -> list:
    """BFS distances (-1: unreached) over the True cells of a padded grid, from ``start``
    (a flat index, or several: each counts as reached even when it is not free), level by
    level; stops once the level that reaches ``goal`` is done (every cell nearer than the
    goal then has its distance, farther ones may be -1)."""
    starts = [start] if isinstance(start, int) else list(start)
    dist = [-1] * len(free)
    for s in starts:
        dist[s] = 0
    frontier, level = starts, 0
    while frontier and (goal is None or dist[goal] < 0):
        level += 1
        nxt = []
        for f in frontier:
            for j in (f + 1, f + width, f - width, f - 1):
                if free[j] and dist[j] < 0:
                    dist[j] = level
                    nxt.append(j)
        frontier = nxt
    return dist


def flat_components(free: list, width: int) -> tuple[list, list]:
    """4-connected components of the True cells of a padded grid: a label per flat cell
    (-1 off ``free``), numbered in row-major order of each component's first cell, and the
    size of each component."""
    label = [-1] * len(free)
    sizes = []
    for i, is_free in enumerate(free):
        if not is_free or label[i] >= 0:
            continue
        n = len(sizes)
        label[i], frontier, size = n, [i], 1
        while frontier:
            nxt = []
            for f in frontier:
                for j in (f + 1, f + width, f - width, f - 1):
                    if free[j] and label[j] < 0:
                        label[j] = n
                        nxt.append(j)
            size += len(nxt)
            frontier = nxt
        sizes.append(size)
    return label, sizes


def flat_dijkstra(free: list, start: int, width: int, cost: list) -> list:
    """Dijkstra from flat ``start`` over the True cells of a padded grid, entering flat
    cell i costing ``cost[i]``; distances are floats, -1.0 where unreached."""
    dist = [-1.0] * len(free)
    dist[start], heap = 0.0, [(0.0, start)]
    while heap:
        d, i = heapq.heappop(heap)
        if d > dist[i]:
            continue
        for j in (i + 1, i + width, i - width, i - 1):
            if free[j] and (dist[j] < 0 or d + cost[j] < dist[j]):
                dist[j] = d + cost[j]
                heapq.heappush(heap, (dist[j], j))
    return dist


def flat_descend(dist: list, start: int, width: int) -> list:
    """Flat indices of a shortest path from ``start`` down the distance field ``dist``
    (from :func:`flat_bfs` on the goal) to the goal, ``start`` first; among equal steps
    the first in E, S, N, W order (the grid CML's own tie order). ``dist[start]`` must be
    reached (>= 0)."""
    i, out = start, [start]
    offsets = (1, width, -width, -1)
    while dist[i] > 0:
        i = next(i + o for o in offsets if dist[i + o] == dist[i] - 1)
        out.append(i)
    return out


def grid_distances(free: np.ndarray, start, goal=None) -> np.ndarray:
    """BFS distances over the True cells of the 2-D mask ``free`` from ``start`` (a
    (row, col) inside the grid, reached even when it is not free), as an int array with
    -1 where unreached; with ``goal`` (row, col), stops once it is reached (see
    :func:`flat_bfs`)."""
    width = free.shape[1] + 2
    flat = pad(np.asarray(free, dtype=bool))
    dist = flat_bfs(flat, flat_index(start, width), width,
                    None if goal is None else flat_index(goal, width))
    return unpad(dist, free.shape, int)


def grid_components(free: np.ndarray) -> tuple[np.ndarray, list]:
    """4-connected components of the True cells of the 2-D mask ``free``: an int label
    per cell (-1 off ``free``), numbered in row-major order of each component's first
    cell, and the size of each component."""
    width = free.shape[1] + 2
    label, sizes = flat_components(pad(np.asarray(free, dtype=bool)), width)
    return unpad(label, free.shape, int), sizes


# --- any graph --------------------------------------------------------------------------


def bfs(sources, neighbours, goal=None) -> dict:
    """Hop counts {node: hops} from ``sources`` (an iterable of nodes) over the graph of
    ``neighbours(node)`` (an iterable of nodes), first in, first out; stops as soon as
    ``goal`` is reached."""
    dist = {}
    queue = deque()
    for s in sources:
        if s not in dist:
            dist[s] = 0
            queue.append(s)
    while queue and (goal is None or goal not in dist):
        u = queue.popleft()
        for v in neighbours(u):
            if v not in dist:
                dist[v] = dist[u] + 1
                queue.append(v)
    return dist


def bfs_order(sources, neighbours):
    """The nodes reached from ``sources`` in BFS order (a generator): each is yielded when
    it comes off the queue and its ``neighbours(node)`` are enqueued (the ones not reached
    yet, in their order) only when the generator resumes, so a caller may stop at the
    first node it wants."""
    seen = set()
    queue = deque()
    for s in sources:
        if s not in seen:
            seen.add(s)
            queue.append(s)
    while queue:
        u = queue.popleft()
        yield u
        for v in neighbours(u):
            if v not in seen:
                seen.add(v)
                queue.append(v)


def zero_one_bfs(sources, neighbours, stop=None) -> tuple[dict, dict, object]:
    """A 0-1 breadth-first search: ``neighbours(node)`` yields (next, cost) with cost 0 or
    1; a cost-0 step goes to the front of the queue, a cost-1 step to the back. A node's
    distance and parent change on every strict improvement (a node may come off the
    queue more than once). ``stop(node)``, checked on each node as it comes off the queue,
    ends the search there. Returns ({node: cost}, {node: parent}, the stop node or None)."""
    dist, prev = {}, {}
    queue = deque()
    for s in sources:
        dist[s] = 0
        queue.append(s)
    while queue:
        u = queue.popleft()
        if stop is not None and stop(u):
            return dist, prev, u
        du = dist[u]
        for v, w in neighbours(u):
            if du + w < dist.get(v, math.inf):
                dist[v], prev[v] = du + w, u
                queue.appendleft(v) if w == 0 else queue.append(v)
    return dist, prev, None


def dijkstra_scan(sources, neighbours, prev: dict | None = None, zero=0, eps: float = 0.0):
    """Dijkstra as a generator of the settled (cost, node) in order: ``neighbours(node)``
    yields (next, weight, label); it is called when the generator resumes after yielding
    ``node``, so a caller may stop at any node. A neighbour's cost changes only when it
    drops by more than ``eps``; then ``prev[next] = (node, label)`` when ``prev`` is given
    (see :func:`labels_to`). Sources start at cost ``zero``."""
    dist = {}
    heap = []
    for s in sources:
        dist[s] = zero
        heap.append((zero, s))
    heapq.heapify(heap)
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist.get(u, math.inf):
            continue
        yield d, u
        for v, w, label in neighbours(u):
            best = dist.get(v, math.inf)
            if d + w < (best - eps if eps else best):
                dist[v] = d + w
                if prev is not None:
                    prev[v] = (u, label)
                heapq.heappush(heap, (d + w, v))


def dijkstra(sources, neighbours, target=None, eps: float = 0.0, zero=0.0) -> dict:
    """Route costs {node: cost} from ``sources`` over ``neighbours(node)`` (an iterable of
    (next, weight)), counting a neighbour as nearer only when it is by more than ``eps``;
    only settled nodes are in it. With ``target``, stops once that is settled (the nodes
    farther than it are then missing)."""
    dist = {}
    for d, u in dijkstra_scan(sources, lambda u: ((v, w, None) for v, w in neighbours(u)),
                              zero=zero, eps=eps):
        dist[u] = d
        if u == target:
            break
    return dist


def labels_to(prev: dict, node) -> list:
    """The edge labels (each a sequence) from the source to ``node`` along the parents of
    :func:`dijkstra_scan`, joined into one list."""
    out = []
    while node in prev:
        node, label = prev[node]
        out[:0] = label
    return out


def path_to(prev: dict, node) -> list:
    """The nodes from the source to ``node`` along parent links ``prev`` ({node:
    parent}, as :func:`zero_one_bfs` gives them), the source first."""
    out = [node]
    while node in prev:
        node = prev[node]
        out.append(node)
    out.reverse()
    return out
