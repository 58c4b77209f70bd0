"""The object-level graph of C_O: objects as anchor points, plus landmarks where they are too sparse.

The paper plans over objects that see each other inside a room ("the objects in the
object CML therefore served as anchor points, or known waypoints, over the maze"). That
graph (``Maze.edges``, weighted by ``Maze.room_distance``) is enough on mazes of rooms
joined by one-cell doors; on a labyrinth, an open field or a cave it has few edges or
none, and the grid CML with touch sensors cannot find its way around long walls alone.

Design: a landmark is a cell where the grid CML's own walk toward a farther point would
leave every shortest route -- a **cut point of a shortest route**, found by simulating
the walk rather than by guessing from the geometry (junctions, corners and corridor ends
are where cut points tend to fall, but many junctions need none, and an open field has
no junctions to speak of yet needs cut points around its obstacles). Concretely:

1. Start from the line-of-sight object graph (every edge checked by walking it).
2. For each pair of objects in one free component,
   compare their route over the graph (Dijkstra on the edge lengths) with the BFS
   optimum. Where the graph has no route, or a longer one, take a BFS shortest path
   between the two (other object cells on it become nodes of the chain, so a door on the
   route is gated as a node of C_O) and cut it into *walkable* segments: from a node,
   the next cut is the farthest cell of the path that the grid CML with touch sensors
   and the path tracker reaches by exactly that stretch of the path (simulated with the
   agent's own C_P, so the claim "every edge is walkable without dithering" is checked,
   not assumed). A cut point already in the graph is reused when it lies past half of
   that reach, so routes sharing a corridor share landmarks.
3. Each segment is an edge whose length is its number of moves (G = 1/w in C_O).

Pairs are taken shortest first, and each later pair is first checked against the graph
grown so far, so most pairs need no new landmark. Two doors in one straight wall that the
line-of-sight graph already joins are left as they are (the paper's graph joins them
through a room, not directly: each door looks out of its gap), which keeps the graph of a
paper-class maze exactly the paper's: no landmark. Home, key and treasure are places, not
the doors of that rule: an object in a one-cell gap is a door whatever it is, so in a
labyrinth or a braid h, k and t often stand in "gaps", and their pairs are cut like any
other.
A closed door is a wall for the derivation; ``derive_graph`` is re-run after a world
edit, and when it returns the same nodes and edges the edit is pure gating (the paper).

Every segment is a single shortest path stretch, so the chain of a pair adds up to the
BFS optimum: the object route over landmarks is optimal for every pair it was cut for.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .belief import Grid
from .grid import GridCML
from .paths import dijkstra, flat_descend
from .world import DELTAS, MOVES, OBJECT_NAMES, Maze


@dataclass
class ObjectGraph:
    """Nodes (real objects first, sorted, then landmarks) and undirected weighted edges."""

    objects: list[str]
    cells: dict[str, tuple[int, int]]
    edges: list[tuple[str, str]] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)
    landmarks: list[str] = field(default_factory=list)

    @property
    def names(self) -> list[str]:
        return list(self.objects) + list(self.landmarks)

    def structure(self):
        """What makes two graphs plan alike: nodes, their cells, edges and lengths."""
        return (tuple(self.names), tuple(sorted(self.cells.items())),
                tuple(zip(self.edges, self.weights)))

    def landmark_cells(self) -> dict:
        return {n: self.cells[n] for n in self.landmarks}

    def to_json(self) -> dict:
        return {'landmarks': {n: list(self.cells[n]) for n in self.landmarks},
                'edges': [list(e) for e in self.edges], 'weights': list(self.weights)}

    @classmethod
    def from_json(cls, obj: dict, objects: dict) -> 'ObjectGraph':
        """The graph a layout carries, over the real ``objects`` (name -> cell) it names."""
        landmarks = {str(n): (int(c[0]), int(c[1])) for n, c in obj.get('landmarks', {}).items()}
        clash = sorted(set(landmarks) & set(objects))
        if clash:
            raise ValueError(f'landmark names clash with objects: {clash}')
        cells = {**{n: tuple(c) for n, c in objects.items()}, **landmarks}
        edges = [(str(a), str(b)) for a, b in obj.get('edges', [])]
        unknown = sorted({n for e in edges for n in e} - set(cells))
        if unknown:
            raise ValueError(f'graph edges name unknown nodes: {unknown}')
        weights = [float(w) for w in obj.get('weights', [1.0] * len(edges))]
        if len(weights) != len(edges) or any(not w > 0 for w in weights):
            raise ValueError('graph needs one positive weight per edge')
        return cls(sorted(objects), cells, edges, weights, sorted(landmarks, key=_cell_order(cells)))


def _cell_order(cells):
    return lambda name: (cells[name], name)


def line_of_sight_graph(maze: Maze) -> ObjectGraph:
    """The paper's object graph: ``maze.edges`` weighted by the room distance."""
    weights = [float(maze.room_distance(a, b) or 1) for a, b in maze.edges]
    return ObjectGraph(maze.object_names, dict(maze.objects), list(maze.edges), weights)


def landmark_name(cell) -> str:
    """A landmark's readable id: 'lm<row>_<col>'."""
    return f'lm{int(cell[0])}_{int(cell[1])}'


# --- the grid CML's walk, simulated -------------------------------------------------

def walk(maze: Maze, grid: GridCML, start, goal, max_moves: int):
    """The cells C_P visits from ``start`` toward ``goal`` with touch sensors, the path
    tracker and bounded utilities -- the agent's leg, step for step -- or None when it
    does not arrive within ``max_moves``."""
    cells = grid.imagine(grid.state(goal), start, maze.touch, max_moves=max_moves)
    return cells if cells[-1] == tuple(goal) else None


_STEPS = tuple((dr, dc) for dr, dc in (DELTAS[m] for m in MOVES))


class Follower:
    """Whether C_P walks a stretch of a path exactly, decided on the lattice coefficients
    (GridCML.lattice_utilities: the same move order as the agent's bounded utilities, and
    the same gating by touch, path tracker and tie rule as GridCML.step)."""

    def __init__(self, maze: Maze, grid: GridCML):
        self.grid = grid
        self.touch = np.asarray(maze.touch_all(), dtype=bool)     # (rows, cols, 4) E S N W
        self._open: dict = {}

    def open_moves(self, r: int, c: int) -> list:
        """The open moves at (r, c) as (move index, cell it leads to), in E, S, N, W order."""
        key = (r, c)
        got = self._open.get(key)
        if got is None:
            t = self.touch[r, c]
            got = self._open[key] = [(k, (r + dr, c + dc)) for k, (dr, dc) in enumerate(_STEPS)
                                     if t[k]]
        return got

    def move(self, cell, target, visited):
        """The cell C_P's next move leads to (None when boxed in)."""
        r, c = cell
        legal = self.open_moves(r, c)
        fresh = [m for m in legal if m[1] not in visited]
        legal = fresh or legal
        if not legal:
            return None
        u = self.grid.lattice_utilities(target[0] - r, target[1] - c)
        top = max(u[k] for k, _ in legal)
        floor = top - 1e-6 * max(abs(top), 1e-12)
        for k, nxt in legal:
            if u[k] >= floor:
                return nxt

    def walk(self, start, goal, max_moves: int):
        """landmarks.walk on the lattice coefficients: the cells C_P visits, or None."""
        pos, goal, visited, cells = tuple(start), tuple(goal), {tuple(start)}, [tuple(start)]
        while pos != goal:
            pos = self.move(pos, goal, visited) if len(cells) <= max_moves else None
            if pos is None:
                return None
            visited.add(pos)
            cells.append(pos)
        return cells

    def along(self, path) -> 'PathWalks':
        """The walks of C_P along stretches of one path (PathWalks)."""
        return PathWalks(self, path)

    def follows(self, path, s: int, e: int) -> bool:
        """Does C_P walk from path[s] to path[e] along exactly path[s..e], and back along
        the same cells? (An edge of C_O is taken both ways.)"""
        return self.along(path).follows(s, e)


def _first_choice(u: np.ndarray, legal: np.ndarray) -> np.ndarray:
    """Follower.move's choice over arrays: u (..., 4) utilities, legal (..., 4) the moves it
    may take; the index of the first legal move within 1e-6 of the best, -1 when none."""
    scores = np.where(legal, u, -np.inf)
    top = scores.max(axis=-1)
    floor = top - 1e-6 * np.maximum(np.abs(top), 1e-12)
    pick = legal & (u >= floor[..., None])
    return np.where(pick.any(axis=-1), pick.argmax(axis=-1), -1)


class PathWalks:
    """Follower.follows for every stretch of one path that starts at ``s``, decided for a
    block of ends at once on arrays. A walk that has followed path[s..i] so far has
    visited exactly those cells (a shortest path visits a cell once), so the move from
    path[i] is known without walking: Follower.move on the lattice utilities toward the
    end, the cells of path[s..i] not fresh. Rows are kept per start, grown on demand."""

    BLOCK = 32

    def __init__(self, follower: Follower, path):
        self.grid = follower.grid
        self.P = np.array(path, dtype=np.int64).reshape(-1, 2)
        n = len(self.P)
        index = {tuple(c): i for i, c in enumerate(path)}
        self.open = follower.touch[self.P[:, 0], self.P[:, 1]] if n else np.zeros((0, 4), bool)
        steps = np.array(_STEPS)
        self.nbr = np.array([[index.get((int(r) + dr, int(c) + dc), -1) for dr, dc in steps]
                             for r, c in self.P], dtype=np.int64).reshape(n, 4)
        self.rows: dict = {}            # s -> bool array, ok[e - s - 1] for e = s+1 .. s+len

    def follows(self, s: int, e: int) -> bool:
        """Follower.follows(path, s, e); s < e (an empty stretch is walked, e == s)."""
        if e <= s:
            if e == s:
                return True
            raise ValueError('PathWalks.follows takes s <= e (the walks go both ways)')
        row = self.rows.get(s)
        if row is None or len(row) < e - s:
            need = max(e - s, 2 * len(row) if row is not None else self.BLOCK)
            row = self.rows[s] = self._row(s, min(s + need, len(self.P) - 1))
        return bool(row[e - s - 1])

    def _row(self, s: int, last: int) -> np.ndarray:
        """ok for every end e in s+1 .. last: forward from path[s] and back from path[e]."""
        P, nbr, opened = self.P, self.nbr, self.open
        ends = np.arange(s + 1, last + 1)
        at = np.arange(s, last + 1)                       # cells of the stretch
        # forward: from path[i] (s <= i < e) toward path[e], path[s..i] visited
        vis = (nbr[at] >= s) & (nbr[at] <= at[:, None])
        fresh = opened[at] & ~vis
        legal = np.where(fresh.any(axis=1)[:, None], fresh, opened[at])
        d = P[ends][:, None, :] - P[at][None, :, :]       # (ends, cells, 2)
        k = _first_choice(self.grid.lattice_utilities_array(d[..., 0], d[..., 1]), legal[None])
        went = np.take_along_axis(nbr[at][None].repeat(len(ends), 0),
                                  np.maximum(k, 0)[..., None], axis=-1)[..., 0]
        good = (k >= 0) & (went == at[None, :] + 1)
        before_end = at[None, :] < ends[:, None]
        forward = np.all(good | ~before_end, axis=1)
        # back: from path[i] (s < i <= e) toward path[s], path[i..e] visited
        vis_b = (nbr[at][None] >= at[None, :, None]) & (nbr[at][None] <= ends[:, None, None])
        fresh_b = opened[at][None] & ~vis_b
        legal_b = np.where(fresh_b.any(axis=-1)[..., None], fresh_b, opened[at][None])
        d0 = P[s][None, :] - P[at]
        u0 = self.grid.lattice_utilities_array(d0[:, 0], d0[:, 1])
        kb = _first_choice(np.broadcast_to(u0[None], legal_b.shape), legal_b)
        went_b = np.take_along_axis(nbr[at][None].repeat(len(ends), 0),
                                    np.maximum(kb, 0)[..., None], axis=-1)[..., 0]
        good_b = (kb >= 0) & (went_b == at[None, :] - 1)
        inside = (at[None, :] > s) & (at[None, :] <= ends[:, None])
        back = np.all(good_b | ~inside, axis=1)
        return forward & back


def cut_points(follower: Follower, path, nodes_at: dict, lookahead: int = 6):
    """Indices into ``path`` where a chain of walkable segments changes segment.

    From each cut s the next cut is the farthest e (scanning on until ``lookahead`` cells
    in a row fail) that C_P reaches along path[s..e] exactly; an existing node (``nodes_at``:
    cell -> name) in the second half of that reach is taken instead, so chains share
    landmarks. Returns [0, ..., len(path) - 1].
    """
    walks = follower.along(path)
    cuts, s, last = [0], 0, len(path) - 1
    while s < last:
        best, fails, e = s + 1, 0, s + 1
        while e <= last and fails < lookahead:
            if walks.follows(s, e):
                best, fails = e, 0
            else:
                fails += 1
            e += 1
        shared = [i for i in range(best, s + (best - s) // 2, -1) if path[i] in nodes_at
                  and (i == best or walks.follows(s, i))]
        s = shared[0] if shared else best
        cuts.append(s)
    return cuts


# --- shortest routes ------------------------------------------------------------------

class _Space(Grid):
    """The free cells of a maze (closed doors are walls) on a padded flat grid."""

    def __init__(self, maze: Maze):
        super().__init__(~maze.walls)
        for d in maze.closed_doors:
            self.free[self.flat(maze.objects[d])] = False

    def path(self, dist_to_goal: list, start):
        """A shortest path from ``start`` down the distance field of the goal; among equal
        steps the first in E, S, N, W order (the grid CML's own tie order)."""
        steps = flat_descend(dist_to_goal, self.flat(start), self.width)
        return [tuple(start)] + [self.cell(i) for i in steps[1:]]


def _dijkstra(adj: dict, source: str, closed=()) -> dict:
    """Route lengths from ``source`` over the graph, never through a ``closed`` node."""
    return dijkstra([source], lambda u: [(v, w) for v, w in adj.get(u, ()) if v not in closed],
                    eps=1e-9)


# --- the derivation -------------------------------------------------------------------

class _Builder:
    def __init__(self, maze: Maze, grid: GridCML):
        self.maze, self.grid = maze, grid
        self.space = _Space(maze)
        self.follower = Follower(maze, grid)
        self.cells = dict(maze.objects)
        self.nodes_at = {tuple(c): n for n, c in maze.objects.items()}
        self.adj: dict[str, list] = {}
        self.ends = set(maze.objects)           # nodes a chain must stop at
        self.edges: dict[frozenset, tuple] = {}

    def add_edge(self, a: str, b: str, w: float):
        key = frozenset((a, b))
        if a == b or key in self.edges:
            return
        self.edges[key] = (a, b, float(w))
        self.adj.setdefault(a, []).append((b, float(w)))
        self.adj.setdefault(b, []).append((a, float(w)))

    def node(self, cell) -> str:
        cell = (int(cell[0]), int(cell[1]))
        name = self.nodes_at.get(cell)
        if name is None:
            name = landmark_name(cell)
            self.nodes_at[cell], self.cells[name] = name, cell
        return name

    def walkable(self, a, b, w) -> bool:
        """C_P walks from a to b (and from b to a) in the edge's length: a line-of-sight edge
        whose walk detours is left to the landmark chains instead."""
        return all(self.follower.walk(self.cells[x], self.cells[y], int(w)) is not None
                   for x, y in ((a, b), (b, a)))

    def add_chain(self, path):
        """Cut a shortest path into walkable segments (object cells on it are cuts too)."""
        forced = [i for i, c in enumerate(path) if self.nodes_at.get(c) in self.ends]
        for s, e in zip(forced, forced[1:]):
            piece = path[s:e + 1]
            cuts = cut_points(self.follower, piece, self.nodes_at)
            names = [self.node(piece[i]) for i in cuts]
            for (i, a), (j, b) in zip(zip(cuts, names), zip(cuts[1:], names[1:])):
                self.add_edge(a, b, j - i)


def derive_graph(maze: Maze, grid: GridCML, anchors: dict | None = None) -> ObjectGraph:
    """The object graph of C_O for ``maze`` as it is now: line of sight, plus landmarks
    where its routes between objects are missing or longer than the BFS optimum.
    ``anchors`` (name -> cell): landmarks to keep as nodes, joined like objects (the
    landmarks of the graph before a world edit: landmarks once made stay, so the run's
    last landmark and subgoal are still nodes after it)."""
    b = _Builder(maze, grid)
    closed = set(maze.closed_doors)
    for (x, y), w in zip(maze.edges, line_of_sight_graph(maze).weights):
        if closed & {x, y} or b.walkable(x, y, w):    # a closed door's edges are gated anyway
            b.add_edge(x, y, w)
    paper_adj = {n: list(v) for n, v in b.adj.items()}    # the line-of-sight graph alone
    ends = dict(maze.objects)
    for cell in (anchors or {}).values():
        ends[b.node(cell)] = tuple(cell)
    b.ends = set(ends)
    free = [n for n in sorted(ends) if n not in closed]
    dist = {n: b.space.distances(ends[n]) for n in free}
    pairs = []
    for i, x in enumerate(free):
        for y in free[i + 1:]:
            optimum = dist[x][b.space.flat(ends[y])]
            if optimum > 0:
                pairs.append((optimum, x, y))
    routes = {}                              # x -> (graph size, Dijkstra from x)
    for optimum, x, y in sorted(pairs):
        if routes.get(x, (None,))[0] != len(b.edges):
            routes[x] = (len(b.edges), _dijkstra(b.adj, x, closed))
        got = routes[x][1].get(y, np.inf)
        if got <= optimum + 1e-9 or (maze.in_one_wall(x, y) and not {x, y} & set(OBJECT_NAMES)
                                     and y in _dijkstra(paper_adj, x, closed)):
            continue
        b.add_chain(b.space.path(dist[y], ends[x]))
    landmarks = sorted((n for n in b.cells if n not in maze.objects), key=_cell_order(b.cells))
    edges = list(b.edges.values())
    return ObjectGraph(maze.object_names, b.cells, [(x, y) for x, y, _ in edges],
                       [w for *_, w in edges], landmarks)
