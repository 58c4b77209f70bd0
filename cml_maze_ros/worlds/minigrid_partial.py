"""Minigrid under partial observability: the agent sees only its 7×7 egocentric view.

``cml-maze minigrid ENV --view partial``. Each step the env's own observation
(``obs['image']``, Minigrid's occlusion rules) is the agent's only input about the world;
with its pose (it knows where it stands and faces, as BabyAIBot does) every visible cell
of the view becomes a world cell of a belief grid: unknown / free / wall / door (state,
colour) / object (type, colour). The belief is a Minigrid grid whose unknown cells are
walls (:class:`Unknown`), so the whole CML chain of the full view (grid conversion,
goal sequence, C_O, the map, C_P with its lookahead, the actions) runs unchanged on what
is known:

* **pursue**: as soon as the belief holds an object for every clause of the mission, the
  chain plans on the belief and acts (:func:`run_chain`);
* **explore**: otherwise the next pose to look from is the nearest (in Minigrid steps:
  turns and moves) from which the view would show an unknown cell (:func:`next_lookout`,
  the same occlusion rules on the belief, unknown cells see-through); the chain walks there
  by CML steps with a goal square put on that cell in its copy of the belief, then the
  agent turns to look (and opens the closed door it faces);
* **replan**: a leg stops when the view reveals an object the mission may need (a door,
  a key, an object fitting a clause) or shows what the lookout was for; a plan that fails
  (a door turns out locked, an object moved) is made again on the new belief. When there
  is nothing left to look at, a locked door whose key is known is opened (the sub-mission
  "open the X door", served by the same chain).
"""
from __future__ import annotations

import numpy as np

from ..core.episode import Episode
from ..core.grid import shared_grid
from ..core.hierarchy import Agent, AgentConfig
from ..core.paths import dijkstra_scan, labels_to
from .minigrid_actions import MinigridEpisodeWorld, clauses_done, hands_needed_first, idle_cells
from .minigrid_belief import Belief, heading_vectors, visible
from .minigrid_driver import Driver, EpisodeOutcome
from .minigrid_env import (ACT_DONE, ACT_DROP, ACT_FORWARD, ACT_LEFT, ACT_PICKUP, ACT_RIGHT,
                           ACT_TOGGLE, MinigridError)
from .minigrid_grid import MinigridWorld, capacity_dim, fits, policy_capacity
from .minigrid_mission import parse_mission, redo_carried
from .minigrid_policy import derive_policy

VIEWS = ('full', 'partial')


def check_view(view: str) -> str:
    if view not in VIEWS:
        raise ValueError(f'unknown --view {view!r}: expected full or partial')
    return view


class PartialView:
    """The env as the agent knows it, for the chain: ``grid`` is the belief, the pose,
    what it carries, the step count and the mission are the agent's own; every step goes
    to the env and its observation into the belief. ``start`` is the pose at reset (BabyAI
    locations, "the ball in front of you", are said from there)."""

    def __init__(self, env):
        self.env, self.real = env, env.unwrapped
        self.belief = Belief(self.real.width, self.real.height)
        self.start = (tuple(int(v) for v in self.real.agent_pos), int(self.real.agent_dir))
        self.mission = str(getattr(self.real, 'mission', '') or '')
        self.see(self.real.gen_obs())

    unwrapped = property(lambda self: self)
    grid = property(lambda self: self.belief.grid)
    agent_pos = property(lambda self: self.real.agent_pos)
    agent_dir = property(lambda self: self.real.agent_dir)
    carrying = property(lambda self: self.real.carrying)
    step_count = property(lambda self: self.real.step_count)
    max_steps = property(lambda self: self.real.max_steps)
    front_pos = property(lambda self: self.real.front_pos)

    def see(self, obs) -> int:
        """One observation into the belief; the agent's own cell, which its view does
        not show, is floor it stands on when it was never seen."""
        x, y = (int(v) for v in self.real.agent_pos)
        if not self.belief.known[y, x]:
            self.belief.known[y, x] = True
            self.belief.grid.set(x, y, None)
        return self.belief.update(obs['image'], (x, y), int(self.real.agent_dir))

    reward, terminated, truncated, fallback_steps = 0.0, False, False, 0
    done_clauses = 0          # the mission's clauses done so far, in the order done
    spare = True              # lookouts leave the doors the mission opens closed

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated

    def step(self, action):
        """One env step (none once the episode is over) and its view into the belief."""
        if self.done:
            return None, 0.0, self.terminated, self.truncated, {}
        obs, reward, term, trunc, info = self.env.step(action)
        self.reward += float(reward)
        self.terminated, self.truncated = bool(term), bool(trunc)
        self.see(obs)
        return obs, reward, term, trunc, info

    def snapshot(self, mission: str | None = None, goal_at=None) -> 'Snapshot':
        """A still copy of the belief for the chain's grid conversion; ``goal_at`` (x, y)
        puts a goal square there (and removes the others): where to walk to look; the
        doors the mission asks to open are walls on such a walk. Locked doors of the key
        it carries are closed doors in the copy."""
        from minigrid.core.world_object import Door, Goal, Wall
        grid = self.belief.grid.copy()
        held = self.real.carrying
        for x, y, obj in list(self.belief.objects()):   # the key it carries opens them
            if (obj.type == 'door' and obj.is_locked and held is not None
                    and held.type == 'key' and held.color == obj.color):
                grid.set(x, y, Door(obj.color, is_open=False, is_locked=False))
        if goal_at is not None:
            for x, y in spared_doors(self):
                grid.set(x, y, Wall())
            for x, y, obj in list(self.belief.objects()):
                if obj.type == 'goal':
                    grid.set(x, y, None)
            grid.set(*goal_at, Goal())
        room = getattr(self.real, 'room_from_pos', None)
        return Snapshot(grid, self.real.agent_pos, int(self.real.agent_dir),
                        self.mission if mission is None else mission, self.real.carrying,
                        self.start, room, unknown=~self.belief.known)


class Snapshot:
    """The belief as a reset env for MinigridWorld.from_env (see PartialView.snapshot)."""

    def __init__(self, grid, agent_pos, agent_dir, mission, carrying, start, room_from_pos,
                 unknown):
        self.grid, self.agent_pos, self.agent_dir = grid, agent_pos, agent_dir
        self.mission, self.carrying, self.start = mission, carrying, start
        self.unknown = unknown              # [y, x]: cells never seen
        if room_from_pos is not None:       # BabyAI's rooms; from_env asks hasattr
            self.room_from_pos = room_from_pos


class PartialWorld(MinigridWorld):
    """MinigridWorld on a belief: locations are said from the pose at reset; cells never
    seen are walls to the maze but no side of a doorway (a gap between a wall and the
    unknown is most often floor beside floor not seen yet)."""

    @staticmethod
    def _unsure(u):
        return getattr(u, 'unknown', None)

    @staticmethod
    def match_clause(u, items, clause, start, start_dir):
        (x, y), d = u.start
        return MinigridWorld.match_clause(u, items, clause, ((y, x), d))


# --- where to look from -------------------------------------------------------------------

_V = np.arange(7)
_VX, _VY = np.meshgrid(_V, _V, indexing='ij')        # [vx, vy]


class Lookouts:
    """The belief as the search for a pose to look from sees it: ``hides[y, x]`` (a
    known cell one cannot see past), ``unknown[y, x]``, and the closed doors the agent
    could open (``openable``: not locked, or it carries their key; not a door the
    mission asks to open, :func:`spared_doors`)."""

    def __init__(self, view: PartialView, clear: bool = False):
        b, spare = view.belief, spared_doors(view)
        self.clear = clear          # (what is carried is put down before each pickup: _walk)
        self.b, self.H, self.W = b, b.height, b.width
        self.unknown = ~b.known
        self.hides = np.zeros((self.H, self.W), dtype=bool)
        self.openable = np.zeros((self.H, self.W), dtype=bool)
        held = view.carrying
        for x, y, obj in b.objects():
            if obj.type == 'door' and not obj.is_open:
                self.hides[y, x] = True
                self.openable[y, x] = (x, y) not in spare and (not obj.is_locked or (
                    held is not None and held.type == 'key' and held.color == obj.color))
        for x in range(self.W):
            for y in range(self.H):
                obj = b.grid.get(x, y)
                if b.known[y, x] and obj is not None and obj.type == 'wall':
                    self.hides[y, x] = True

    def gain(self, x: int, y: int, heading: int) -> int:
        """Unknown cells the view from (x, y, heading) would show, unknown cells counted
        see-through and the closed door ahead as opened."""
        (dx, dy), (rx, ry) = heading_vectors(heading)
        X = x + dx * (6 - _VY) + rx * (_VX - 3)
        Y = y + dy * (6 - _VY) + ry * (_VX - 3)
        inside = (X >= 0) & (X < self.W) & (Y >= 0) & (Y < self.H)
        Xc, Yc = np.clip(X, 0, self.W - 1), np.clip(Y, 0, self.H - 1)
        unknown = inside & self.unknown[Yc, Xc]
        if not unknown.any():
            return 0
        opaque = ~inside | self.hides[Yc, Xc]
        fx, fy = x + dx, y + dy
        if 0 <= fx < self.W and 0 <= fy < self.H and self.openable[fy, fx]:
            opaque[3, 5] = False
        return int((visible(opaque) & unknown).sum())

    def enter_cost(self, x: int, y: int) -> int | None:
        """Steps to enter a cell from its neighbour (1; 2 through a closed door one can
        open, or, with ``clear``, onto a ball, box or key picked up on the way), None when
        it cannot be entered."""
        if not (0 <= x < self.W and 0 <= y < self.H) or not self.b.known[y, x]:
            return None
        obj = self.b.grid.get(x, y)
        if obj is None or (obj.can_overlap() and obj.type != 'lava'):
            return 1
        if obj.type == 'door' and self.openable[y, x]:
            return 2
        return 2 if self.clear and obj.type in ('ball', 'box', 'key') else None


HORIZON = 16       # steps beyond the nearest lookout where a better one is looked for
OVERHEAD = 6       # steps a lookout costs besides the way there (the stop, the turn to look)


def next_lookout(view: PartialView, skip=frozenset(), clear: bool = False):
    """The pose (x, y, heading) to look from next, and the Minigrid actions that get
    there: of the poses within HORIZON steps (turns, moves, door toggles) of the nearest
    one from which the view shows unknown cells (not on a door, not in ``skip``), the one
    that shows the most per step. ``clear``: a ball, box or key in the way is picked
    up. None when there is none."""
    look = Lookouts(view, clear)
    x0, y0 = (int(v) for v in view.agent_pos)
    start = (x0, y0, int(view.agent_dir))
    back, best, first = {}, None, None
    for cost, (x, y, d) in dijkstra_scan([start], lambda s: _moves(look, *s), back):
        if first is not None and cost > first + HORIZON:
            break
        obj = view.belief.grid.get(x, y)
        gain = 0 if (obj is not None and obj.type == 'door') or (x, y, d) in skip \
            else look.gain(x, y, d)
        if gain:
            first = cost if first is None else first
            score = gain / (cost + OVERHEAD)
            if best is None or score > best[0]:
                best = (score, (x, y, d))
    return None if best is None else (best[1], labels_to(back, best[1]))


def _moves(look: Lookouts, x: int, y: int, d: int):
    """(next pose, steps, Minigrid actions) of the moves from a pose."""
    (dx, dy), _ = heading_vectors(d)
    out = [((x, y, (d + 1) % 4), 1, (ACT_RIGHT,)), ((x, y, (d - 1) % 4), 1, (ACT_LEFT,))]
    step = look.enter_cost(x + dx, y + dy)
    if step is not None:
        obj = look.b.grid.get(x + dx, y + dy)
        first = ACT_TOGGLE if obj is not None and obj.type == 'door' else ACT_PICKUP
        out.append(((x + dx, y + dy, d), step, (first,) * (step - 1) + (ACT_FORWARD,)))
    return out


# --- the chain on the belief --------------------------------------------------------------

class Replan(Exception):
    """The view showed what makes the current leg moot: plan again on the new belief."""


def mission_clauses(mission: str):
    """The mission's clauses, or None (then the task is the goal square)."""
    try:
        return parse_mission(mission)
    except MinigridError:
        return None


def mission_seen(view: PartialView) -> bool:
    """Does the belief hold an object for every clause of the mission?"""
    objs = [o for _, _, o in view.belief.objects()]
    clauses = mission_clauses(view.mission)
    if clauses is None:
        return any(o.type == 'goal' for o in objs)
    held = view.carrying
    return all(any(fits(o, cl.desc) for o in objs) or (held is not None and fits(held, cl.desc))
               for cl in clauses)


def sightings(view: PartialView) -> set:
    """What the mission may need, as seen: objects fitting a clause, keys, boxes."""
    clauses = mission_clauses(view.mission) or []
    out = set()
    for x, y, o in view.belief.objects():
        if o.type in ('key', 'box', 'goal') or any(fits(o, cl.desc) for cl in clauses):
            out.add((x, y, o.type, o.color))
    return out


def spared_doors(view) -> set:
    """With a mission that asks to open a door, every closed door is left closed while
    looking around (BabyAI counts an "open" only when the agent's toggle opens the door,
    and its strict levels fail on opening another), until nothing else is left to look
    at (``view.spare`` False)."""
    if not view.spare or not any(cl.verb == 'open' for cl in mission_clauses(view.mission) or []):
        return set()
    return {(x, y) for x, y, o in view.belief.objects() if o.type == 'door' and not o.is_open}


def merge_repeats(plan) -> list:
    """A "go to" followed by another step at the same object is that step alone: the
    executive counts a goal it stands at as reached at once, so the second step's action
    would never be done, and acting at an object faces it, which is the "go to"."""
    return [s for i, s in enumerate(plan)
            if not (s.verb == 'goto' and i + 1 < len(plan) and plan[i + 1].letter == s.letter)]


def build_chain(snap: Snapshot, done: int = 0):
    """The full view's agent on a snapshot of the belief: world, agent, goal sequence for
    the mission's clauses after the first ``done``. Keys, balls and boxes the sequence
    does not use are read again as obstacles (as the full view does). MinigridError when
    the belief holds no plan yet."""
    world = PartialWorld.from_env(snap, skip=done)
    config = AgentConfig(d=capacity_dim(len(world.info)))
    grid = shared_grid(world.maze.rows, world.maze.cols, config.d, config.seed)
    agent = Agent(world.maze, config, grid=grid, landmarks=False)
    plan = merge_repeats(derive_policy(world, agent.planner))
    idle = idle_cells(world, plan)
    if idle:
        try:
            again = PartialWorld.from_env(snap, idle=idle, skip=done)
            other = Agent(again.maze, config, grid=grid, landmarks=False)
            return again, other, merge_repeats(derive_policy(again, other.planner))
        except MinigridError:
            pass
    return world, agent, plan


def put_down_to_plan(view: PartialView) -> bool:
    """No plan while something is carried: what is in hand may be what a clause names (an
    object picked up to clear the way is the Y of "put X next to Y"), and the grid holds
    only what lies on it. Put it down beside the robot (the next chain lists its pickup
    again, redo_carried); True when it was."""
    return view.carrying is not None and Driver(view).drop_aside() is not None


class BeliefEpisodeWorld(MinigridEpisodeWorld):
    """The Minigrid world of the episode loop, acting on the belief. An "open" goal
    whose door stands open already (opened while looking around, or passed on the way)
    is closed and opened again: BabyAI counts the toggle that opens it."""

    believed = True


def moved(view: PartialView, world, steps, cleared) -> bool:
    """Has an object that later ``steps`` of the goal sequence go to, one the sequence
    clears out of the way first (``cleared``), left the cell the plan knows it at, not
    into the agent's hands? The plan is then made again on the belief, which knows where
    it was put down."""
    held = view.carrying
    for step in steps:
        inf = world.info[step.letter]
        if inf.kind not in ('key', 'ball', 'box') or step.letter not in cleared:
            continue
        obj = view.belief.grid.get(inf.cell[1], inf.cell[0])
        here = obj is not None and (obj.type, obj.color) == (inf.kind, inf.color)
        if not here and not (held is not None and (held.type, held.color) == (inf.kind, inf.color)):
            return True
    return False


def unseen_around(snap: Snapshot, cells) -> list:
    """(x, y) of the cells never seen next to the plan's objects (``cells``: (row, col)):
    once one is seen, the way to that object may be other than planned."""
    unknown = snap.unknown
    H, W = unknown.shape
    out = set()
    for r, c in cells:
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            y, x = r + dr, c + dc
            if 0 <= y < H and 0 <= x < W and unknown[y, x]:
                out.add((x, y))
    return sorted(out)


def run_chain(view: PartialView, snap: Snapshot, stop=None, declare: bool = False):
    """The core episode loop (C_O, the map, C_P with lookahead, Minigrid's actions) on
    the belief, acting in the env. ``stop()`` is asked after each move, whether an
    object later goals go to has moved (:func:`moved`), and whether a cell next to one of
    the plan's objects that the plan did not know has been seen (:func:`unseen_around`:
    the way there may differ); each raises :class:`Replan`.
    ``declare``: this is the mission's own chain: it plans the clauses not done yet
    (``view.done_clauses``, which it updates; what is carried is put down first when the
    plan needs the hands before it would be, as the full view does) and says done when
    the goal sequence is complete (the missions that ask for it); 'rest' when a complete
    goal sequence stopped short of the mission (a later clause may name an object put down
    where the robot chose: derived once the world is read again). Returns (executive
    state, reason)."""
    before = 0
    if declare:
        before = view.done_clauses = redo_carried(view.mission, view.done_clauses)
    world, agent, plan = build_chain(snap, before)
    drv = Driver(view)
    if declare and view.carrying is not None and hands_needed_first(plan) \
            and drv.drop_aside() is not None:
        snap = view.snapshot()               # ``before`` lists its pickup (redo_carried)
        world, agent, plan = build_chain(snap, before)
    cleared = {s.letter for s in plan if s.verb == 'clear'}
    around = unseen_around(snap, [world.info[s.letter].cell for s in plan])

    def on_move(_agent, _cell):
        later = plan[len(agent.executive.goals_reached) + 1:]
        if (stop is not None and stop()) or moved(view, world, later, cleared) or any(
                view.belief.known[y, x] for x, y in around):
            raise Replan()

    episode = Episode(agent, BeliefEpisodeWorld(drv, world, agent, plan), tracker='pockets',
                      lookahead=True, on_move=on_move, leg_slack=2)   # as the full view
    letters = [s.letter for s in plan]
    budget = agent.executive.leg_budget * (len(letters) + 1) * 4
    try:
        episode.run(letters, drv.pos, max_moves=max(budget, int(view.max_steps)),
                    chunk=policy_capacity(agent.config.d))
    finally:                 # what was done stays done when the plan is made again
        if declare:
            view.done_clauses = clauses_done(plan, agent.executive.goals_reached, before)
    ex = agent.executive
    if ex.state == 'complete' and declare and not view.done:
        if view.done_clauses < max(world.order, default=before - 1) + 1:
            return 'rest', 'the goal sequence stopped short of the mission'
        drv.act(ACT_DONE)
    return ex.state, ex.reason


# --- one episode --------------------------------------------------------------------------

MAX_ROUNDS = 400          # plans made in one episode (the env's step limit comes first)


def look_from(view: PartialView, pose, route, walk: bool = False) -> bool:
    """Go to a lookout pose by CML steps (the chain toward a goal square put on its cell;
    Minigrid's own ``route`` when the chain has no plan there), face its heading, open the
    closed door ahead if it may (Lookouts.openable). Stops early (Replan) once the pose
    has nothing left to show or the mission's objects are seen anew. ``walk``: the route
    itself (it picks up what is in the way). True when the view showed something new."""
    x, y, d = pose
    known, seen = int(view.belief.known.sum()), sightings(view)

    def stop():
        return (Lookouts(view).gain(x, y, d) == 0
                or (mission_seen(view) and not sightings(view) <= seen))

    if walk:
        view.fallback_steps += _walk(view, route, stop)
        _set_down(view)
    elif (x, y) != tuple(int(v) for v in view.agent_pos):
        try:
            run_chain(view, view.snapshot(mission='', goal_at=(x, y)), stop)
        except Replan:
            return True
        except MinigridError:
            view.fallback_steps += _walk(view, route, stop)
    if (x, y) == tuple(int(v) for v in view.agent_pos) and not view.done:
        drv = Driver(view)
        drv.face(d)
        fx, fy = (int(v) for v in view.front_pos)
        if 0 <= fx < view.belief.width and 0 <= fy < view.belief.height and Lookouts(
                view).openable[fy, fx]:
            drv.act(ACT_TOGGLE)
    return int(view.belief.known.sum()) > known or not sightings(view) <= seen


def _put_down(view: PartialView, turns=(1, -1, 0, 2), by_doors: bool = False) -> bool:
    """Put down what is carried on a free neighbour, trying the headings ``turns`` away
    from the robot's in turn (sides first), next to no door unless ``by_doors``. True
    when it was put down."""
    doors = {(x, y) for x, y, o in view.belief.objects() if o.type == 'door'}
    x, y = (int(v) for v in view.agent_pos)
    for turn in turns:
        d = (int(view.agent_dir) + turn) % 4
        (dx, dy), _ = heading_vectors(d)
        f = (x + dx, y + dy)
        if (view.carrying is None or not view.belief.known[f[1], f[0]]
                or view.belief.grid.get(*f) is not None
                or (not by_doors and any(abs(f[0] - a) + abs(f[1] - b) == 1
                                         for a, b in doors))):
            continue
        Driver(view).face(d)
        view.step(ACT_DROP)
        return view.carrying is None
    return False


def _walk(view: PartialView, route, stop) -> int:
    """Minigrid's actions of a route, until ``stop()``; returns the steps made. A second
    object to pick up on the way (one is carried at a time) is had by putting the one
    in hand down beside or behind the robot first, facing the way on again."""
    steps = view.step_count
    for action in route:
        if view.done or stop():
            break
        if action == ACT_PICKUP and view.carrying is not None:
            d = int(view.agent_dir)
            if not _set_down(view, (1, -1, 2)):
                break
            Driver(view).face(d)
        view.step(action)
    return view.step_count - steps


def _set_down(view: PartialView, turns=(1, -1, 0, 2)) -> bool:
    """Put what is carried down: beside the robot (``turns`` from its heading, a cell next
    to no door first), else walk back over known floor to a free cell and come back
    (Driver.drop_away). True when it was put down."""
    return (_put_down(view, turns) or _put_down(view, turns, by_doors=True)
            or Driver(view).drop_away() is not None)


def _key_colours(view: PartialView) -> set:
    """The colours of the keys seen or carried."""
    keys = {o.color for _, _, o in view.belief.objects() if o.type == 'key'}
    if view.carrying is not None and view.carrying.type == 'key':
        keys.add(view.carrying.color)
    return keys


def open_locked(view: PartialView, tried: set) -> bool:
    """Nothing left to look at: open a locked door whose key is seen or carried (the
    sub-mission "open the X door", by the chain). False when there is none to try."""
    keys = _key_colours(view)
    for x, y, obj in list(view.belief.objects()):
        if obj.type == 'door' and obj.is_locked and obj.color in keys and (x, y) not in tried:
            tried.add((x, y))
            snap = view.snapshot(mission=f'open the {obj.color} door')
            for ox, oy, other in list(view.belief.objects()):   # this door, no other
                if other.type == 'door' and (ox, oy) != (x, y) and other.color == obj.color:
                    snap.grid.set(ox, oy, _recoloured(other))
            try:
                run_chain(view, snap)
            except MinigridError:
                continue
            except Replan:
                pass
            return True
    return False


def open_a_box(view: PartialView, tried: set) -> bool:
    """Nothing left to look at and a locked door whose key is nowhere in sight: go to the
    nearest box not opened yet that the mission does not name (the sub-mission "go to the
    X box", by the chain) and open it (the view then shows what it held). False when
    there is none to try."""
    keys = _key_colours(view)
    if not any(o.type == 'door' and o.is_locked and o.color not in keys
               for _, _, o in view.belief.objects()):
        return False
    clauses = mission_clauses(view.mission) or []
    for x, y, obj in list(view.belief.objects()):
        if obj.type != 'box' or (x, y) in tried or any(fits(obj, cl.desc) for cl in clauses):
            continue
        tried.add((x, y))
        try:
            state, _ = run_chain(view, view.snapshot(mission=f'go to the {obj.color} box'))
        except MinigridError:
            continue
        except Replan:
            return True
        drv = Driver(view)
        front = drv.front()
        if state == 'complete' and front is not None and front.type == 'box':
            tried.add(tuple(int(v) for v in view.real.front_pos))
            drv.act(ACT_TOGGLE)
        return True
    return False


def _recoloured(door):
    """A copy of a door in another colour (the sub-mission's door is the only one of
    its colour); a locked one stays locked."""
    from minigrid.core.world_object import Door
    from .minigrid_env import COLOR_NAMES
    colour = next(c for c in COLOR_NAMES if c != door.color)
    return Door(colour, is_open=door.is_open, is_locked=door.is_locked)


def run_partial_episode(env) -> EpisodeOutcome:
    """One episode on a reset env with the 7×7 view as the only input (module doc):
    pursue the mission by the chain as soon as the belief holds its objects, else look
    from the nearest lookout; plan again whenever the view changes the picture."""
    view = PartialView(env)
    skip, doors, boxes, tried, reason = set(), set(), set(), None, ''
    for _ in range(MAX_ROUNDS):
        if view.done:
            break
        if mission_seen(view) and tried != view.belief.state():
            tried = view.belief.state()
            try:
                state, why = run_chain(view, view.snapshot(), declare=True)
                if view.done or state == 'complete':
                    break
                reason = why
                if state == 'rest':
                    tried = None             # the rest of the mission, planned at once
                continue
            except Replan:
                continue
            except MinigridError as err:
                reason = str(err)
                if put_down_to_plan(view):
                    tried = None
                    continue
        found = next_lookout(view, skip)
        if found is None:
            if open_locked(view, doors) or open_a_box(view, boxes):
                continue
            if view.spare and spared_doors(view):
                view.spare = False
                continue
            found = next_lookout(view, skip, clear=True)
            if found is not None:            # the way on is blocked: carry it along
                if not look_from(view, *found, walk=True):
                    skip.add(found[0])
                continue
            reason = f'nothing left to see; {reason or "the mission is not in sight"}'
            break
        if not look_from(view, *found):
            skip.add(found[0])
    return _outcome(view, reason)


def _outcome(view: PartialView, reason: str) -> EpisodeOutcome:
    success = view.terminated and view.reward > 0
    if success:
        return EpisodeOutcome(True, int(view.step_count), view.reward)
    if view.truncated:
        reason = f'time limit: {view.step_count} steps ({reason})' if reason else 'time limit'
    elif view.terminated:
        reason = 'episode ended without reward'
    return EpisodeOutcome(bool(success), int(view.step_count), view.reward,
                          reason or 'mission not accomplished')


# --- the suite's partial-view column ------------------------------------------------------

def partial_seed(env, seed: int, tally):
    """One seed of ``cml-maze minigrid --all --view partial``: a freshly reset episode with
    the 7×7 view only, into ``tally`` (success, steps); a refused mission is a failure."""
    from .minigrid_env import reset_env
    reset_env(env, seed)
    try:
        out = run_partial_episode(env)
        tally.add(out.success, out.steps)
    except MinigridError:
        tally.add(False, env.unwrapped.step_count)


def partial_summary(rows) -> dict:
    """Ours with the 7×7 view against BabyAIBot (the same view), over the BabyAI levels
    both ran: levels where ours is at least the bot's success, and mean steps summed over
    the levels (all of them, and those both solve). Empty without a partial column."""
    both = [r for r in rows if r.partial_success is not None and r.bot_success is not None]
    if not both:
        return {}
    solved = [r for r in both if r.partial_success >= 0.99 and r.bot_success >= 0.99]
    return {'partial_levels': len(both),
            'partial_at_least_bot': sum(r.partial_success >= r.bot_success - 1e-9 for r in both),
            'partial_below_bot': [r.env_id for r in both
                                  if r.partial_success < r.bot_success - 1e-9],
            'partial_steps_total': float(sum(r.partial_steps for r in both)),
            'bot_steps_total': float(sum(r.bot_steps for r in both)),
            'partial_both_solved': len(solved),
            'partial_steps_both': float(sum(r.partial_steps for r in solved)),
            'bot_steps_partial_both': float(sum(r.bot_steps for r in solved))}


def partial_table(rows) -> list:
    """The markdown section of the partial-view column (no lines without one)."""
    ran = [r for r in rows if r.partial_success is not None]
    if not ran:
        return []
    s = partial_summary(rows)
    out = ['', '## Partial view: ours and BabyAIBot, both with the 7×7 view', '',
           "`--view partial`: our agent's only input is the env's 7×7 egocentric observation "
           '(`worlds/minigrid_partial.py`); the bot explores under the same view.', '']
    if s:
        out += [f"On {s['partial_levels']} BabyAI levels ours is at least the bot's success on "
                f"{s['partial_at_least_bot']}; mean steps summed over the levels: ours "
                f"{s['partial_steps_total']:.1f}, bot {s['bot_steps_total']:.1f} (on the "
                f"{s['partial_both_solved']} both solve: {s['partial_steps_both']:.1f} vs "
                f"{s['bot_steps_partial_both']:.1f}).", '']
    out += ['| env | ours partial success | ours partial steps | bot success | bot steps '
            '| ours full-view steps |', '|---|---|---|---|---|---|']

    def f(x, fmt='.2f'):
        return '–' if x is None else format(x, fmt)

    for r in ran:
        out.append(f'| {r.env_id} | {f(r.partial_success)} | {f(r.partial_steps, ".1f")} '
                   f'| {f(r.bot_success)} | {f(r.bot_steps, ".1f")} | {f(r.ours_steps, ".1f")} |')
    return out
