"""Grid conversion: a Minigrid grid -> the core :class:`Maze` and the task's objects.

``MinigridWorld.from_env`` reads ``env.unwrapped.grid`` and builds a :class:`MinigridMaze`:

* walls: Minigrid walls and lava (lava is never entered), and every cell the agent
  cannot reach from its start;
* objects: lowercase letters, ``h`` for the agent's start, one letter per door, per
  doorway (a one-cell gap in a wall with no Minigrid door in it, e.g. FourRooms) and per
  object the mission needs (goal squares, the objects named by a BabyAI mission, keys of
  locked doors). ``world.info[letter]`` says what it is (type, colour, state);
* obstacles: every other Minigrid object (distractor balls/boxes/keys, goal squares that
  are not the target). They take part in the room analysis (a door blocked on one side by
  a ball is a dead end, a room split by boxes is two rooms) but not in the line of sight;
  the touch sensors report them as blocked;
* the object graph, rooms and edge weights come from the core (doors in one-cell wall
  gaps join rooms: Minigrid doors are exactly that).
"""
from __future__ import annotations

import string
from dataclasses import dataclass, field

import numpy as np

from ..core.episode import adjacent as _adjacent
from ..core.kinds import CYRILLIC_LETTERS, GREEK_LETTERS
from ..core.paths import bfs, grid_components, grid_distances
from ..core.world import DELTAS, Maze, MazeError
from .minigrid_clearing import blocker_route, cramped, key_boxes, movable, place_blocker
from .minigrid_env import DIR_DELTA, MinigridError
from .minigrid_mission import Clause, ObjDesc, parse_mission

@dataclass(frozen=True)
class ObjInfo:
    """What a maze letter stands for in the Minigrid grid."""
    letter: str
    kind: str                 # start, door, doorway, goal, key, ball, box
    color: str | None
    cell: tuple[int, int]     # (row, col) = (y, x)
    locked: bool = False      # a door locked at the start
    closed: bool = False      # a door closed (or locked) at the start
    start: bool = False       # the agent starts on this cell
    holds: str | None = None  # what a box holds, e.g. 'purple key'

    @property
    def label(self) -> str:
        if self.kind == 'start':
            return 'start'
        if self.kind == 'doorway':
            return 'doorway'
        name = f'{self.color} {self.kind}' if self.color else self.kind
        return name + (' (locked)' if self.locked else '')


@dataclass
class MinigridMaze(Maze):
    """The core Maze plus what Minigrid adds: obstacles and cells you cannot stand on.

    ``walls`` are the Minigrid walls, lava and the cells the agent cannot reach, so the
    core's doors (objects in one-cell wall gaps) and rooms are the Minigrid ones.
    ``obstacles`` (bool, maze shape) are Minigrid objects that are not maze objects
    (distractors): they are not walls for the room analysis (a ball next to a wall does
    not make a door) but in-room distances go around them, so an edge whose room they
    cut (a door blocked on one side by a box) is dropped. ``blocked`` holds object
    cells that cannot be entered now (closed doors, keys, balls, boxes). The touch
    sensors read obstacles and blocked cells as walls.
    """

    obstacles: np.ndarray | None = None
    blocked: set = field(default_factory=set)

    def __post_init__(self):
        shape = np.shape(self.walls)
        obstacles = (np.zeros(shape, dtype=bool) if self.obstacles is None
                     else np.asarray(self.obstacles, dtype=bool))
        # The core's checks (no object walled in) see no obstacles: they can be moved away
        # (a door between two boxes); the analysis sees them (set at its start).
        self.obstacles, self._pending = np.zeros(shape, dtype=bool), obstacles
        super().__post_init__()

    def _analyse(self):
        if self._pending is not None:
            self.obstacles, self._pending = self._pending, None
        super()._analyse()
        # Keep the line-of-sight edges whose room really connects the pair around the
        # obstacles, and add objects side by side: the core misses those when both sit in
        # a one-wide corridor (each is then a "door", and two doors side by side share no
        # room; their edge weight falls back to 1, their true distance).
        edges = [(a, b) for a, b in self.edges if self.room_distance(a, b) is not None]
        have = set(edges)
        names = self.object_names
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if (a, b) not in have and _adjacent(self.objects[a], self.objects[b]):
                    edges.append((a, b))
                    have.add((a, b))
        # A door in a wall next to a corner can be out of sight of an object in its own
        # room (GoToDoor: start in a corner, door in the side wall): objects that share a
        # room are joined when the room connects them, so that no other door has to be
        # passed (toggled) on the way.
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pair = (a, b)
                if pair in have or not (self.object_rooms[a] & self.object_rooms[b]):
                    continue
                if self.room_distance(a, b) is not None:
                    edges.append(pair)
                    have.add(pair)
        # Line of sight can leave a non-convex room (an L-shaped region, a room around a
        # lava strip) in pieces: join its pieces by their nearest pair of objects.
        for room in range(self.n_rooms):
            members = [n for n in names if room in self.object_rooms[n]]
            comp = {n: n for n in members}

            def find(n):
                while comp[n] != n:
                    n = comp[n]
                return n

            for a, b in edges:
                if a in comp and b in comp:
                    comp[find(a)] = find(b)
            while len({find(n) for n in members}) > 1:
                best = None
                for i, a in enumerate(members):
                    for b in members[i + 1:]:
                        if find(a) != find(b):
                            dist = self.room_distance(a, b)
                            if dist is not None and (best is None or dist < best[0]):
                                best = (dist, a, b)
                if best is None:
                    break
                _, a, b = best
                edges.append((a, b))
                comp[find(a)] = find(b)
        self.edges = edges

    def room_distance(self, a: str, b: str) -> int | None:
        """Grid distance a -> b inside a room they share, around the obstacles."""
        best = None
        start, goal = self.objects[a], self.objects[b]
        for room in self.object_rooms[a] & self.object_rooms[b]:
            allowed = (self.room_of == room) & ~self.obstacles & ~self.walls
            allowed[start] = allowed[goal] = True
            dist = int(grid_distances(allowed, start, goal)[goal])
            if dist >= 0 and (best is None or dist < best):
                best = dist
        return best

    def is_free(self, r: int, c: int) -> bool:
        return (super().is_free(r, c) and not self.obstacles[r, c]
                and (r, c) not in self.blocked)

    def touch_all(self) -> np.ndarray:
        out = np.zeros((self.rows, self.cols, 4), dtype=np.int8)
        for r in range(self.rows):
            for c in range(self.cols):
                out[r, c] = self.touch((r, c))
        return out

    def bfs_distances(self, start) -> np.ndarray:
        """Grid BFS over the cells you can stand on now (this class's is_free)."""
        return self._bfs_distances_cells(tuple(start))

    def copy(self) -> 'MinigridMaze':
        return MinigridMaze(self.walls.copy(), dict(self.objects), list(self.comments),
                            set(self.closed_doors), self.obstacles.copy(), set(self.blocked))


def fits(obj, desc) -> bool:
    """Does a Minigrid object fit a description's type and colour?"""
    return ((desc.type is None or obj.type == desc.type)
            and (desc.color is None or obj.color == desc.color))


def _in_hallway(u, cell) -> bool:
    """A cell of a one-wide corridor: walls on two opposite sides."""
    r, c = cell

    def wall(y, x):
        if not (0 <= y < u.grid.height and 0 <= x < u.grid.width):
            return True
        obj = u.grid.get(x, y)
        return obj is not None and obj.type == 'wall'

    return (wall(r - 1, c) and wall(r + 1, c)) or (wall(r, c - 1) and wall(r, c + 1))


def _matching(u, items, desc) -> list:
    """"The matching object": the movable objects that share type and colour with another
    reachable object, the cue (observe the cue, then choose the one it names); with
    ``loc`` 'hallway', those of them in a one-wide corridor, the cue being elsewhere."""
    movable_cells = [c for c, o in sorted(items.items())
                     if o.type in ('ball', 'box', 'key') and fits(o, desc)]
    out = []
    for cell in movable_cells:
        obj = items[cell]
        cues = [c for c in movable_cells if c != cell and items[c].type == obj.type
                and items[c].color == obj.color]
        if desc.loc == 'hallway':
            cues = [c for c in cues if not _in_hallway(u, c)]
            if not _in_hallway(u, cell):
                continue
        if cues:
            out.append(cell)
    return out


MAX_OBJECTS = 26          # candidates of the mission's clauses are pruned to fit this many
# Object names: single lowercase letters (h is the start), Latin, then Greek and Cyrillic as
# the core's generated mazes name their doors, so a grid with many doors and keys fits.
OBJECT_LETTERS = [ch for ch in string.ascii_lowercase if ch != 'h'] + GREEK_LETTERS + CYRILLIC_LETTERS


@dataclass
class MinigridWorld:
    """A Minigrid grid as a core maze plus the task the mission asks for."""

    maze: MinigridMaze
    info: dict                     # letter -> ObjInfo
    start: tuple                   # (row, col)
    start_dir: int
    clauses: list                  # the mission's ordered Clauses
    candidates: list               # per clause: the letters that satisfy it
    mission: str
    pruned: int = 0                # candidates dropped for want of letters
    blockers: dict = field(default_factory=dict)   # letter -> letters in the way to it
    spot_of: dict = field(default_factory=dict)    # blocker letter -> where to put it down
    order: list = field(default_factory=list)      # per clause: its place in the mission
    pose: tuple | None = None      # ((row, col), dir) "on your left" is relative to
    matched: dict = field(default_factory=dict)    # clause -> ids of the objects it named
    held: str | None = None        # what the agent carries when read, e.g. 'purple key'
    causal: object = None          # core.causal.CausalMemory: which key opens which door
                                   # is learned; None: a key opens the doors of its colour

    @property
    def letters(self):
        return sorted(self.info)

    def letter_at(self, cell) -> str | None:
        for letter, inf in self.info.items():
            if inf.cell == tuple(cell):
                return letter
        return None

    def doors(self, locked: bool | None = None):
        return [n for n, i in sorted(self.info.items()) if i.kind == 'door'
                and (locked is None or i.locked == locked)]

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_env(cls, env, idle=frozenset(), skip: int = 0,
                 first: 'MinigridWorld | None' = None, causal=None) -> 'MinigridWorld':
        """Read the current state of a Minigrid env into a maze and a task.
        ``idle``: cells of keys / boxes the goal sequence does not use; they are obstacles,
        never maze objects (C_O then plans no route past them). ``skip``: the mission's
        first clauses already done (a task read again mid-episode). ``first``: the world
        read when the mission was given: a clause with a location ("the key on your left")
        names the objects it named then, wherever they are now (BabyAI's verifier tracks
        them so); default: locations as seen from where the agent stands now. ``causal``:
        a CausalMemory (default ``first``'s): every key may open a locked door, the
        memory says which (else a key opens the doors of its colour)."""
        u = getattr(env, 'unwrapped', env)
        walls, items, start = cls._read(u)
        start_dir = int(u.agent_dir)
        locked_colors = {o.color for o in items.values() if o.type == 'door' and o.is_locked}
        reach = cls._reach(walls, items, start)
        walls |= ~reach
        items = {c: o for c, o in items.items() if reach[c]}

        # The task: BabyAI clauses, else the goal square(s).
        mission = str(getattr(u, 'mission', '') or '')
        pose = first.pose if first else (start, start_dir)
        tracked = first.matched if first else None
        clauses, cand_cells, order = cls._task(u, items, mission, pose, skip, tracked)
        cand_cells = [[c for c in cells if c not in idle] or cells for cells in cand_cells]

        # Which objects become maze objects: doors, doorways, the start, keys of locked
        # doors (or the boxes that hold them), the objects the mission names, and what is in
        # the way of them with a spot to put it down.
        causal = causal if causal is not None else (first.causal if first else None)
        if causal is not None and locked_colors:     # which key opens them is learned
            locked_colors = {o.color for o in items.values() if o.type == 'key'} | {
                o.contains.color for o in items.values() if o.type == 'box'
                and o.contains is not None and o.contains.type == 'key'}
        keys = {c for c, o in items.items()
                if o.type == 'key' and o.color in locked_colors and c not in idle}
        boxes = key_boxes(items, locked_colors - {items[c].color for c in keys}) - set(idle)
        doors = {c for c, o in items.items() if o.type == 'door'}
        doorways = cls._doorways(walls, items, reach, cls._unsure(u))
        fixed = doors | keys | boxes | doorways | {start}
        cand_cells, pruned = cls._prune(cand_cells, fixed, MAX_OBJECTS - len(fixed), walls, start)
        needed = {c for cells in cand_cells for c in cells}
        drop_targets = {c for cl, cells in zip(clauses, cand_cells) if cl.verb == 'dropnext'
                        for c in cells}
        blockers, spots = cls._clearing(walls, items, start, cand_cells, keys | boxes | doors,
                                        drop_targets, fixed | needed)
        chosen = sorted(fixed | needed | set(spots) | set(spots.values()))
        letter_of, info = cls._name(chosen, items, start, doorways, set(spots.values()))
        maze = cls._maze(walls, items, letter_of, info, mission)

        candidates = [[letter_of[c] for c in cells] for cells in cand_cells]
        world = cls(maze, info, start, start_dir, clauses, candidates, mission, pruned)
        world.order, world.pose, world.causal = order, pose, causal
        world.held = f'{u.carrying.color} {u.carrying.type}' if u.carrying else None
        world.matched = tracked if tracked is not None else {
            i: frozenset(id(items[c]) for c in cells)
            for i, cl, cells in zip(order, clauses, cand_cells) if cl.desc.loc}
        world.blockers = {letter_of[t]: [letter_of[b] for b in bs] for t, bs in blockers.items()}
        world.spot_of = {letter_of[b]: letter_of[sp] for b, sp in spots.items()}
        return world

    @classmethod
    def read_grid(cls, env):
        """The env's grid as (walls, {(row, col): WorldObj}, the agent's cell)."""
        return cls._read(getattr(env, 'unwrapped', env))

    @staticmethod
    def _unsure(u):
        """Cells read as walls that may not be (none: the full view sees every cell)."""
        return None

    @staticmethod
    def _read(u):
        """The env's grid as (walls, {(row, col): WorldObj}, the agent's cell); lava is a
        wall (a step onto it ends the episode)."""
        grid = getattr(u, 'grid', None)
        if grid is None or getattr(u, 'agent_pos', None) is None:
            raise MinigridError('the environment has no grid yet: reset it first')
        walls = np.zeros((grid.height, grid.width), dtype=bool)
        items = {}
        for x in range(grid.width):
            for y in range(grid.height):
                obj = grid.get(x, y)
                if obj is None or obj.type == 'floor':
                    continue
                if obj.type in ('wall', 'lava'):
                    walls[y, x] = True
                else:
                    items[(y, x)] = obj
        return walls, items, (int(u.agent_pos[1]), int(u.agent_pos[0]))

    @staticmethod
    def _name(chosen, items, start, doorways, spots):
        """Letters for the maze objects: h is the start (or the door / doorway the agent
        starts in), the rest in (row, col) order. Returns ({cell: letter}, {letter: ObjInfo})."""
        if len(chosen) > len(OBJECT_LETTERS) + 1:
            raise MinigridError(f'{len(chosen)} objects needed but the core names objects by '
                                f'one of {len(OBJECT_LETTERS) + 1} letters')
        free_letters = list(OBJECT_LETTERS)
        letter_of, info = {}, {}
        for cell in chosen:
            letter = 'h' if cell == start else free_letters.pop(0)
            letter_of[cell] = letter
            obj = items.get(cell)
            if obj is None:
                kind = 'doorway' if cell in doorways else 'spot' if cell in spots else 'start'
                info[letter] = ObjInfo(letter, kind, None, cell, start=cell == start)
                continue
            is_door = obj.type == 'door'
            held = getattr(obj, 'contains', None)
            info[letter] = ObjInfo(letter, obj.type, obj.color, cell,
                                   locked=bool(is_door and obj.is_locked),
                                   closed=bool(is_door and not obj.is_open),
                                   start=cell == start,
                                   holds=f'{held.color} {held.type}' if held else None)
        return letter_of, info

    @staticmethod
    def _maze(walls, items, letter_of, info, mission) -> 'MinigridMaze':
        """The core maze: walls, the maze objects, every other object an obstacle; locked
        doors closed, and keys, balls, boxes, spots and closed doors blocked cells."""
        obstacles = np.zeros(walls.shape, dtype=bool)
        for cell in items:
            if cell not in letter_of:
                obstacles[cell] = True
        objects = {letter: cell for cell, letter in letter_of.items()}
        try:
            maze = MinigridMaze(walls, objects, [f'minigrid: {mission}'], set(), obstacles)
        except MazeError as err:
            raise MinigridError(f'cannot build a maze from this grid: {err}') from None
        if not maze.edges:
            raise MinigridError('no reachable goal: the object graph has no edges '
                                f'(objects {sorted(objects)})')
        maze.closed_doors = {n for n, i in info.items() if i.locked}
        maze.blocked = {i.cell for i in info.values() if i.kind in ('key', 'ball', 'box', 'spot')
                        or (i.kind == 'door' and i.closed)}
        return maze

    @staticmethod
    def _reach(walls, items, start) -> np.ndarray:
        """Cells the agent can reach: doors and movable objects (it may open them, pick
        them up and put them down elsewhere) let the search through, other objects stop
        it (they are reachable themselves)."""
        H, W = walls.shape

        def steps(cell):
            obj = items.get(cell)
            if cell != start and obj is not None and not (obj.type == 'door' or movable(obj)):
                return []
            return [n for n in ((cell[0] + dr, cell[1] + dc) for dr, dc in DELTAS.values())
                    if 0 <= n[0] < H and 0 <= n[1] < W and not walls[n]]

        reach = np.zeros((H, W), dtype=bool)
        reach[start] = True
        for cell in bfs([start], steps):
            reach[cell] = True
        return reach

    @staticmethod
    def _clearing(walls, items, start, cand_cells, key_cells, drop_targets, letters):
        """Blockers (minigrid_clearing): for each object the task must reach (``cand_cells``
        per clause, each of ``key_cells``: keys, boxes holding keys, doors), the movable
        objects its cheapest route passes, unless another candidate of the same clause is
        in the clear; and for each blocker a spot to put it down, the nearest to where it
        stands off every route (past a door when its room has none and the clause is cut
        off without it). A route past a blocker with no spot at all gives way to the
        cheapest route around it when that puts more targets in the clear. Returns
        ({target: [blockers]}, {blocker: spot})."""
        groups = [list(cells) for cells in cand_cells] + [[k] for k in sorted(key_cells)]
        routes, clear_ways = {}, set()
        for cells in groups:
            found = {t: blocker_route(walls, items, start, t) for t in cells}
            found = {t: r for t, r in found.items() if r is not None}
            if found and not any(not r[0] for r in found.values()):
                routes.update(found)
            clear_ways |= {c for r in found.values() if not r[0] for c in r[1]}
        blockers = {t: r[0] for t, r in routes.items() if r[0]}
        moved_first = {t for t in drop_targets     # no floor next to it in reach
                       if movable(items.get(t)) and cramped(walls, items, start, t)}
        for t in sorted(moved_first):
            blockers[t] = blockers.get(t, []) + [t]
        task = (cand_cells, clear_ways, moved_first, letters)
        spots = MinigridWorld._all_spots(walls, items, start, routes, blockers, task)
        ways, ahead = MinigridWorld._around_stuck(walls, items, start, routes, blockers, spots)
        if ways is not None:
            again = MinigridWorld._all_spots(walls, items, start, ways, ahead, task)
            if _in_the_clear(routes, ahead, again) > _in_the_clear(routes, blockers, spots):
                blockers, spots = ahead, again
        return {t: [b for b in bs if b in spots] for t, bs in blockers.items()}, spots

    @staticmethod
    def _all_spots(walls, items, start, routes, blockers, task) -> dict:
        """A spot for each blocker (off every route, and off the ways of the objects in
        the clear; past a door where a clause is cut off without it): {blocker: spot}."""
        cand_cells, clear_ways, moved_first, letters = task
        avoid = {c for r in routes.values() for c in r[1]} | clear_ways   # no spot on a way
        spots, taken = {}, set(letters)
        MinigridWorld._spots(walls, items, blockers, avoid, taken, spots, carry=False)
        # A clause whose every object is cut off by objects with no spot in their room:
        # carry its blockers off (not a key, box or object the task itself needs).
        stuck = {c for c, o in items.items() if movable(o) and c not in spots}
        for cells in cand_cells:
            if any(blocker_route(walls, items, start, t, shut=stuck - {t}) for t in cells):
                continue                        # one candidate in reach as things are
            far = {t: [b for b in blockers.get(t, []) if b not in moved_first | letters]
                   for t in cells}
            MinigridWorld._spots(walls, items, far, avoid, taken, spots, carry=True)
        return spots

    @staticmethod
    def _around_stuck(walls, items, start, routes, blockers, spots):
        """Where a target's cheapest route passes a blocker with no spot to put it down on
        (its room is full, and no clause is cut off without it): the cheapest route
        around such blockers instead. Returns (routes, blockers) with those routes
        changed, or (None, None) when none is."""
        ways, ahead = dict(routes), dict(blockers)
        for t, (bs, _) in routes.items():
            stuck = {b for b in bs if b not in spots}
            other = blocker_route(walls, items, start, t, shut=stuck) if stuck else None
            if other is not None:
                ways[t] = other
                ahead[t] = other[0] + ([t] if t in blockers.get(t, ()) else [])   # cramped
                if not ahead[t]:
                    del ahead[t]
        return (None, None) if ways == routes else (ways, ahead)

    @staticmethod
    def _spots(walls, items, blockers, avoid, taken, spots, carry):
        """Give each blocker without one a spot (minigrid_clearing.place_blocker), in
        route order; ``spots`` and ``taken`` grow."""
        for bs in blockers.values():
            for k, b in enumerate(bs):
                if b not in spots:
                    spot = place_blocker(walls, items, b, avoid | {b}, taken, bs[:k], carry)
                    if spot is not None:
                        spots[b] = spot
                        taken.add(spot)

    @classmethod
    def _task(cls, u, items, mission, pose, skip=0, tracked=None):
        """The mission's clauses (BabyAI language, else "reach the goal square") and the
        cells of the reachable objects each may name. A pickup that what the agent holds
        already satisfies (the first half of "put X next to Y" when X is carried) is done."""
        clauses = parse_mission(mission)
        if clauses is None:
            if not any(o.type == 'goal' for o in items.values()):
                raise MinigridError(f'no reachable goal: the mission {mission!r} is not BabyAI '
                                    'language and the grid has no goal square the agent can reach')
            clauses = [Clause('reach', ObjDesc('goal'), 'reach the goal')]
        held = u.carrying
        order = [i for i, cl in enumerate(clauses) if i >= skip
                 and not (cl.carried and held is not None and fits(held, cl.desc))]
        clauses = [clauses[i] for i in order]
        cand_cells = [cls.match_clause(u, items, cl, pose, (tracked or {}).get(i))
                      for i, cl in zip(order, clauses)]
        for cl, cells in zip(clauses, cand_cells):
            if not cells:
                raise MinigridError(f'no reachable goal: nothing the agent can reach matches '
                                    f'"{cl.text}" in mission {mission!r}')
        return clauses, cand_cells, order

    @staticmethod
    def match_clause(u, items, clause, pose, tracked=None):
        """Cells of the reachable objects matching a clause's description (``tracked``:
        the ids of the objects it named when the mission was given)."""
        desc = clause.desc
        if desc.matching:
            return _matching(u, items, desc)
        start, start_dir = pose
        room = None
        if desc.loc and hasattr(u, 'room_from_pos'):
            room = u.room_from_pos(start[1], start[0])
        out = []
        for cell, obj in sorted(items.items()):
            if desc.type is not None and obj.type != desc.type:
                continue
            if desc.type is None and obj.type not in ('ball', 'box', 'key', 'door'):
                continue
            if desc.color is not None and obj.color != desc.color:
                continue
            if desc.loc and tracked is not None:
                if id(obj) not in tracked:
                    continue
            elif desc.loc:
                if room is not None and not room.pos_inside(cell[1], cell[0]):
                    continue
                fr, fc = DIR_DELTA[start_dir]
                vr, vc = cell[0] - start[0], cell[1] - start[1]
                front = vr * fr + vc * fc
                right = vr * fc - vc * fr        # d2 = (-dy, dx) in (x, y) = right of heading
                ok = {'front': front > 0, 'behind': front < 0,
                      'left': right < 0, 'right': right > 0}[desc.loc]
                if not ok:
                    continue
            if clause.verb == 'pickup' and obj.type not in ('ball', 'box', 'key'):
                continue
            if clause.verb == 'open' and obj.type != 'door':
                continue
            out.append(cell)
        return out

    @staticmethod
    def _doorways(walls, items, reach, unsure=None):
        """One-cell wall gaps without a Minigrid door that join two different regions.

        A gap cell has walls on two opposite sides and open cells on the other two, and
        neither open neighbour is itself a gap (a one-wide corridor is not a doorway).
        A cell in ``unsure`` (never seen: a wall to the maze) is no side of a gap.
        """
        H, W = walls.shape

        def open_(r, c):
            return 0 <= r < H and 0 <= c < W and not walls[r, c]

        def shut(r, c):
            return not open_(r, c) and not (unsure is not None and 0 <= r < H and 0 <= c < W
                                            and unsure[r, c])

        gaps = set()
        for r in range(H):
            for c in range(W):
                if walls[r, c] or (r, c) in items:
                    continue
                if shut(r - 1, c) and shut(r + 1, c) and open_(r, c - 1) and open_(r, c + 1):
                    gaps.add(((r, c), ((r, c - 1), (r, c + 1))))
                elif shut(r, c - 1) and shut(r, c + 1) and open_(r - 1, c) and open_(r + 1, c):
                    gaps.add(((r, c), ((r - 1, c), (r + 1, c))))
        gap_cells = {g for g, _ in gaps}
        isolated = [(g, sides) for g, sides in gaps if not any(s in gap_cells for s in sides)]
        # Regions with all candidate gaps and all doors cut out.
        cut = {g for g, _ in isolated} | {c for c, o in items.items() if o.type == 'door'}
        inside = ~walls
        for cell in cut:
            inside[cell] = False
        region, sizes = grid_components(inside)
        sizes = np.array(sizes, dtype=np.int64)
        for cell in items:
            if region[cell] >= 0:
                sizes[region[cell]] += 1          # a region holding an object counts
        # A doorway joins two rooms: not a lone dead-end cell, not a corridor cell.
        return {g for g, (a, b) in isolated
                if region[a] != region[b] and sizes[region[a]] > 1 and sizes[region[b]] > 1}

    @staticmethod
    def _prune(cand_cells, fixed, budget, walls, start):
        """Keep the candidate objects within the letter budget: when there are too many,
        drop from the longest candidate list the one farthest (straight line) from the
        start, keeping at least one per clause. Returns (lists, number dropped)."""
        lists = [list(c) for c in cand_cells]
        dropped = 0

        def extra():
            return {c for cells in lists for c in cells} - fixed

        while len(extra()) > budget:
            idx = max(range(len(lists)), key=lambda i: len([c for c in lists[i] if c not in fixed]))
            own = [c for c in lists[idx] if c not in fixed]
            if len(lists[idx]) <= 1 or not own:
                break
            far = max(own, key=lambda c: abs(c[0] - start[0]) + abs(c[1] - start[1]))
            for cells in lists:
                if far in cells and len(cells) > 1:
                    cells.remove(far)
            dropped += 1
        return lists, dropped


DIMS = (1000, 2000, 4000, 8000, 16000)


def _in_the_clear(targets, blockers, spots) -> set:
    """The targets whose every blocker has a spot to be put down on."""
    return {t for t in targets if all(b in spots for b in blockers.get(t, []))}


def capacity_dim(n_objects: int, theta: float = 0.1, z: float = 5.0) -> int:
    """Hypervector length for a map of ``n_objects`` (Eq. 16-17) to recover every position.

    A bundle of n bipolar terms keeps about sqrt(2 / (pi n)) of each (cosine); the noise
    of a random pair is 1/sqrt(d). Asks for z standard deviations between that and the
    recovery threshold theta, rounded up to one of DIMS so that few grid CMLs are learned.
    """
    mean = float(np.sqrt(2.0 / (np.pi * max(n_objects, 1))))
    if mean <= theta:
        return DIMS[-1]
    need = (z / (mean - theta)) ** 2
    return next((d for d in DIMS if d >= need), DIMS[-1])


def policy_capacity(d: int, theta: float = 0.1, z: float = 5.0) -> int:
    """The most goals one policy hypervector of length ``d`` holds (with its end symbol)
    by the bound of :func:`capacity_dim`: longer goal sequences go as several policies."""
    n = 1
    while n < 1000:
        mean = float(np.sqrt(2.0 / (np.pi * (n + 2))))
        if mean <= theta or (z / (mean - theta)) ** 2 > d:
            return n
        n += 1
    return n
