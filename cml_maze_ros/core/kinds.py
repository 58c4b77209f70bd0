"""Seeded maze generators per kind, at any size (plain numpy).

``generate_maze(kind, rows, cols, seed)`` builds one maze of a kind:

* ``paper``     - the paper-class maze of Fig. 1a (world.generate_paper_maze): four rooms,
  five doors.
* ``rooms``     - a lattice of rectangular rooms (at most 8 per axis, at least 2x2 cells
  each) separated by one-cell walls; doors are one-cell gaps: a random spanning tree of
  the room adjacency plus some extra doors, so there are loops.
* ``labyrinth`` - a perfect maze (recursive backtracker): one path between any two cells.
* ``braid``     - a labyrinth without dead ends: each one is knocked through to a
  neighbouring passage, which makes loops.
* ``field``     - an open grid with random wall cells at a density (default 0.15).
* ``caves``     - a cellular-automaton cave: the largest open region of a smoothed random
  fill.
* ``corridors`` - rooms of random sizes placed at random, not touching, joined by
  one-cell corridors (a spanning tree of the rooms plus a few more, so there are loops),
  as many indoor floor plans are.

Every kind gives free space that is one connected component, with home ``h``, key ``k``
and treasure ``t`` on three distinct random free cells of it, so every maze is solvable.
The same arguments always give the same maze.
"""
from __future__ import annotations

import operator
import re
import string

import numpy as np

from .paths import flat_components, pad, unpad, zero_one_bfs
from .world import Maze, MazeError, generate_paper_maze

KINDS = ('paper', 'rooms', 'labyrinth', 'braid', 'field', 'caves', 'corridors')

# Smallest (rows, cols) per kind. paper: its two vertical walls and one horizontal wall
# need room around them; rooms: 2x2 rooms of 2x2 cells; labyrinth / braid: 3x3 passage
# cells; field / caves / corridors: small, but at least 5x5 like the others.
MIN_SIZES = {'paper': (7, 9), 'rooms': (5, 5), 'labyrinth': (5, 5), 'braid': (5, 5),
             'field': (5, 5), 'caves': (5, 5), 'corridors': (5, 5)}
MAX_CELLS = 1000 * 1000   # a 1000x1000 maze takes seconds; far bigger ones would not fit in memory
MAX_DENSITY = 0.6
DEFAULT_DENSITY = 0.15
SIZE_EXAMPLE = '21x41'


def min_size(kind: str) -> tuple[int, int]:
    """The smallest (rows, cols) a kind is generated at."""
    _check_kind(kind)
    return MIN_SIZES[kind]


def parse_size(text: str) -> tuple[int, int]:
    """'21x41' (or '21X41') -> (21, 41)."""
    match = re.fullmatch(r'\s*(\d+)\s*[xX]\s*(\d+)\s*', str(text))
    if match is None:
        raise MazeError(f'maze size {text!r} is not ROWSxCOLS, e.g. {SIZE_EXAMPLE}')
    return int(match.group(1)), int(match.group(2))


def generate_maze(kind: str, rows: int, cols: int, seed: int,
                  density: float | None = None) -> Maze:
    """One maze of ``kind`` (see KINDS) with ``rows`` x ``cols`` cells from ``seed``.

    ``density`` is the wall density of a ``field`` in [0, 0.6] (None: 0.15). The other
    kinds ignore it, but a value outside [0, 0.6] is refused for every kind. ``paper`` at
    10x20 is exactly ``generate_paper_maze(seed)``. Raises MazeError with one line saying
    what is wrong with an argument.
    """
    _check_kind(kind)
    rows, cols, seed = _whole(rows, 'rows'), _whole(cols, 'cols'), _whole(seed, 'seed')
    min_rows, min_cols = MIN_SIZES[kind]
    if rows < min_rows or cols < min_cols:
        raise MazeError(f'a {kind} maze needs at least {min_rows}x{min_cols} cells '
                        f'(rows x cols), got {rows}x{cols}')
    if rows * cols > MAX_CELLS:
        raise MazeError(f'maze size {rows}x{cols} is over the limit of {MAX_CELLS} cells')
    density = _check_density(density)
    if kind == 'paper':
        return generate_paper_maze(seed, rows, cols)
    rng = np.random.default_rng(seed)
    title = f'{kind} maze {rows}x{cols}, seed={seed}'
    if kind == 'field':
        title += f', density={density}'
    walls, doors, notes = BUILDERS[kind](rng, rows, cols, density)
    objects = dict(doors)
    objects.update(_place_home_key_treasure(walls, doors, rng))
    return Maze(walls, objects, comments=[title] + notes)


def _check_kind(kind):
    if kind not in KINDS:
        raise MazeError(f'unknown maze kind {kind!r}: expected one of {", ".join(KINDS)}')


def _whole(value, what: str) -> int:
    """``value`` as a non-negative int (MazeError otherwise)."""
    try:
        number = operator.index(value)
    except TypeError:
        number = -1
    if isinstance(value, bool) or number < 0:
        raise MazeError(f'maze {what} must be a non-negative integer, got {value!r}')
    return number


def _check_density(density) -> float:
    if density is None:
        return DEFAULT_DENSITY
    try:
        p = float(density)
    except (TypeError, ValueError):
        p = float('nan')
    if not 0.0 <= p <= MAX_DENSITY:
        raise MazeError(f'maze density must be a number in [0, {MAX_DENSITY}], got {density!r}')
    return p


# ======================================================================================
# free-space helpers
# ======================================================================================

def _padded_flat(grid: np.ndarray, frame=False) -> tuple[list, int]:
    """``grid`` framed by ``frame`` cells, flattened to a list, and the framed row width:
    cell (r, c) is index (r + 1) * width + c + 1, its neighbours +-1 and +-width."""
    return pad(grid, frame), grid.shape[1] + 2


def _unframe(flat: list, shape) -> np.ndarray:
    return unpad(flat, shape)


def components(free: np.ndarray) -> tuple[np.ndarray, list]:
    """4-connected components of the True cells of ``free``: a label per cell (-1 off
    ``free``), numbered in row-major order of each component's first cell, and the size
    of each component."""
    flat, width = _padded_flat(free)
    label, sizes = flat_components(flat, width)
    return _unframe(label, free.shape), sizes


def _place_home_key_treasure(walls: np.ndarray, doors: dict, rng) -> dict:
    """h, k, t on three distinct random free cells that hold no door."""
    free = ~walls
    for cell in doors.values():
        free[cell] = False
    cells = np.argwhere(free)
    picks = rng.choice(len(cells), size=3, replace=False)
    return {name: (int(cells[i][0]), int(cells[i][1])) for name, i in zip('hkt', picks)}


# ======================================================================================
# rooms: a lattice of rooms with doors (also the object-count scale runs of bench.py)
# ======================================================================================

# Door names are single lowercase letters, so that each door draws as one character of
# the maze text. ASCII gives 23 of them (a-z without h, k, t). str.islower/isalpha accept
# any Unicode lowercase letter, so past 23 doors the generator continues with Greek, then
# Cyrillic lowercase letters: the core takes them (object_symbol seeds on ord(letter)),
# which is how the 32- and 64-object rows of the scale runs are run. The maze text format
# (UTF-8) takes them too; see docs/benchmarks.md for larger object sets.
ASCII_DOOR_LETTERS = [c for c in string.ascii_lowercase if c not in 'hkt']
GREEK_LETTERS = list('αβγδεζηθικλμνξοπρστυφχψω')           # 24, without final ς
CYRILLIC_LETTERS = list('абвгдежзийклмнопрстуфхцчшщъыьэюя')  # 32
DOOR_LETTERS = ASCII_DOOR_LETTERS + GREEK_LETTERS + CYRILLIC_LETTERS


def room_grid_shape(rooms, room_size) -> tuple[int, int]:
    (rr, rc), (h, w) = rooms, room_size
    return rr * (h + 1) - 1, rc * (w + 1) - 1


def room_grid_segments(rooms) -> int:
    """Number of wall segments between neighbouring rooms (the most doors possible)."""
    rr, rc = rooms
    return rr * (rc - 1) + rc * (rr - 1)


def room_grid_maze(seed: int, rooms=(2, 3), room_size=(4, 6), n_objects: int | None = None) -> Maze:
    """A lattice of ``rooms`` = (R, C) rectangular rooms of ``room_size`` = (h, w) free cells,
    separated by one-cell walls, with a one-cell door in some of the wall segments between
    neighbouring rooms.

    The doors are a random spanning tree of the room adjacency (every room reachable) plus
    random extra doors, ``n_objects - 3`` doors in all (default: a door in every segment).
    h and k stand in the top-left room, t in the bottom-right one; doors are lettered
    a, b, c, ... skipping h, k, t, then Greek and Cyrillic lowercase letters. Rooms must be
    at least 2 x 2 so that no room cell looks like a door (walls on two opposite sides).
    """
    rr, rc = int(rooms[0]), int(rooms[1])
    h, w = int(room_size[0]), int(room_size[1])
    if rr * rc < 2 or h < 2 or w < 2:
        raise MazeError(f'room grid needs >= 2 rooms of >= 2x2 cells, got {rooms} rooms of {room_size}')
    segments = room_grid_segments((rr, rc))
    n_doors = segments if n_objects is None else int(n_objects) - 3
    if not rr * rc - 1 <= n_doors <= segments:
        raise MazeError(f'{rr}x{rc} rooms take {rr * rc - 1}..{segments} doors '
                        f'({rr * rc + 2}..{segments + 3} objects), asked for {n_doors} doors')
    if n_doors > len(DOOR_LETTERS):
        raise MazeError(f'{n_doors} doors but only {len(DOOR_LETTERS)} single-letter names')
    rng = np.random.default_rng(seed)
    walls = _room_grid_walls((rr, rc), (h, w))
    segs = _wall_segments((rr, rc), (h, w), rng)
    objects = {}
    for letter, k in zip(DOOR_LETTERS, _door_segments(segs, rr * rc, n_doors, rng)):
        cell = segs[k][2]
        walls[cell] = False
        objects[letter] = cell

    def room_cells(i, j):
        return [(i * (h + 1) + a, j * (w + 1) + b) for a in range(h) for b in range(w)]

    first, last = room_cells(0, 0), room_cells(rr - 1, rc - 1)
    hk = rng.choice(len(first), size=2, replace=False)
    objects['h'], objects['k'] = first[int(hk[0])], first[int(hk[1])]
    objects['t'] = last[int(rng.integers(len(last)))]
    maze = Maze(walls, objects, comments=[f'room grid {rr}x{rc} rooms of {h}x{w}, '
                                          f'{n_doors} doors, seed={seed}'])
    if len(maze.doors) != n_doors:   # every door must be recognised as a door
        raise MazeError(f'generator bug: {len(maze.doors)} doors recognised, {n_doors} built')
    return maze


def _room_grid_walls(rooms, room_size) -> np.ndarray:
    """The walls of a room lattice: one-cell walls between the rooms, no doors yet."""
    (rr, rc), (h, w) = rooms, room_size
    walls = np.zeros(room_grid_shape((rr, rc), (h, w)), dtype=bool)
    for i in range(1, rr):
        walls[i * (h + 1) - 1, :] = True
    for j in range(1, rc):
        walls[:, j * (w + 1) - 1] = True
    return walls


def _wall_segments(rooms, room_size, rng) -> list:
    """Every wall segment between neighbouring rooms as (room a, room b, door cell), the
    door cell drawn at random along the segment (rooms numbered row by row)."""
    (rr, rc), (h, w) = rooms, room_size
    segs = []
    for i in range(rr):
        for j in range(rc):
            r0, c0 = i * (h + 1), j * (w + 1)
            if j + 1 < rc:
                segs.append((i * rc + j, i * rc + j + 1,
                             (r0 + int(rng.integers(h)), (j + 1) * (w + 1) - 1)))
            if i + 1 < rr:
                segs.append((i * rc + j, (i + 1) * rc + j,
                             ((i + 1) * (h + 1) - 1, c0 + int(rng.integers(w)))))
    return segs


def _door_segments(segs, n_rooms: int, n_doors: int, rng) -> list:
    """Indices of the segments that get a door: a random spanning tree of the rooms
    (randomised Kruskal, so every room is reachable), then random extra segments up to
    ``n_doors``; sorted."""
    parent = list(range(n_rooms))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    tree, rest = [], []
    for k in (int(k) for k in rng.permutation(len(segs))):
        a, b, _ = segs[k]
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
            tree.append(k)
        else:
            rest.append(k)
    return sorted(tree + rest[:n_doors - len(tree)])


MAX_ROOMS_PER_AXIS = 8
TARGET_ROOM_SIDE = 4      # rooms grow past this only when 8 per axis no longer fill the grid


def _room_layout(length: int) -> tuple[int, int]:
    """(rooms, room side) along one axis of ``length`` >= 5 cells: rooms of about
    TARGET_ROOM_SIDE cells, 2 to MAX_ROOMS_PER_AXIS of them, as big as fit."""
    n = min(MAX_ROOMS_PER_AXIS, max(2, (length + 1) // (TARGET_ROOM_SIDE + 1)))
    return n, (length + 1) // n - 1


def _build_rooms(rng, rows, cols, density):
    """room_grid_maze's lattice in the top-left corner, leftover rows/cols wall; the
    spanning tree of doors plus a quarter of the remaining wall segments (at least one)."""
    (rr, h), (rc, w) = _room_layout(rows), _room_layout(cols)
    tree = rr * rc - 1
    extra = max(1, (room_grid_segments((rr, rc)) - tree) // 4)
    lattice = room_grid_maze(int(rng.integers(2 ** 63)), (rr, rc), (h, w), tree + extra + 3)
    walls = np.ones((rows, cols), dtype=bool)
    walls[:lattice.rows, :lattice.cols] = lattice.walls
    doors = {name: lattice.objects[name] for name in lattice.doors}
    return walls, doors, [f'{rr}x{rc} rooms of {h}x{w} cells, {len(doors)} doors']


# ======================================================================================
# labyrinth and braid: passages on even (0-based) coordinates
# ======================================================================================

def _carve_labyrinth(rng, rows, cols):
    """A recursive-backtracker spanning tree of the passage cells (2i, 2j), carved into an
    all-wall grid (an iterative depth-first search). Returns the walls and the node-grid
    shape. An odd size uses every row/col; an even one leaves its last row/col wall."""
    nr, nc = (rows + 1) // 2, (cols + 1) // 2
    walls = np.ones((rows, cols), dtype=bool)
    walls[::2, ::2] = False
    seen = np.zeros((nr, nc), dtype=bool)
    draws = iter(rng.random(nr * nc).tolist())      # one per step into a new node
    start = (int(rng.integers(nr)), int(rng.integers(nc)))
    seen[start] = True
    stack = [start]
    while stack:
        i, j = stack[-1]
        options = [(i + di, j + dj) for di, dj in ((0, 1), (1, 0), (-1, 0), (0, -1))
                   if 0 <= i + di < nr and 0 <= j + dj < nc and not seen[i + di, j + dj]]
        if not options:
            stack.pop()
            continue
        ni, nj = options[int(next(draws) * len(options))]
        walls[i + ni, j + nj] = False       # the wall cell between (2i, 2j) and (2ni, 2nj)
        seen[ni, nj] = True
        stack.append((ni, nj))
    return walls, (nr, nc)


def _build_labyrinth(rng, rows, cols, density):
    walls, _ = _carve_labyrinth(rng, rows, cols)
    return walls, {}, []


def _passage_links(walls, i, j, shape):
    """Neighbouring passage nodes of node (i, j): [(node, open?)]."""
    nr, nc = shape
    return [((i + di, j + dj), not walls[2 * i + di, 2 * j + dj])
            for di, dj in ((0, 1), (1, 0), (-1, 0), (0, -1))
            if 0 <= i + di < nr and 0 <= j + dj < nc]


def _build_braid(rng, rows, cols, density):
    """A labyrinth whose dead ends are knocked through to a neighbouring passage, in random
    order, preferring a neighbour that is itself a dead end (which removes two at once)."""
    walls, shape = _carve_labyrinth(rng, rows, cols)
    nodes = [(i, j) for i in range(shape[0]) for j in range(shape[1])]

    def degree(node):
        return sum(is_open for _, is_open in _passage_links(walls, *node, shape))

    for k in rng.permutation(len(nodes)).tolist():
        i, j = nodes[k]
        if degree((i, j)) != 1:
            continue
        closed = [n for n, is_open in _passage_links(walls, i, j, shape) if not is_open]
        dead = [n for n in closed if degree(n) == 1]
        ni, nj = (dead or closed)[int(rng.integers(len(dead or closed)))]
        walls[i + ni, j + nj] = False
    return walls, {}, []


# ======================================================================================
# field and caves
# ======================================================================================

def _wall_paths(walls: np.ndarray, sources: np.ndarray) -> tuple[list, list, int]:
    """A 0-1 breadth-first search from the ``sources`` cells through every cell, where
    entering a wall costs 1 and a free cell 0: per framed flat cell (see _padded_flat) the
    fewest walls on a path from a source, and the previous cell on such a path (-1 at a
    source or off the grid), plus the framed row width."""
    free, width = _padded_flat(~walls)
    inside, _ = _padded_flat(np.ones(walls.shape, dtype=bool))
    flat_sources, _ = _padded_flat(sources)

    def steps(f):
        return [(j, 0 if free[j] else 1) for j in (f + 1, f + width, f - width, f - 1) if inside[j]]

    cost, prev, _ = zero_one_bfs([i for i, s in enumerate(flat_sources) if s], steps)
    unreached = len(free)
    dist = [cost.get(i, unreached) for i in range(len(free))]
    parent = [prev.get(i, -1) for i in range(len(free))]
    return dist, parent, width


def _join_components(walls: np.ndarray) -> np.ndarray:
    """Clear walls so that the free cells form one component: each smaller component is
    joined to the largest through the fewest walls (_wall_paths), from its cell that needs
    the fewest; a path may run through other components, which joins them as well."""
    labels, sizes = components(~walls)
    if len(sizes) < 2:
        return walls
    main = int(np.argmax(sizes))
    dist, parent, width = _wall_paths(walls, labels == main)
    flat_labels, _ = _padded_flat(labels, -1)
    best = {}
    for i, n in enumerate(flat_labels):
        if n >= 0 and n != main and (n not in best or dist[i] < dist[best[n]]):
            best[n] = i
    flat_walls, _ = _padded_flat(walls)
    joined = [False] * len(flat_walls)
    for n in sorted(best):
        i = best[n]
        while parent[i] >= 0 and not joined[i]:
            joined[i], flat_walls[i] = True, False
            i = parent[i]
    return _unframe(flat_walls, walls.shape).astype(bool)


def _build_field(rng, rows, cols, density):
    """Random walls at ``density``; three random cells are kept free (so there is room for
    h, k, t) and every free region is joined to the largest one."""
    walls = rng.random((rows, cols)) < density
    keep = rng.choice(rows * cols, size=3, replace=False)
    walls.ravel()[keep] = False
    walls = _join_components(walls)
    return walls, {}, [f'wall density {walls.mean():.3f}']


CAVE_FILL = 0.45          # initial wall fraction
CAVE_STEPS = 4            # smoothing steps: wall if >= 5 of 8 neighbours are (4 if it is one)
CAVE_MIN_OPEN = 0.25      # the kept cave must cover at least this fraction of the grid
CAVE_TRIES = 32           # small grids fill in often: a 5x5 try reaches CAVE_MIN_OPEN 7 % of the time


def _smooth(walls: np.ndarray) -> np.ndarray:
    """One cellular-automaton step (cells beyond the grid edge count as wall)."""
    pad = np.ones((walls.shape[0] + 2, walls.shape[1] + 2), dtype=np.int8)
    pad[1:-1, 1:-1] = walls
    rows, cols = walls.shape
    count = sum(pad[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
                for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc)
    return (count >= 5) | (walls & (count >= 4))


def _cave(rng, rows, cols, fill):
    """A smoothed random fill with only its largest open region left open."""
    walls = rng.random((rows, cols)) < fill
    for _ in range(CAVE_STEPS):
        walls = _smooth(walls)
    labels, sizes = components(~walls)
    if not sizes:
        return walls
    return labels != int(np.argmax(sizes))


def _build_caves(rng, rows, cols, density):
    """The first of CAVE_TRIES caves (from the one generator, so still one per seed) whose
    open region covers CAVE_MIN_OPEN of the grid; failing that, the biggest one, and a
    field of the same seed stream if even that leaves fewer than three open cells."""
    best = None
    for attempt in range(1, CAVE_TRIES + 1):
        walls = _cave(rng, rows, cols, CAVE_FILL)
        if best is None or (~walls).sum() > (~best).sum():
            best, best_try = walls, attempt
        if (~walls).mean() >= CAVE_MIN_OPEN:
            break
    if (~best).sum() < 3:
        walls, _, _ = _build_field(rng, rows, cols, DEFAULT_DENSITY)
        return walls, {}, ['no cave opened: an open field instead']
    return best, {}, [f'cave of {int((~best).sum())} open cells (try {best_try} of {CAVE_TRIES})']


# ======================================================================================
# corridors: rooms placed at random, joined by one-cell corridors
# ======================================================================================

CORRIDOR_ROOM_SIDE = (2, 8)     # room sides drawn from 2 to min(8, a third of the grid side)
CORRIDOR_ROOM_AREA = 0.35       # rooms are placed until they cover this share of the grid
CORRIDOR_TRIES = 200            # placements tried (one that touches a room is dropped)
CORRIDOR_LOOPS = 0.25           # share of the rooms joined once more, to their nearest other


def _place_rooms(rng, rows, cols) -> list:
    """Rooms (r, c, h, w) of random sides at random places, each with at least one wall
    cell between it and every other room, until CORRIDOR_ROOM_AREA of the grid is room or
    CORRIDOR_TRIES placements were tried."""
    lo = CORRIDOR_ROOM_SIDE[0]
    hi_r = max(lo, min(CORRIDOR_ROOM_SIDE[1], rows // 3))
    hi_c = max(lo, min(CORRIDOR_ROOM_SIDE[1], cols // 3))
    taken = np.zeros((rows, cols), dtype=bool)
    rooms, area = [], 0
    for _ in range(CORRIDOR_TRIES):
        h, w = int(rng.integers(lo, hi_r + 1)), int(rng.integers(lo, hi_c + 1))
        r, c = int(rng.integers(rows - h + 1)), int(rng.integers(cols - w + 1))
        if taken[max(r - 1, 0):r + h + 1, max(c - 1, 0):c + w + 1].any():
            continue
        taken[r:r + h, c:c + w] = True
        rooms.append((r, c, h, w))
        area += h * w
        if area >= CORRIDOR_ROOM_AREA * rows * cols:
            break
    return rooms


def _room_links(rng, centres) -> list:
    """Pairs of rooms to join: a minimum spanning tree of the room centres (Manhattan
    distance, grown from room 0), then CORRIDOR_LOOPS of the rooms joined to the nearest
    room they are not joined to yet."""
    n = len(centres)
    dist = np.abs(centres[:, None, :] - centres[None, :, :]).sum(-1)
    links, inside = set(), {0}
    while len(inside) < n:
        a, b = min(((a, b) for a in inside for b in range(n) if b not in inside),
                   key=lambda ab: dist[ab])
        links.add((min(a, b), max(a, b)))
        inside.add(b)
    extra = rng.permutation(n)[:int(round(CORRIDOR_LOOPS * n))].tolist() if n > 2 else []
    for a in extra:
        others = [b for b in np.argsort(dist[a], kind='stable').tolist()
                  if b != a and (min(a, b), max(a, b)) not in links]
        if others:
            links.add((min(a, others[0]), max(a, others[0])))
    return sorted(links)


def _carve_corridor(walls, rng, a, b):
    """A one-cell corridor from a random cell of room ``a`` to one of room ``b``: straight
    along one axis, then along the other (which one first drawn at random)."""
    (ra, ca, ha, wa), (rb, cb, hb, wb) = a, b
    r0, c0 = ra + int(rng.integers(ha)), ca + int(rng.integers(wa))
    r1, c1 = rb + int(rng.integers(hb)), cb + int(rng.integers(wb))
    if rng.random() < 0.5:
        walls[min(r0, r1):max(r0, r1) + 1, c0] = False
        walls[r1, min(c0, c1):max(c0, c1) + 1] = False
    else:
        walls[r0, min(c0, c1):max(c0, c1) + 1] = False
        walls[min(r0, r1):max(r0, r1) + 1, c1] = False


def _build_corridors(rng, rows, cols, density):
    """Rooms placed at random (_place_rooms), joined by one-cell corridors along the links
    of _room_links; the free space is one component, as the links span the rooms."""
    rooms = _place_rooms(rng, rows, cols)
    walls = np.ones((rows, cols), dtype=bool)
    for r, c, h, w in rooms:
        walls[r:r + h, c:c + w] = False
    centres = np.array([(r + h / 2, c + w / 2) for r, c, h, w in rooms])
    links = _room_links(rng, centres)
    for i, j in links:
        _carve_corridor(walls, rng, rooms[i], rooms[j])
    return walls, {}, [f'{len(rooms)} rooms, {len(links)} corridors']


BUILDERS = {'rooms': _build_rooms, 'labyrinth': _build_labyrinth, 'braid': _build_braid,
            'field': _build_field, 'caves': _build_caves, 'corridors': _build_corridors}
