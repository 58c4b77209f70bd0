"""Minigrid / BabyAI worlds for the CML-HDC planner, with no training.

The adapter reads ``env.unwrapped.grid`` and builds a core :class:`Maze`:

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

The goal sequence (the policy hypervector) is derived from the mission and the grid by
generic rules, see :func:`derive_policy`. An episode then runs the core pieces: the
:class:`~cml_maze_ros.core.hierarchy.Executive` decodes the policy and asks the
:class:`~cml_maze_ros.core.hierarchy.ObjectPlanner` for subgoals, the
:class:`~cml_maze_ros.core.mapping.ObjectMap` gives their positions and
:class:`~cml_maze_ros.core.grid.GridCML` steps N/E/S/W with the touch sensors (weighted by
the turn cost) as gating. Each move becomes Minigrid turn-left / turn-right / forward.

Minigrid conventions (minigrid 3.2.0): ``grid.get(x, y)`` with x = column, y = row;
``agent_pos = (x, y)``; ``agent_dir`` indexes ``DIR_TO_VEC`` = [(1, 0) east, (0, 1) south,
(-1, 0) west, (0, -1) north]; actions left=0, right=1, forward=2, pickup=3, drop=4,
toggle=5, done=6.
"""
from __future__ import annotations

import contextlib
import heapq
import io
import re
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..core.cml import PlanningError
from ..core.grid import HEADING_OF_MOVE, heading_gating, shared_grid, turns_between
from ..core.hierarchy import Agent, AgentConfig
from ..core.world import DELTAS, MOVES, Maze, MazeError

# --- Minigrid conventions --------------------------------------------------------------

ACT_LEFT, ACT_RIGHT, ACT_FORWARD, ACT_PICKUP, ACT_DROP, ACT_TOGGLE, ACT_DONE = range(7)
COLOR_NAMES = ('red', 'green', 'blue', 'purple', 'yellow', 'grey')
OBJECT_TYPES = ('ball', 'box', 'key', 'door', 'goal')
LOCATIONS = {'in front of you': 'front', 'behind you': 'behind',
             'on your left': 'left', 'on your right': 'right'}


def _dir_deltas():
    """Minigrid direction index -> (d_row, d_col), from minigrid's own DIR_TO_VEC (x, y)."""
    from minigrid.core.constants import DIR_TO_VEC
    return [(int(v[1]), int(v[0])) for v in DIR_TO_VEC]


DIR_DELTA = _dir_deltas()                       # [(0, 1) E, (1, 0) S, (0, -1) W, (-1, 0) N]
MOVE_TO_DIR = {m: DIR_DELTA.index(DELTAS[m]) for m in MOVES}


# the core's heading convention is Minigrid's agent_dir (core/grid.py)
assert MOVE_TO_DIR == HEADING_OF_MOVE, (MOVE_TO_DIR, HEADING_OF_MOVE)


class MinigridError(ValueError):
    """A Minigrid environment or mission the adapter cannot turn into a task."""


# --- environments ----------------------------------------------------------------------

def make_env(env_id: str, render_mode: str | None = None):
    """gymnasium.make for a Minigrid/BabyAI id; MinigridError with a clear message otherwise."""
    import gymnasium as gym
    import minigrid  # noqa: F401  (registers the MiniGrid-* and BabyAI-* ids)
    from minigrid.minigrid_env import MiniGridEnv
    try:
        env = gym.make(env_id, render_mode=render_mode)
    except gym.error.Error as err:
        raise MinigridError(f'unknown environment id {env_id!r} ({err}); Minigrid ids look '
                            'like MiniGrid-DoorKey-8x8-v0 or BabyAI-GoToSeq-v0') from None
    if not isinstance(env.unwrapped, MiniGridEnv):
        env.close()
        raise MinigridError(f'{env_id!r} is not a Minigrid environment')
    return env


def reset_env(env, seed: int | None):
    """env.reset(seed=...) with BabyAI's rejection-sampling chatter kept off stdout."""
    with contextlib.redirect_stdout(io.StringIO()):
        return env.reset(seed=seed)


# --- missions ----------------------------------------------------------------------------

@dataclass(frozen=True)
class ObjDesc:
    """A BabyAI object description: type (None = any object), colour, location."""
    type: str | None
    color: str | None = None
    loc: str | None = None

    def __str__(self):
        words = [w for w in (self.color, self.type or 'object') if w]
        return ' '.join(words) + (f' ({self.loc})' if self.loc else '')


@dataclass(frozen=True)
class Clause:
    """One mission clause: verb in reach / goto / pickup / open, and what it names."""
    verb: str
    desc: ObjDesc
    text: str


_CLAUSE = re.compile(
    r'^(go to|pick up|open) (?:the|a) (?:(' + '|'.join(COLOR_NAMES) + r') )?'
    r'(ball|box|key|door|object)(?: (' + '|'.join(LOCATIONS) + r'))?$')
_VERBS = {'go to': 'goto', 'pick up': 'pickup', 'open': 'open'}


def parse_mission(mission: str) -> list[Clause] | None:
    """The ordered clauses of a BabyAI mission, or None when it is not BabyAI language.

    "A, then B" runs A before B; "A after you B" runs B before A; "A and B" may run in
    any order and is kept in the written order. Each clause is "go to / pick up / open"
    + "the/a" + [colour] + type + [location]. Raises MinigridError for BabyAI missions
    this adapter does not do ("put ... next to ...") or cannot parse.
    """
    text = ' '.join(str(mission).strip().lower().rstrip('.').split())
    if not re.match(r'^(go to|pick up|open|put) ', text):
        return None
    if text.startswith('put ') or ' put ' in text:
        raise MinigridError(f'mission {mission!r}: "put ... next to" is not supported')
    if ', then ' in text:
        parts = text.split(', then ')
    elif ' after you ' in text:
        parts = text.split(' after you ')[::-1]
    else:
        parts = [text]
    clauses = []
    for part in parts:
        for piece in part.split(' and '):
            m = _CLAUSE.match(piece.strip())
            if m is None:
                raise MinigridError(f'mission {mission!r}: cannot parse clause {piece!r}')
            verb, color, typ, loc = m.groups()
            clauses.append(Clause(_VERBS[verb], ObjDesc(None if typ == 'object' else typ,
                                                        color, LOCATIONS.get(loc)), piece))
    return clauses


# --- the world ---------------------------------------------------------------------------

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
        self.obstacles = (np.zeros(shape, dtype=bool) if self.obstacles is None
                          else np.asarray(self.obstacles, dtype=bool))
        super().__post_init__()

    def _analyse(self):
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
            dist = {start: 0}
            queue = deque([start])
            while queue and goal not in dist:
                cell = queue.popleft()
                for dr, dc in DELTAS.values():
                    n = (cell[0] + dr, cell[1] + dc)
                    if (0 <= n[0] < self.rows and 0 <= n[1] < self.cols and allowed[n]
                            and n not in dist):
                        dist[n] = dist[cell] + 1
                        queue.append(n)
            if goal in dist and (best is None or dist[goal] < best):
                best = dist[goal]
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
        """Grid BFS over the cells you can stand on now."""
        dist = -np.ones(self.shape, dtype=int)
        dist[tuple(start)] = 0
        queue = deque([tuple(start)])
        while queue:
            cell = queue.popleft()
            for dr, dc in DELTAS.values():
                n = (cell[0] + dr, cell[1] + dc)
                if self.is_free(*n) and dist[n] < 0:
                    dist[n] = dist[cell] + 1
                    queue.append(n)
        return dist

    def copy(self) -> 'MinigridMaze':
        return MinigridMaze(self.walls.copy(), dict(self.objects), list(self.comments),
                            set(self.closed_doors), self.obstacles.copy(), set(self.blocked))


MAX_OBJECTS = 26          # the core names objects by single lowercase letters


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
    def from_env(cls, env) -> 'MinigridWorld':
        """Read the current (reset) state of a Minigrid env into a maze and a task."""
        u = getattr(env, 'unwrapped', env)
        grid = getattr(u, 'grid', None)
        if grid is None or getattr(u, 'agent_pos', None) is None:
            raise MinigridError('the environment has no grid yet: reset it first')
        H, W = grid.height, grid.width
        walls = np.zeros((H, W), dtype=bool)
        items = {}                                # (row, col) -> WorldObj
        for x in range(W):
            for y in range(H):
                obj = grid.get(x, y)
                if obj is None or obj.type == 'floor':
                    continue
                if obj.type in ('wall', 'lava'):
                    walls[y, x] = True
                else:
                    items[(y, x)] = obj
        start = (int(u.agent_pos[1]), int(u.agent_pos[0]))
        start_dir = int(u.agent_dir)

        # Cells the agent can reach: doors and the keys of locked doors (it may pick them
        # up) let the search through, other objects stop it (they are reachable
        # themselves) -- BabyAI's check_objs_reachable rule.
        locked_colors = {o.color for o in items.values() if o.type == 'door' and o.is_locked}
        reach = np.zeros((H, W), dtype=bool)
        reach[start] = True
        queue = deque([start])
        while queue:
            cell = queue.popleft()
            obj = items.get(cell)
            if cell != start and obj is not None and not (
                    obj.type == 'door' or (obj.type == 'key' and obj.color in locked_colors)):
                continue
            for dr, dc in DELTAS.values():
                n = (cell[0] + dr, cell[1] + dc)
                if 0 <= n[0] < H and 0 <= n[1] < W and not walls[n] and not reach[n]:
                    reach[n] = True
                    queue.append(n)
        walls |= ~reach
        items = {c: o for c, o in items.items() if reach[c]}

        # The task: BabyAI clauses, else the goal square(s).
        mission = str(getattr(u, 'mission', '') or '')
        clauses = parse_mission(mission)
        if clauses is None:
            if not any(o.type == 'goal' for o in items.values()):
                raise MinigridError(f'no reachable goal: the mission {mission!r} is not BabyAI '
                                    'language and the grid has no goal square the agent can reach')
            clauses = [Clause('reach', ObjDesc('goal'), 'reach the goal')]
        cand_cells = [cls._match(u, items, cl, start, start_dir) for cl in clauses]
        for cl, cells in zip(clauses, cand_cells):
            if not cells:
                raise MinigridError(f'no reachable goal: nothing the agent can reach matches '
                                    f'"{cl.text}" in mission {mission!r}')

        # Which objects become maze objects.
        needed = {c for cells in cand_cells for c in cells}
        keys = {c for c, o in items.items() if o.type == 'key' and o.color in locked_colors}
        doors = {c for c, o in items.items() if o.type == 'door'}
        doorways = cls._doorways(walls, items, reach)
        fixed = doors | keys | doorways | {start}
        cand_cells, pruned = cls._prune(cand_cells, fixed, MAX_OBJECTS - len(fixed), walls, start)
        needed = {c for cells in cand_cells for c in cells}
        chosen = sorted(fixed | needed)
        if len(chosen) > MAX_OBJECTS:
            raise MinigridError(f'{len(chosen)} objects needed but the core names objects by '
                                f'one of {MAX_OBJECTS} letters')

        # Letters: h is the start (or the door/doorway the agent starts in), the rest in
        # (row, col) order.
        free_letters = [ch for ch in 'abcdefgijklmnopqrstuvwxyz']
        letter_of, info = {}, {}
        for cell in chosen:
            letter = 'h' if cell == start else free_letters.pop(0)
            letter_of[cell] = letter
            obj = items.get(cell)
            if obj is None:
                kind = 'doorway' if cell in doorways else 'start'
                info[letter] = ObjInfo(letter, kind, None, cell, start=cell == start)
            else:
                is_door = obj.type == 'door'
                info[letter] = ObjInfo(letter, obj.type, obj.color, cell,
                                       locked=bool(is_door and obj.is_locked),
                                       closed=bool(is_door and not obj.is_open),
                                       start=cell == start)
        obstacles = np.zeros((H, W), dtype=bool)
        for cell in items:
            if cell not in letter_of:
                obstacles[cell] = True
        objects = {letter_of[c]: c for c in chosen}
        locked = {n for n, i in info.items() if i.locked}
        try:
            maze = MinigridMaze(walls, objects, [f'minigrid: {mission}'], set(), obstacles)
        except MazeError as err:
            raise MinigridError(f'cannot build a maze from this grid: {err}') from None
        if not maze.edges:
            raise MinigridError('no reachable goal: the object graph has no edges '
                                f'(objects {sorted(objects)})')
        maze.closed_doors = set(locked)
        maze.blocked = {i.cell for i in info.values()
                        if i.kind in ('key', 'ball', 'box') or (i.kind == 'door' and i.closed)}
        candidates = [[letter_of[c] for c in cells] for cells in cand_cells]
        return cls(maze, info, start, start_dir, clauses, candidates, mission, pruned)

    @staticmethod
    def _match(u, items, clause, start, start_dir):
        """Cells of the reachable objects matching a clause's description."""
        desc = clause.desc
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
            if desc.loc:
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
    def _doorways(walls, items, reach):
        """One-cell wall gaps without a Minigrid door that join two different regions.

        A gap cell has walls on two opposite sides and open cells on the other two, and
        neither open neighbour is itself a gap (a one-wide corridor is not a doorway).
        """
        H, W = walls.shape

        def open_(r, c):
            return 0 <= r < H and 0 <= c < W and not walls[r, c]

        gaps = set()
        for r in range(H):
            for c in range(W):
                if walls[r, c] or (r, c) in items:
                    continue
                if not open_(r - 1, c) and not open_(r + 1, c) and open_(r, c - 1) and open_(r, c + 1):
                    gaps.add(((r, c), ((r, c - 1), (r, c + 1))))
                elif not open_(r, c - 1) and not open_(r, c + 1) and open_(r - 1, c) and open_(r + 1, c):
                    gaps.add(((r, c), ((r - 1, c), (r + 1, c))))
        gap_cells = {g for g, _ in gaps}
        isolated = [(g, sides) for g, sides in gaps if not any(s in gap_cells for s in sides)]
        # Regions with all candidate gaps and all doors cut out.
        cut = {g for g, _ in isolated} | {c for c, o in items.items() if o.type == 'door'}
        region = -np.ones((H, W), dtype=int)
        n = 0
        for r in range(H):
            for c in range(W):
                if walls[r, c] or (r, c) in cut or region[r, c] >= 0:
                    continue
                region[r, c] = n
                queue = deque([(r, c)])
                while queue:
                    cr, cc = queue.popleft()
                    for dr, dc in DELTAS.values():
                        nr, nc = cr + dr, cc + dc
                        if open_(nr, nc) and (nr, nc) not in cut and region[nr, nc] < 0:
                            region[nr, nc] = n
                            queue.append((nr, nc))
                n += 1
        sizes = np.bincount(region[region >= 0], minlength=n)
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


# --- the goal sequence --------------------------------------------------------------------

@dataclass(frozen=True)
class PolicyStep:
    letter: str
    verb: str        # reach, goto, pickup, open, pass
    why: str         # the clause, or 'key for door x', 'door on the way'


def imagined_cost(planner, a: str, b: str) -> float:
    """Length of C_O's own imagined route a -> b (first edge, then rollout, Fig. 3b),
    in the planner's edge weights (grid distances); inf when the gating allows none."""
    i, j = planner.index(a), planner.index(b)
    if i == j:
        return 0.0
    if not planner.reachable(i, j):
        return float('inf')
    cml, best = planner.cml, float('inf')
    for k in np.flatnonzero(cml.G[:, i] > 0):
        nxt = planner.edges[k][1]
        route = [] if nxt == j else cml.rollout(nxt, j, {int(k), int(k) ^ 1})
        if route is None:
            continue
        best = min(best, float(planner.weights[k] + planner.weights[route].sum()))
    return best


def _graph(maze):
    adj = {n: set() for n in maze.object_names}
    for a, b in maze.edges:
        adj[a].add(b)
        adj[b].add(a)
    return adj


def _connected(adj, a, b, removed=()):
    seen, stack = {a}, [a]
    while stack:
        n = stack.pop()
        if n == b:
            return True
        for m in adj[n]:
            if m not in seen and m not in removed:
                seen.add(m)
                stack.append(m)
    return False


def cut_doors(world: MinigridWorld, adj, a: str, b: str) -> list[str]:
    """Doors to open that every route a -> b in the object graph passes, in route order."""
    doors = [d for d in world.doors() if world.info[d].closed and d not in (a, b)]
    cuts = [d for d in doors if not _connected(adj, a, b, {d})]
    hops = {a: 0}
    queue = deque([a])
    while queue:
        n = queue.popleft()
        for m in adj[n]:
            if m not in hops:
                hops[m] = hops[n] + 1
                queue.append(m)
    return sorted(cuts, key=lambda d: hops.get(d, 0))


def derive_policy(world: MinigridWorld, planner) -> list[PolicyStep]:
    """The goal sequence, by generic rules:

    1. the mission's clauses in order (BabyAI language), else "reach the goal square";
    2. a clause naming several objects ("a blue box") takes the one C_O imagines nearest
       from the previous goal (:func:`imagined_cost`);
    3. before each goal, the closed doors every route to it passes (cut nodes of the
       object graph) are listed in turn (MultiRoom: the doors in turn, then the goal);
    4. a locked door among them is preceded by a key of its colour (itself expanded by
       rules 2-4), so DoorKey becomes key -> door -> goal.

    Raises MinigridError when a goal cannot be reached even through every door.
    """
    adj = _graph(world.maze)
    closed_now = set(planner.closed)
    steps, anchor, unlocked = [], 'h', set()

    def choose(cands, why):
        costs = [imagined_cost(planner, anchor, c) for c in cands]
        if not np.isfinite(min(costs)):
            # Maybe behind a locked door: rank as if every door were unlocked.
            shut = set(planner.closed)
            for d in shut:
                planner.open(d)
            costs = [imagined_cost(planner, anchor, c) for c in cands]
            for d in shut:
                planner.close(d)
        ok = [c for c, cost in zip(cands, costs) if _connected(adj, anchor, c)]
        if not ok:
            names = ', '.join(world.info[c].label for c in cands)
            raise MinigridError(f'no reachable goal: {why} ({names}) cannot be reached '
                                'from the start in the object graph')
        return min(ok, key=lambda c: (costs[cands.index(c)], cands.index(c)))

    def expand(target, verb, why, depth=0):
        nonlocal anchor
        if depth > len(world.info):
            raise MinigridError('no reachable goal: keys and locked doors depend on each other')
        for d in cut_doors(world, adj, anchor, target):
            unlock(d, depth)
            if not steps or steps[-1].letter != d:
                steps.append(PolicyStep(d, 'pass', 'door on the way'))
            anchor = d
        if verb in ('open', 'pass'):
            unlock(target, depth)
        steps.append(PolicyStep(target, verb, why))
        anchor = target

    def unlock(d, depth):
        """Rule 4: a locked door to open needs a key of its colour first."""
        inf = world.info[d]
        if inf.kind != 'door' or not inf.locked or d in unlocked:
            return
        keys = [k for k, i in sorted(world.info.items())
                if i.kind == 'key' and i.color == inf.color]
        if not keys:
            raise MinigridError(f'no reachable goal: {inf.label} {d!r} must be opened '
                                f'and there is no {inf.color} key')
        key = choose(keys, f'the key of {inf.label}')
        expand(key, 'pickup', f'key for door {d}', depth + 1)
        unlocked.add(d)
        planner.open(d)

    try:
        for clause, cands in zip(world.clauses, world.candidates):
            target = choose(cands, f'"{clause.text}"')
            expand(target, clause.verb, clause.text)
    finally:
        for d in set(planner.closed) ^ closed_now:
            (planner.close if d in closed_now else planner.open)(d)
    return steps


# --- driving Minigrid --------------------------------------------------------------------

class Driver:
    """Steps a Minigrid env with turn/forward/interact actions, counting what it counts."""

    def __init__(self, env):
        self.env = env
        self.u = env.unwrapped
        self.reward = 0.0
        self.terminated = self.truncated = False

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated

    @property
    def pos(self):
        return (int(self.u.agent_pos[1]), int(self.u.agent_pos[0]))

    @property
    def dir(self) -> int:
        return int(self.u.agent_dir)

    @property
    def steps(self) -> int:
        return int(self.u.step_count)

    def act(self, action: int):
        if self.done:
            return
        _obs, reward, term, trunc, _info = self.env.step(action)
        self.reward += float(reward)
        self.terminated |= bool(term)
        self.truncated |= bool(trunc)

    def face(self, d: int):
        diff = (d - self.dir) % 4
        if diff == 1:
            self.act(ACT_RIGHT)
        elif diff == 3:
            self.act(ACT_LEFT)
        elif diff == 2:
            self.act(ACT_RIGHT)
            self.act(ACT_RIGHT)

    def face_cell(self, cell):
        r, c = self.pos
        self.face(DIR_DELTA.index((cell[0] - r, cell[1] - c)))

    def front(self):
        x, y = self.u.front_pos
        return self.u.grid.get(int(x), int(y))

    def move(self, move: str):
        """One N/E/S/W move: the turns to face it, then forward."""
        self.face(MOVE_TO_DIR[move])
        self.act(ACT_FORWARD)

    def open_ahead(self, cell) -> bool:
        """Face a door and toggle it unless it is open; True when it is open then."""
        self.face_cell(cell)
        door = self.front()
        if door is not None and door.type == 'door' and not door.is_open:
            self.act(ACT_TOGGLE)
        return door is None or door.type != 'door' or door.is_open

    def drop_aside(self, avoid):
        """Put down what is carried on an empty neighbouring cell (the fewest turns away,
        not ``avoid``); returns that cell or None."""
        r, c = self.pos
        best = None
        for d, (dr, dc) in enumerate(DIR_DELTA):
            cell = (r + dr, c + dc)
            if cell == tuple(avoid) or not (0 <= cell[0] < self.u.grid.height
                                            and 0 <= cell[1] < self.u.grid.width):
                continue
            if self.u.grid.get(cell[1], cell[0]) is None:
                key = (turns_between(self.dir, d), d)
                if best is None or key < best[0]:
                    best = (key, cell)
        if best is None:
            return None
        self.face_cell(best[1])
        self.act(ACT_DROP)
        return best[1] if self.u.carrying is None else None

    def pickup(self, cell):
        """Pick up the object at a neighbouring cell, first putting down what is carried
        (Minigrid carries one object). Returns (picked up?, cell dropped on or None)."""
        dropped = None
        if self.u.carrying is not None:
            dropped = self.drop_aside(cell)
            if dropped is None:
                return False, None
        self.face_cell(cell)
        self.act(ACT_PICKUP)
        return self.u.carrying is not None, dropped


@dataclass
class EpisodeOutcome:
    success: bool
    steps: int
    reward: float
    reason: str = ''
    path: list = field(default_factory=list)
    policy: list = field(default_factory=list)        # labels of the goal sequence
    object_path: list = field(default_factory=list)   # objects the executive arrived at

    def to_json(self) -> dict:
        return {'success': self.success, 'steps': self.steps, 'reward': self.reward,
                'reason': self.reason, 'policy': self.policy, 'object_path': self.object_path}


def _next_cell(cell, move):
    return (cell[0] + DELTAS[move][0], cell[1] + DELTAS[move][1])


def _adjacent(a, b) -> bool:
    return abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1


def path_tracker(cell, touch, visited: set, dead: set) -> list[bool]:
    """The path tracker's inhibition of the moves [E, S, N, W] (core Agent: no move back
    into a cell visited on this leg), with one addition for pockets: when every open move
    leads into visited cells, this cell is a dead end for the leg -- it joins ``dead``
    and from then on only dead cells are inhibited, so the walk backs out instead of
    shuttling between the pocket and its mouth."""
    nexts = [_next_cell(cell, m) for m in MOVES]
    inhibit = [n in visited or n in dead for n in nexts]
    if any(t and not i for t, i in zip(touch, inhibit)):
        return inhibit
    dead.add(tuple(cell))
    return [n in dead for n in nexts]


# Touch sensors as edge-weight gating 1/w, w = 1 + turns needed (core/grid.py): in
# Minigrid a move against the heading costs its turns.
turn_weighted_gating = heading_gating


DIMS = (1000, 2000, 4000, 8000, 16000)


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


def _arrived(cell, target, mode, maze) -> bool:
    if mode == 'stand' or (mode == 'pass' and maze.is_free(*target)):
        return tuple(cell) == tuple(target)
    return _adjacent(cell, target)


def imagined_leg(grid, maze, p_star, p, cell, heading, visited, dead, target, mode,
                 limit: int) -> float:
    """Minigrid steps of C_P's own route to ``target`` in imagination (Fig. 3b): feed
    p̂_{t+1} = p_t + a back, read the touch sensors of the imagined cell from the maze,
    keep the path tracker; turns and forward moves count, as does facing the object
    at the end. inf when it does not arrive within ``limit`` moves."""
    visited, dead, cost = set(visited), set(dead), 0
    for _ in range(limit):
        if _arrived(cell, target, mode, maze):
            if mode in ('goto', 'pickup', 'open', 'pass') and tuple(cell) != tuple(target):
                cost += turns_between(heading, DIR_DELTA.index(
                    (target[0] - cell[0], target[1] - cell[1])))
            return float(cost)
        touch = maze.touch(cell)
        step = grid.step(p_star, p, turn_weighted_gating(touch, heading),
                         path_tracker(cell, touch, visited, dead), bounded=True)
        if step is None:
            return float('inf')
        d = MOVE_TO_DIR[MOVES[step.move]]
        cost += turns_between(heading, d) + 1
        heading, cell, p = d, _next_cell(cell, MOVES[step.move]), step.next_state
        visited.add(cell)
    return float('inf')


def lookahead_step(grid, maze, p_star, p_t, pos, heading, visited, dead, target, mode,
                   limit: int):
    """C_P's next move with the object planner's lookahead (ObjectPlanner.lookahead,
    applied to the grid CML): for each legal move, imagine C_P's own route on from the
    cell it leads to (:func:`imagined_leg`) and commit to the shortest total; ties keep
    the CML's utility order. The chosen move is then taken by GridCML.step itself."""
    touch = maze.touch(pos)
    gating = turn_weighted_gating(touch, heading)
    inhibit = path_tracker(pos, touch, visited, dead)
    greedy = grid.step(p_star, p_t, gating, inhibit, bounded=True)
    if greedy is None:
        return None
    legal = [m for m in range(4) if greedy.gating[m] > 0]
    if len(legal) == 1:
        return greedy
    score = {m: greedy.gating[m] * greedy.utilities[m] for m in legal}
    order = [greedy.move] + sorted((m for m in legal if m != greedy.move), key=lambda m: -score[m])
    best, best_cost = greedy.move, float('inf')
    for m in order:
        nxt = _next_cell(pos, MOVES[m])
        d = MOVE_TO_DIR[MOVES[m]]
        cost = turns_between(heading, d) + 1 + imagined_leg(
            grid, maze, p_star, p_t + grid.A[:, m], nxt, d, set(visited) | {nxt}, dead,
            target, mode, limit)
        if cost < best_cost - 1e-9:
            best, best_cost = m, cost
    if best == greedy.move:
        return greedy
    only = [k != best for k in range(4)]
    return grid.step(p_star, p_t, gating, only, bounded=True)


def run_cml_episode(env, world: MinigridWorld | None = None,
                    config: AgentConfig | None = None, max_leg_moves: int = 0,
                    lookahead: bool = True, grid=None) -> EpisodeOutcome:
    """One episode of the CML-HDC hierarchy on a reset Minigrid env.

    Executive (policy decode + map) -> ObjectPlanner (subgoal) -> GridCML.step (N/E/S/W,
    touch sensors as gating, path-tracker inhibition) -> Minigrid turns + forward. A
    subgoal you cannot stand on is reached on a neighbouring cell facing it, then picked
    up (key) / toggled (closed door, which is then entered); a goal "go to" is reached by
    facing it. ``grid`` is the grid CML to use (default: the learned one, shared_grid;
    GridCML(..., trained=False) gives its computed fixed point without the training time).
    """
    world = world or MinigridWorld.from_env(env)
    maze = world.maze
    if config is None:
        config = AgentConfig(d=capacity_dim(len(world.info)))
    if grid is None:
        grid = shared_grid(maze.rows, maze.cols, config.d, config.seed)
    elif (grid.rows, grid.cols, grid.d) != (maze.rows, maze.cols, config.d):
        raise MinigridError(f'grid CML is {grid.rows}x{grid.cols} with d={grid.d}, the maze '
                            f'needs {maze.rows}x{maze.cols} with d={config.d}')
    agent = Agent(maze, config, grid=grid, landmarks=False)   # the env's own rooms and doors
    planner, ex, names = agent.planner, agent.executive, agent.names
    plan = derive_policy(world, planner)
    drv = Driver(env)
    pos = drv.pos
    out = EpisodeOutcome(False, 0, 0.0, path=[pos],
                         policy=[f'{s.letter}:{s.verb} {world.info[s.letter].label}' for s in plan])
    ex.observe(pos)
    ex.set_policy(agent.encode_policy([s.letter for s in plan]))
    leg_budget = max_leg_moves or 2 * maze.rows * maze.cols
    leg_target, leg_cells, leg_dead, leg_moves, p_t = None, set(), set(), 0, grid.state(pos)

    def fail(reason):
        if ex.state == 'running':
            ex.fail(reason)

    def goal_verb():
        k = len(ex.goals_reached)
        return plan[k].verb if k < len(plan) else 'reach'

    def mode_of(letter, is_goal):
        inf = world.info[letter]
        if is_goal and goal_verb() in ('goto', 'pickup', 'open'):
            return goal_verb()
        if inf.kind in ('door', 'doorway'):
            return 'pass'
        if inf.kind in ('key', 'ball', 'box'):
            return 'adjacent'
        return 'stand'

    def on_key_picked(letter):
        maze.blocked.discard(world.info[letter].cell)
        carrying = drv.u.carrying
        for d in world.doors(locked=True):
            if carrying is not None and carrying.type == 'key' and carrying.color == world.info[d].color:
                maze.closed_doors.discard(d)
                planner.open(d)

    def open_door_ahead(letter) -> bool:
        """Face a door and open it (toggle) unless it is open; True when it is open."""
        cell = world.info[letter].cell
        if drv.open_ahead(cell):
            maze.blocked.discard(cell)
            return True
        return False

    def step_in(letter):
        nonlocal pos
        cell = world.info[letter].cell
        if not open_door_ahead(letter):
            fail(f'{world.info[letter].label} {letter!r} does not open (no matching key?)')
            return
        drv.act(ACT_FORWARD)
        if drv.pos != cell and not drv.done:
            fail(f'could not step into {world.info[letter].label} at {cell}')
            return
        pos = drv.pos
        out.path.append(pos)

    reclose = None
    while ex.state == 'running' and not drv.done:
        if reclose is not None and ex.goal is not None and names[ex.goal] != reclose:
            if reclose in maze.closed_doors:
                planner.close(reclose)
            reclose = None
        if ex.needs_subgoal:
            goal = names[ex.goal]
            if goal in planner.closed and goal_verb() == 'goto':
                planner.open(goal)            # "go to" a locked door: its face is reachable
                reclose = goal
            try:
                _, hv, _ = planner.plan(*ex.subgoal_request())
            except PlanningError as err:
                fail(str(err))
                break
            ex.accept_subgoal(hv)
            if ex.state != 'running':
                break
            # Leg prelude: leaving a door we only faced, toward its far side -> go through.
            cur = names[ex.current]
            inf = world.info[cur]
            sub = names[ex.subgoal]
            if (inf.kind == 'door' and pos != inf.cell and _adjacent(pos, inf.cell)
                    and maze.room_of[pos] not in maze.object_rooms[sub] and sub != cur):
                step_in(cur)
                if ex.state != 'running' or drv.done:
                    break
        sub = names[ex.subgoal]
        target = tuple(ex.target_cell)
        mode = mode_of(sub, ex.subgoal == ex.goal)
        if pos == target:                     # already standing on it (e.g. back at the start)
            ex.observe(pos)
            leg_target = None
            continue
        if mode != 'stand' and _adjacent(pos, target) and not (
                mode == 'pass' and maze.is_free(*target)):
            # Arrival next to an object you cannot (or need not) stand on.
            if mode == 'pass':
                step_in(sub)
                if ex.state != 'running':
                    break
            else:
                drv.face_cell(target)
                if mode == 'pickup':
                    ok, dropped = drv.pickup(target)
                    if dropped is not None:
                        maze.obstacles[dropped] = True     # what was put down is in the way
                    if not ok:
                        fail(f'pickup of {world.info[sub].label} failed')
                        break
                    on_key_picked(sub)
                elif mode == 'open':
                    if not open_door_ahead(sub):
                        fail(f'{world.info[sub].label} {sub!r} does not open')
                        break
            if mode != 'pass':
                ex.observe(target)            # the executive's map query at the object
            else:
                ex.observe(pos)
            leg_target = None
            continue
        if target != leg_target:
            leg_target, leg_cells, leg_dead, leg_moves = target, {pos}, set(), 0
            p_t = grid.state(pos)
        p_star = grid.state(target)
        if lookahead:
            step = lookahead_step(grid, maze, p_star, p_t, pos, drv.dir, leg_cells, leg_dead,
                                  target, mode, limit=leg_budget)
        else:
            touch = maze.touch(pos)
            step = grid.step(p_star, p_t, turn_weighted_gating(touch, drv.dir),
                             path_tracker(pos, touch, leg_cells, leg_dead), bounded=True)
        if step is None:
            fail(f'robot at {pos} is boxed in: every touch sensor reads a wall')
            break
        move = MOVES[step.move]
        expected = _next_cell(pos, move)
        drv.move(move)
        if drv.pos != expected and not drv.done:
            fail(f'move {move} from {pos} was blocked in Minigrid')
            break
        pos, p_t = drv.pos, step.next_state
        out.path.append(pos)
        leg_cells.add(pos)
        leg_moves += 1
        if leg_moves > leg_budget:
            fail(f'dithering: no arrival at {target} within {leg_budget} moves')
            break
        ex.observe(pos)

    if ex.state == 'complete' and not drv.done:
        drv.act(ACT_DONE)                     # missions that ask to declare completion
    out.steps, out.reward = drv.steps, drv.reward
    out.object_path = [f'{n}:{world.info[n].label}' for n in ex.object_path]
    out.success = drv.terminated and drv.reward > 0
    if out.success:
        out.reason = ''
    elif ex.state == 'failed':
        out.reason = ex.reason
    elif drv.truncated:
        out.reason = f'time limit: {drv.steps} steps'
    elif drv.terminated:
        out.reason = 'episode ended without reward (lava or a failed mission)'
    else:
        out.reason = 'policy complete but the mission is not accomplished'
    return out


# --- the BFS oracle ----------------------------------------------------------------------

def oracle_tasks(world: MinigridWorld):
    """The oracle's task: the mission clauses in order, as (verb, candidate cells)."""
    return [(cl.verb, [world.info[c].cell for c in cands])
            for cl, cands in zip(world.clauses, world.candidates)]


def _shortest(u, start, d0, verb, targets, carrying):
    """Dijkstra over (cell, heading) with Minigrid's costs: turn 1, forward 1, entering a
    closed (or, with its key, locked) door 2 (toggle + forward). The goal state is on a
    target for ``reach``, else on a neighbour facing one. Returns (actions, target) or
    None."""
    H, W = u.grid.height, u.grid.width
    targets = set(map(tuple, targets))

    def passable(r, c):
        obj = u.grid.get(c, r)
        if obj is None or obj.type == 'floor':
            return 1
        if obj.type == 'goal':
            return 1 if (verb == 'reach' and (r, c) in targets) else None
        if obj.type == 'door':
            if obj.is_open:
                return 1
            if obj.is_locked:
                ok = carrying is not None and carrying.type == 'key' and carrying.color == obj.color
                return 2 if ok else None
            return 2
        return None

    def reached(r, c, d):
        if verb == 'reach':
            return (r, c) if (r, c) in targets else None
        dr, dc = DIR_DELTA[d]
        return (r + dr, c + dc) if (r + dr, c + dc) in targets else None

    s0 = (start[0], start[1], d0)
    dist, prev = {s0: 0}, {}
    heap = [(0, s0)]
    while heap:
        cost, s = heapq.heappop(heap)
        if cost > dist[s]:
            continue
        hit = reached(*s)
        if hit is not None:
            acts = []
            while s in prev:
                s, a = prev[s]
                acts[:0] = a
            return acts, hit
        r, c, d = s
        nexts = [((r, c, (d - 1) % 4), 1, [ACT_LEFT]), ((r, c, (d + 1) % 4), 1, [ACT_RIGHT])]
        dr, dc = DIR_DELTA[d]
        nr, nc = r + dr, c + dc
        if 0 <= nr < H and 0 <= nc < W:
            w = passable(nr, nc)
            if w is not None:
                nexts.append(((nr, nc, d), w, [ACT_FORWARD] if w == 1 else [ACT_TOGGLE, ACT_FORWARD]))
        for t, w, a in nexts:
            if cost + w < dist.get(t, np.inf):
                dist[t] = cost + w
                prev[t] = (s, a)
                heapq.heappush(heap, (cost + w, t))
    return None


def run_oracle_episode(env, world: MinigridWorld | None = None) -> EpisodeOutcome:
    """The BFS oracle: shortest plans on the full grid (Dijkstra over cell x heading, so
    N/E/S/W moves cost their turns + forward as in Minigrid, plus toggle/pickup), for each
    clause in turn, taking the nearest candidate. A clause out of reach behind locked
    doors, or a locked door to open, first sends it to the nearest key of a locked door."""
    world = world or MinigridWorld.from_env(env)
    drv = Driver(env)
    out = EpisodeOutcome(False, 0, 0.0, path=[drv.pos])

    def run(acts):
        for a in acts:
            drv.act(a)
            out.path.append(drv.pos)
            if drv.done:
                return

    def fetch_key(colors):
        keys = [i.cell for i in world.info.values() if i.kind == 'key' and i.color in colors
                and getattr(drv.u.grid.get(i.cell[1], i.cell[0]), 'type', None) == 'key']
        found = _shortest(drv.u, drv.pos, drv.dir, 'pickup', keys, drv.u.carrying) if keys else None
        if found is None:
            return False
        run(found[0])
        return drv.pickup(found[1])[0]

    for verb, cells in oracle_tasks(world):
        if drv.done:
            break
        locked = [c for c in cells if (verb == 'open' and getattr(
            drv.u.grid.get(c[1], c[0]), 'is_locked', False))]
        carrying = drv.u.carrying
        if locked and not (carrying is not None and carrying.type == 'key' and any(
                drv.u.grid.get(c[1], c[0]).color == carrying.color for c in locked)):
            fetch_key({drv.u.grid.get(c[1], c[0]).color for c in locked})
        found = _shortest(drv.u, drv.pos, drv.dir, verb, cells, drv.u.carrying)
        tries = sum(1 for i in world.info.values() if i.kind == 'key')
        while found is None and tries > 0 and not drv.done:
            # Behind locked doors: fetch the nearest key of a still locked door (through
            # the doors the carried key opens), then plan again; once per key at most.
            tries -= 1
            locked_colors = {i.color for i in world.info.values() if i.kind == 'door' and i.locked
                             and getattr(drv.u.grid.get(i.cell[1], i.cell[0]), 'is_locked', False)}
            if not fetch_key(locked_colors):
                break
            found = _shortest(drv.u, drv.pos, drv.dir, verb, cells, drv.u.carrying)
        if found is None:
            out.reason = f'oracle: no route to {verb} {cells}'
            break
        acts, hit = found
        run(acts)
        if drv.done:
            break
        if verb == 'pickup':
            drv.pickup(hit)
        elif verb == 'open':
            drv.open_ahead(hit)
    if not drv.done and not out.reason:
        drv.act(ACT_DONE)
    out.steps, out.reward = drv.steps, drv.reward
    out.success = drv.terminated and drv.reward > 0
    if not out.success and not out.reason:
        out.reason = f'time limit: {drv.steps} steps' if drv.truncated else 'mission not accomplished'
    return out


# --- rendering ---------------------------------------------------------------------------

def render_episode(env, outcome: EpisodeOutcome, path_png: str, title: str = ''):
    """Save the env's final frame with the agent's path drawn over it as a PNG."""
    from PIL import Image, ImageDraw
    frame = env.unwrapped.get_frame(highlight=False)
    img = Image.fromarray(np.asarray(frame, dtype=np.uint8))
    tile = img.size[0] / env.unwrapped.grid.width
    pts, last = [], None
    for r, c in outcome.path:
        if (r, c) != last:
            pts.append(((c + 0.5) * tile, (r + 0.5) * tile))
            last = (r, c)
    draw = ImageDraw.Draw(img)
    if len(pts) > 1:
        draw.line(pts, fill=(255, 140, 0), width=max(2, int(tile // 8)))
    if pts:
        x, y = pts[0]
        rad = tile / 5
        draw.ellipse([x - rad, y - rad, x + rad, y + rad], outline=(0, 200, 255), width=3)
    if title:
        draw.text((4, 4), title, fill=(255, 255, 255))
    img.save(path_png)
    return path_png
