"""The maze world: text format, touch sensors, rooms, doors, the object graph, BFS.

Paper section 3 (Fig. 1): a 10x20 grid, walls, eight objects (home h, key k,
treasure t, doors a-e) and four touch sensors per cell (Eq. 15: g = [E, S, N, W]).

Maze text format: one grid row per line; ``#`` wall, ``.`` free, one lowercase letter
per object; lines starting with ``;`` are comments. A comment ``; object NAME at ROW COL``
is a legend line: it puts an object with a longer name (``door12``, ``charger``: a
lowercase letter, then lowercase letters, digits or ``_``) on that free cell, so a maze
holds more than 26 objects. The grid boundary is an implicit
wall. An object standing in a one-cell gap of a wall (walls on two opposite sides,
free cells on the other two) is a door; it belongs to both rooms it joins.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .paths import bfs, flat_bfs, flat_components, flat_index, pad, unpad

# Touch sensor / move order of Eq. 15.
MOVES = ('E', 'S', 'N', 'W')
DELTAS = {'E': (0, 1), 'S': (1, 0), 'N': (-1, 0), 'W': (0, -1)}
OBJECT_NAMES = {'h': 'home', 'k': 'key', 't': 'treasure'}


# (dr, dc) of each move in MOVES order.
_MOVE_DELTAS = tuple(DELTAS[m] for m in MOVES)


def _padded(mask: np.ndarray) -> list:
    """A 2-D bool mask framed by one False cell on every side, flattened row-major to a
    list (paths.pad): cell (r, c) is index (r + 1) * (cols + 2) + c + 1 and its four
    neighbours are +-1 and +-(cols + 2), never wrapping around a row."""
    return pad(np.asarray(mask, dtype=bool))


_flat_bfs = flat_bfs        # the name other modules knew


class MazeError(ValueError):
    """A maze (file, generator parameter or edit) is malformed; the message says how."""


def object_long_name(name: str) -> str:
    """'h' -> 'home'; other letters -> 'door_<x>'; a longer name is its own long name."""
    if len(name) > 1:
        return name
    return OBJECT_NAMES.get(name, f'door_{name}')


def is_object_name(name) -> bool:
    """An object name: one lowercase letter (the grid's own marks), or a longer name that
    starts with one and goes on in lowercase letters, digits and '_' (legend objects)."""
    if not isinstance(name, str) or not name or not (name[0].isalpha() and name[0].islower()):
        return False
    return all((ch.isalnum() and not ch.isupper()) or ch == '_' for ch in name[1:])


@dataclass
class Maze:
    """A grid maze with named objects. ``walls[r, c]`` is True for a wall cell."""

    walls: np.ndarray
    objects: dict[str, tuple[int, int]]
    comments: list[str] = field(default_factory=list)
    closed_doors: set[str] = field(default_factory=set)

    def __post_init__(self):
        self.walls = np.asarray(self.walls, dtype=bool)
        if self.walls.ndim != 2 or self.walls.size == 0:
            raise MazeError('maze grid must be a non-empty 2-D array')
        if 'h' not in self.objects:
            raise MazeError('maze has no home object "h"')
        for name, (r, c) in self.objects.items():
            if not is_object_name(name):
                raise MazeError(f'object name {name!r} must be a lowercase letter, optionally '
                                'followed by lowercase letters, digits or "_"')
            if not self.in_bounds(r, c):
                raise MazeError(f'object {name!r} at ({r}, {c}) is outside the {self.shape} grid')
            if self.walls[r, c]:
                raise MazeError(f'object {name!r} at ({r}, {c}) stands on a wall')
        for name, cell in self.objects.items():
            if not any(self.is_free(r, c) for r, c in self.neighbours(cell)):
                raise MazeError(f'object {name!r} at {cell} is walled in: no free neighbour')
        self._analyse()

    # --- geometry ---------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.walls.shape

    @property
    def rows(self) -> int:
        return self.walls.shape[0]

    @property
    def cols(self) -> int:
        return self.walls.shape[1]

    def in_bounds(self, r: int, c: int) -> bool:
        return 0 <= r < self.rows and 0 <= c < self.cols

    def is_free(self, r: int, c: int) -> bool:
        """Free to stand on: inside the grid, not a wall, not a closed door."""
        rows, cols = self.walls.shape
        if not (0 <= r < rows and 0 <= c < cols) or self.walls[r, c]:
            return False
        if not self.closed_doors:
            return True
        return not any(self.objects[d] == (r, c) for d in self.closed_doors)

    def neighbours(self, cell):
        r, c = cell
        return [(r + dr, c + dc) for dr, dc in DELTAS.values()]

    def touch(self, cell) -> np.ndarray:
        """Touch sensors g = [E, S, N, W] at ``cell`` (Eq. 15): 1 if that move is open, 0 at a wall."""
        r, c = cell
        free = self.is_free
        return np.array([free(r + dr, c + dc) for dr, dc in _MOVE_DELTAS], dtype=np.int8)

    def touch_all(self) -> np.ndarray:
        """Touch sensors for every cell, shape (rows, cols, 4) in [E, S, N, W] order."""
        free = np.zeros((self.rows + 2, self.cols + 2), dtype=bool)
        free[1:-1, 1:-1] = ~self.walls
        for d in self.closed_doors:
            r, c = self.objects[d]
            free[r + 1, c + 1] = False
        out = np.zeros((self.rows, self.cols, 4), dtype=np.int8)
        for i, m in enumerate(MOVES):
            dr, dc = DELTAS[m]
            out[..., i] = free[1 + dr:1 + dr + self.rows, 1 + dc:1 + dc + self.cols]
        return out

    def move(self, cell, move: str):
        """The cell reached by ``move`` from ``cell``; raises MazeError on a wall."""
        if move not in DELTAS:
            raise MazeError(f'unknown move {move!r}: expected one of {MOVES}')
        r, c = cell
        dr, dc = DELTAS[move]
        if not self.is_free(r + dr, c + dc):
            raise MazeError(f'move {move} from ({r}, {c}) runs into a wall')
        return (r + dr, c + dc)

    # --- rooms, doors and the object graph -------------------------------------
    def _analyse(self):
        """Classify doors, label rooms and derive the line-of-sight object graph."""
        self.doors = []
        for name, (r, c) in sorted(self.objects.items()):
            ns_blocked = not self._open(r - 1, c) and not self._open(r + 1, c)
            ew_blocked = not self._open(r, c - 1) and not self._open(r, c + 1)
            ns_open = self._open(r - 1, c) and self._open(r + 1, c)
            ew_open = self._open(r, c - 1) and self._open(r, c + 1)
            if (ns_blocked and ew_open) or (ew_blocked and ns_open):
                self.doors.append(name)
        # Rooms: connected open non-door cells, labelled in row-major order of their first
        # cell (a flood fill on the flat padded grid, see paths.flat_components).
        width = self.cols + 2
        open_ = _padded(~self.walls)
        for d in self.doors:
            open_[flat_index(self.objects[d], width)] = False
        label, sizes = flat_components(open_, width)
        self.room_of = unpad(label, self.shape, int)
        self.n_rooms = len(sizes)
        self.object_rooms = {}
        for name, cell in self.objects.items():
            if name in self.doors:
                rooms = {int(self.room_of[n]) for n in self.neighbours(cell)
                         if self.in_bounds(*n) and self.room_of[n] >= 0}
            else:
                rooms = {int(self.room_of[cell])}
            self.object_rooms[name] = rooms
        names = self.object_names
        self.edges = []
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if any(self._sees(a, b, room) for room in self.object_rooms[a] & self.object_rooms[b]):
                    self.edges.append((a, b))

    def in_one_wall(self, a: str, b: str) -> bool:
        """Doors a and b are gaps of one straight wall: both in a vertical wall in the same
        column (or a horizontal one in the same row) with only wall and doors between them.
        Such doors look out of their gaps, never at each other (see _sees)."""
        if a not in self.doors or b not in self.doors:
            return False
        (ra, ca), (rb, cb) = self.objects[a], self.objects[b]
        vertical = [not self._open(r - 1, c) for r, c in ((ra, ca), (rb, cb))]
        if vertical[0] != vertical[1] or (ca != cb if vertical[0] else ra != rb):
            return False
        doors = {self.objects[d] for d in self.doors}
        between = ([(r, ca) for r in range(min(ra, rb) + 1, max(ra, rb))] if vertical[0]
                   else [(ra, c) for c in range(min(ca, cb) + 1, max(ca, cb))])
        return all(self.walls[cell] or cell in doors for cell in between)

    def _open(self, r, c) -> bool:
        rows, cols = self.walls.shape
        return 0 <= r < rows and 0 <= c < cols and not self.walls[r, c]

    def _viewpoint(self, name, room):
        """Where ``name`` is seen from inside ``room``: a door's room-side neighbour, else its cell."""
        cell = self.objects[name]
        if name not in self.doors:
            return cell
        for n in self.neighbours(cell):
            if self.in_bounds(*n) and self.room_of[n] == room:
                return n
        return cell

    def _in_front(self, door, other, room) -> bool:
        """A door looks only into the half-plane of ``room`` in front of its gap."""
        (r, c), (vr, vc) = self.objects[door], self._viewpoint(door, room)
        orr, occ = self.objects[other]
        if vr == r:  # gap in a vertical wall: the room lies east or west of the wall column
            return (occ - c) * (vc - c) > 0
        return (orr - r) * (vr - r) > 0

    def _sees(self, a, b, room) -> bool:
        """Line of sight between objects a and b within a shared room.

        Two doors in the same straight wall do not see each other (each looks out of its
        gap), which gives the paper's object graph of 13 edges; otherwise the segment
        between their room-side viewpoints must cross no wall.
        """
        for door, other in ((a, b), (b, a)):
            if door in self.doors and not self._in_front(door, other, room):
                return False
        (r0, c0), (r1, c1) = self._viewpoint(a, room), self._viewpoint(b, room)
        steps = max(abs(r1 - r0), abs(c1 - c0)) * 2
        for i in range(1, steps):
            s = i / steps
            rr, cc = int(round(r0 + (r1 - r0) * s)), int(round(c0 + (c1 - c0) * s))
            if not self._open(rr, cc):
                return False
        return True

    @property
    def object_names(self) -> list[str]:
        """Object letters in a fixed order (sorted) — the node order of the object CML."""
        return sorted(self.objects)

    def object_at(self, cell) -> str | None:
        for name, pos in self.objects.items():
            if pos == tuple(cell):
                return name
        return None

    # --- edits -----------------------------------------------------------------
    def close_door(self, name: str):
        if name not in self.objects:
            raise MazeError(f'unknown object {name!r}: known are {self.object_names}')
        if name not in self.doors:
            raise MazeError(f'object {name!r} is not a door: doors are {self.doors}')
        self.closed_doors.add(name)

    def open_door(self, name: str):
        if name not in self.doors:
            raise MazeError(f'{name!r} is not a door: doors are {self.doors}')
        self.closed_doors.discard(name)

    def move_object(self, name: str, cell):
        """Move a (non-door) object to a free cell, re-deriving rooms and the object graph."""
        if name not in self.objects:
            raise MazeError(f'unknown object {name!r}: known are {self.object_names}')
        r, c = int(cell[0]), int(cell[1])
        if not self.in_bounds(r, c) or self.walls[r, c]:
            raise MazeError(f'cannot move {name!r} to ({r}, {c}): not a free cell')
        other = self.object_at((r, c))
        if other is not None and other != name:
            raise MazeError(f'cannot move {name!r} to ({r}, {c}): {other!r} is already there')
        old = self.objects[name]
        self.objects[name] = (r, c)
        try:
            self._analyse()
        except MazeError:
            self.objects[name] = old
            self._analyse()
            raise

    # --- search ----------------------------------------------------------------
    def _free_flat(self) -> list:
        """The cells one can stand on (no wall, no closed door) as a padded flat grid."""
        width = self.cols + 2
        free = _padded(~self.walls)
        for d in self.closed_doors:
            free[flat_index(self.objects[d], width)] = False
        return free

    def bfs_distances(self, start) -> np.ndarray:
        """Grid BFS distances from ``start`` over free cells (-1 where unreachable)."""
        r0, c0 = start
        if not self.in_bounds(r0, c0):
            return self._bfs_distances_cells(start)
        width = self.cols + 2
        return unpad(flat_bfs(self._free_flat(), flat_index(start, width), width), self.shape, int)

    def _bfs_distances_cells(self, start) -> np.ndarray:
        """bfs_distances cell by cell over ``is_free`` (for starts outside the grid, and for
        subclasses whose free cells are more than walls and closed doors say)."""
        dist = -np.ones(self.shape, dtype=int)
        dist[start] = 0          # numpy wraps a negative index: that cell counts as reached
        hops = bfs([tuple(start)], lambda cell: [n for n in self.neighbours(cell)
                                                 if self.is_free(*n) and dist[n] < 0])
        for cell, d in hops.items():
            dist[cell] = d
        return dist

    def optimal_moves(self, start, goal_cells) -> int | None:
        """BFS-optimal number of moves visiting ``goal_cells`` in order from ``start``."""
        goal_cells = list(goal_cells)
        cells = [tuple(start)] + [tuple(g) for g in goal_cells]
        if all(len(c) == 2 and self.in_bounds(*c) for c in cells):
            # One free mask, and each BFS stops as soon as it reaches its goal.
            width = self.cols + 2
            free = self._free_flat()
            flat = [flat_index(c, width) for c in cells]
            total = 0
            for here, goal in zip(flat, flat[1:]):
                d = flat_bfs(free, here, width, goal)[goal]
                if d < 0:
                    return None
                total += d
            return total
        total, here = 0, tuple(start)
        for goal in goal_cells:
            d = self.bfs_distances(here)[goal]
            if d < 0:
                return None
            total += int(d)
            here = tuple(goal)
        return total

    def room_distance(self, a: str, b: str) -> int | None:
        """Grid distance between objects a and b through a room they share (the object-graph
        edge weight): BFS over that room's cells plus the two object cells."""
        best = None
        width = self.cols + 2
        start, goal = flat_index(self.objects[a], width), flat_index(self.objects[b], width)
        for room in self.object_rooms[a] & self.object_rooms[b]:
            allowed = (self.room_of == room) & ~self.walls   # room cells are open anyway
            for name in (a, b):
                allowed[self.objects[name]] = not self.walls[self.objects[name]]
            dist = flat_bfs(_padded(allowed), start, width, goal)[goal]
            if dist >= 0 and (best is None or dist < best):
                best = dist
        return best

    def copy(self) -> 'Maze':
        return Maze(self.walls.copy(), dict(self.objects), list(self.comments),
                    set(self.closed_doors))

    # --- text ------------------------------------------------------------------
    def to_text(self, path=None, robot=None, marks=None, legend: bool = True) -> str:
        """Render as the text format; optionally draw a path ('*'), other cells (``marks``:
        cell -> character) and the robot ('@'). Objects with longer names stand on '.' in
        the grid and get a legend line each (``legend``), so the text parses back."""
        grid = [['#' if w else '.' for w in row] for row in self.walls]
        for r, c in (path or []):
            grid[r][c] = '*'
        for (r, c), ch in (marks or {}).items():
            grid[r][c] = ch
        for name, (r, c) in self.objects.items():
            if len(name) == 1:
                grid[r][c] = name.upper() if name in self.closed_doors else name
            elif not legend:
                grid[r][c] = '&'
        if robot is not None:
            grid[robot[0]][robot[1]] = '@'
        lines = [''.join(row) for row in grid]
        if legend:
            lines += [f'; object {n} at {r} {c}' for n, (r, c) in sorted(self.objects.items())
                      if len(n) > 1]
        return '\n'.join(lines)


def parse_maze(text: str, source: str = '<string>') -> Maze:
    """Parse the maze text format, raising MazeError that names the line and problem."""
    rows, comments, objects, legend = [], [], {}, []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip('\r\n').rstrip()
        if not line:
            continue
        if line.startswith(';'):
            comments.append(line[1:].strip())
            if comments[-1].split()[:1] == ['object']:
                legend.append((lineno, comments[-1]))
            continue
        row = []
        for col, ch in enumerate(line):
            if ch == '#':
                row.append(True)
            elif ch == '.':
                row.append(False)
            elif ch.isalpha() and ch.islower():
                if ch in objects:
                    r0, c0 = objects[ch]
                    raise MazeError(f'{source}:{lineno}: object {ch!r} appears twice '
                                    f'(also at row {r0}, col {c0})')
                objects[ch] = (len(rows), col)
                row.append(False)
            else:
                raise MazeError(f'{source}:{lineno}:{col + 1}: unknown character {ch!r} '
                                "(use '#' wall, '.' free, or one lowercase letter per object)")
        if rows and len(row) != len(rows[0]):
            raise MazeError(f'{source}:{lineno}: ragged row of length {len(row)}, '
                            f'expected {len(rows[0])}')
        rows.append(row)
    if not rows:
        raise MazeError(f'{source}: no grid rows')
    for lineno, entry in legend:
        _place_legend_object(entry, objects, rows, f'{source}:{lineno}')
    try:
        return Maze(np.array(rows, dtype=bool), objects, comments)
    except MazeError as err:
        raise MazeError(f'{source}: {err}') from None


def _place_legend_object(entry: str, objects: dict, rows: list, where: str):
    """A legend line 'object NAME at ROW COL' puts the object NAME on that free cell."""
    parts = entry.split()
    if len(parts) != 5 or parts[2] != 'at':
        raise MazeError(f"{where}: legend line must read '; object NAME at ROW COL', got {entry!r}")
    name = parts[1]
    if not is_object_name(name):
        raise MazeError(f'{where}: object name {name!r} must be a lowercase letter, optionally '
                        'followed by lowercase letters, digits or "_"')
    try:
        r, c = int(parts[3]), int(parts[4])
    except ValueError:
        raise MazeError(f'{where}: ROW and COL of {name!r} must be integers, got {entry!r}') from None
    if name in objects:
        raise MazeError(f'{where}: object {name!r} appears twice (also at row {objects[name][0]}, '
                        f'col {objects[name][1]})')
    if not (0 <= r < len(rows) and 0 <= c < len(rows[0])):
        raise MazeError(f'{where}: object {name!r} at ({r}, {c}) is not in the '
                        f'{len(rows)}x{len(rows[0])} grid')
    if rows[r][c]:
        raise MazeError(f'{where}: object {name!r} at ({r}, {c}) stands on a wall')
    other = next((n for n, cell in objects.items() if cell == (r, c)), None)
    if other is not None:
        raise MazeError(f'{where}: object {name!r} at ({r}, {c}) is where {other!r} stands')
    objects[name] = (r, c)


def load_maze(path) -> Maze:
    """Read a maze text file (see module docstring for the format)."""
    try:
        with open(path, encoding='utf-8') as fh:
            text = fh.read()
    except OSError as err:
        raise MazeError(f'cannot read maze file {path}: {err.strerror}') from None
    except UnicodeDecodeError:
        raise MazeError(f'maze file {path} is not UTF-8 text') from None
    return parse_maze(text, source=str(path))


def generate_paper_maze(seed: int | np.random.Generator, rows: int = 10, cols: int = 20,
                        layout_seed: int | None = None) -> Maze:
    """A paper-class maze (Fig. 1a): four rectangular rooms and five doors.

    Left room holds h and k; a vertical wall with doors a (to the upper middle room) and
    b (to the lower middle room); the middle rooms are split by a horizontal wall with
    door c; a second vertical wall has doors e (upper) and d (lower) into the right room,
    which holds t. Wall columns/rows and door cells come from ``layout_seed`` (or the main
    generator if None); object cells from ``seed``.
    """
    if rows < 7 or cols < 9:
        raise MazeError(f'paper-class maze needs at least 7 rows and 9 columns, got {rows}x{cols}')
    rng = np.random.default_rng(seed) if not isinstance(seed, np.random.Generator) else seed
    lrng = rng if layout_seed is None else np.random.default_rng(layout_seed)
    w1 = int(lrng.integers(2, cols // 2 - 2 + 1))  # left vertical wall column
    w2 = int(lrng.integers(max(w1 + 3, cols // 2 + 1), cols - 2))  # right vertical wall
    hr = int(lrng.integers(2, rows - 2))  # horizontal wall row in the middle
    walls = np.zeros((rows, cols), dtype=bool)
    walls[:, w1] = True
    walls[:, w2] = True
    walls[hr, w1 + 1:w2] = True
    objects = {
        'a': (int(lrng.integers(0, hr)), w1),
        'b': (int(lrng.integers(hr + 1, rows)), w1),
        'c': (hr, int(lrng.integers(w1 + 1, w2))),
        'e': (int(lrng.integers(0, hr)), w2),
        'd': (int(lrng.integers(hr + 1, rows)), w2),
    }
    for name, (r, c) in objects.items():
        walls[r, c] = False
    left = [(r, c) for r in range(rows) for c in range(w1)]
    right = [(r, c) for r in range(rows) for c in range(w2 + 1, cols)]
    hk = rng.choice(len(left), size=2, replace=False)
    objects['h'] = left[int(hk[0])]
    objects['k'] = left[int(hk[1])]
    objects['t'] = right[int(rng.integers(len(right)))]
    return Maze(walls, objects, comments=[f'paper-class maze, seed={seed if isinstance(seed, int) else "rng"}'])
