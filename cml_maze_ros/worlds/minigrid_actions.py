"""Actions: the Minigrid world of the core episode loop, and the episode itself.

The robot drives the env through a :class:`~.minigrid_driver.Driver`.
:class:`MinigridEpisodeWorld` is the core
:class:`~cml_maze_ros.core.episode.World` of a Minigrid episode: the touch sensors
weighted by the turns a move costs, the actions at an arrival (face and pick up a key,
open a door, step through it, face a "go to" goal); in imagination (the lookahead) an
arrival is the core TurningWorld's, as the node graph's grid_planner imagines it. An
episode (:func:`run_cml_episode`) is then the core's one loop
(:class:`~cml_maze_ros.core.episode.Episode`): the executive decodes the policy and asks
C_O for subgoals, the map gives their positions and C_P steps toward them.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..core.episode import ActionFailed, Episode, TurningWorld, adjacent, next_cell
from ..core.world import MOVES
from ..core.grid import shared_grid
from ..core.hierarchy import Agent, AgentConfig
from .minigrid_env import (ACT_DONE, ACT_FORWARD, ACT_LEFT, ACT_TOGGLE, COLOR_NAMES,
                           DIR_DELTA, MOVE_TO_DIR, MinigridError)
from .minigrid_driver import Driver, EpisodeOutcome
from .minigrid_grid import MinigridWorld, capacity_dim, policy_capacity
from .minigrid_mission import redo_carried
from .minigrid_clearing import blocker_route
from .minigrid_policy import cut_off, derive_policy, may_open


# Goal verbs done by an action next to the goal: face it, then go-to (nothing more),
# pickup, open (a door), dropnext (put the carried object next to it), clear (pick up what
# is in the way), dropat (put it down on its spot), openbox (open it, take what it holds).
ACTIONS = ('goto', 'pickup', 'open', 'dropnext', 'clear', 'dropat', 'openbox')


class MinigridEpisodeWorld(TurningWorld):
    """A reset Minigrid env as the world of the core episode loop (see module docstring).

    ``plan`` is the goal sequence (derive_policy): its verbs say what to do at each goal
    (go to = face it, pick up, open); other subgoals are doors to pass, keys and balls to
    stand next to, cells to stand on.
    """

    def __init__(self, drv: Driver, world: MinigridWorld, agent: Agent, plan):
        super().__init__(world.maze)
        self.drv, self.world, self.agent, self.plan = drv, world, agent, plan
        self.reclose = None             # a locked door opened in C_O for a "go to" it
        self.moving = False             # objects move by themselves (refresh)
        # cells nothing is put down on: doors, doorways, the start, spots (a key, ball or
        # box once picked up leaves floor behind, and the grid says when it is gone)
        self._letter_cells = {i.cell for i in world.info.values()
                              if i.kind not in ('key', 'ball', 'box')}
        self._door_cells = {i.cell for i in world.info.values() if i.kind in ('door', 'doorway')}
        self._drop_memo = {}
        # cells whose obstacle flag refresh leaves alone: the maze objects' own cells, but
        # the start's and doorways' (empty floor, where a moving object may stand)
        self.fixed_cells = np.zeros(world.maze.shape, dtype=bool)
        for inf in world.info.values():
            self.fixed_cells[inf.cell] = inf.kind not in ('start', 'doorway')
        # Spots are goals, never waypoints: closed in C_O's gating but while one is the goal
        # or the robot stands on it (goal_only: the layout's in the graph, MinigridSim).
        self.goal_only = spot_names(world)
        agent.planner.goal_only = set(self.goal_only)

    @property
    def heading(self) -> int:
        return self.drv.dir

    @property
    def done(self) -> bool:
        return self.drv.done

    def outcome(self):
        return self.drv.verdict()

    def move(self, cell, move: str):
        """Turn to face the move, look again (objects may have moved meanwhile), and go
        forward only into a cell one may enter: a collision ends a Minigrid episode."""
        expected, steps = next_cell(cell, move), self.drv.steps
        self.drv.face(MOVE_TO_DIR[move])
        self.refresh()
        ahead = self.drv.front()
        if self.drv.done or (ahead is not None and not ahead.can_overlap()):
            if self.drv.steps == steps and not self.drv.done:   # nothing moved meanwhile
                if not (self.moving and self.wait()):
                    raise ActionFailed(f'move {move} from {cell} runs into a {ahead.type}')
            return cell                        # the way is taken now: plan again from here
        self.drv.act(ACT_FORWARD)
        self.refresh()
        if self.drv.pos != expected and not self.drv.done and not self.moving:
            raise ActionFailed(f'move {move} from {cell} was blocked in Minigrid')
        return self.drv.pos

    def wait(self) -> bool:
        """Objects that move (Dynamic-Obstacles) in the way: wait a step, which lets them
        move, rather than give up -- a toggle facing a ball or empty floor (it changes
        nothing), else a turn on the spot."""
        if not self.moving or self.drv.done:
            return False
        ahead = self.drv.front()
        self.drv.act(ACT_TOGGLE if ahead is None or ahead.type in ('ball', 'wall') else ACT_LEFT)
        self.refresh()
        return True

    def touch(self, cell):
        """The touch sensors; where objects move by themselves, a cell one of them stands
        on now counts as open (it will likely have moved on when the robot gets there;
        the move itself looks again before it steps)."""
        if not self.moving:
            return self.maze.touch(cell)
        maze, out = self.maze, []
        for m in MOVES:
            n = next_cell(cell, m)
            out.append(int(maze.in_bounds(*n) and not maze.walls[n] and n not in maze.blocked
                           and not (maze.obstacles[n] and self.fixed_cells[n])))
        return np.array(out, dtype=np.int8)

    def closed_cells(self) -> set:
        """The cells off the walls that the touch sensors read as closed now (objects,
        closed doors, obstacles; where objects move by themselves, the fixed ones only)."""
        maze = self.maze
        out = {tuple(int(v) for v in c) for c in np.argwhere(self._closed_obstacles())}
        out |= {tuple(c) for c in maze.blocked}
        return out | {maze.objects[d] for d in maze.closed_doors}

    def closed_key(self):
        """What :meth:`closed_cells` depends on, cheap to compare (the sim asks each step
        whether the layout changed)."""
        maze = self.maze
        return (self._closed_obstacles().tobytes(), frozenset(maze.blocked),
                frozenset(maze.closed_doors))

    def _closed_obstacles(self) -> np.ndarray:
        maze = self.maze
        obstacles = maze.obstacles & self.fixed_cells if self.moving else maze.obstacles
        return obstacles & ~maze.walls

    def refresh(self):
        """Read the grid's objects that are not maze objects again into the obstacles:
        objects that move by themselves (Dynamic-Obstacles) are where they are now, and
        ``moving`` says that some did."""
        u, maze = self.drv.u, self.maze
        grid = u.grid                           # grid.grid: the cells, row by row
        now = np.fromiter((o is not None and o.type not in ('wall', 'lava', 'floor')
                           for o in grid.grid), dtype=bool,
                          count=grid.width * grid.height).reshape(grid.height, grid.width)
        now &= ~self.fixed_cells & ~maze.walls
        old = maze.obstacles & ~self.fixed_cells
        if not np.array_equal(now, old):
            self.moving = True
            maze.obstacles = now | (maze.obstacles & self.fixed_cells)

    # -- what to do at the subgoal ---------------------------------------------------------
    def goal_verb(self) -> str:
        k = len(self.agent.executive.goals_reached)
        return self.plan[k].verb if k < len(self.plan) else 'reach'

    def mode(self) -> str:
        """How the current subgoal is reached: goto / pickup / open (a goal's verb), pass
        (a door), adjacent (a key, ball or box on the way), stand (anything else)."""
        ex = self.agent.executive
        letter = self.agent.names[ex.subgoal]
        inf = self.world.info[letter]
        if ex.subgoal == ex.goal and self.goal_verb() in ACTIONS:
            return self.goal_verb()
        if inf.kind in ('door', 'doorway'):
            return 'pass'
        if inf.kind in ('key', 'ball', 'box'):
            return 'adjacent'
        return 'stand'

    # The lookahead imagines the arrival as the node graph's grid_planner does (the core
    # TurningWorld's arrived / arrival_cost, inherited: next to a cell one cannot stand on,
    # facing it; onto any other), whatever the leg's mode: one rule for both sides, so the
    # in-process episode and the graph choose the same moves. The world's own test of an
    # arrival (:meth:`reached`) says where the action is made.

    def reached(self, cell, target) -> bool:
        """Is the robot at ``cell`` where the leg's subgoal at ``target`` is reached, its
        mode (:meth:`mode`) taken into account: standing on it, next to it, or (putting
        something down next to it) at a drop cell? The sim's test before its action at an
        arrival (MinigridSim.arrive); :meth:`arrive` itself makes the same test."""
        mode = self.mode()
        if mode == 'stand' or (mode == 'pass' and self.maze.is_free(*target)):
            return tuple(cell) == tuple(target)
        if mode == 'dropnext':
            return bool(self.drop_cells(cell, target))
        return adjacent(cell, target)

    def drop_cells(self, cell, target) -> list:
        """Empty floor cells next to both the robot's ``cell`` and ``target``: where what is
        carried can be put down next to the target (no maze object's cell, so no door,
        doorway or start is ever blocked by it)."""
        out = self._floor_next_to(cell, target)
        if out and tuple(target) not in self._door_cells and self._some_drop_keeps_the_way(target):
            out = [f for f in out if self.next_goal_reachable(cell, f)]
        if not out and tuple(target) in self._door_cells and adjacent(cell, target):
            out = self._drops_from_door(cell, target)
        return out       # next to a door, drop_next puts it down from inside the door

    def _drops_from_door(self, cell, door) -> list:
        """Standing before a door with no floor beside both: the cells next to the door
        that the robot puts something down on from inside it, its own cell (stepping in
        and facing back) or the far doorstep (stepping in)."""
        barred, u = self._drop_barred(), self.drv.u
        far = (2 * door[0] - cell[0], 2 * door[1] - cell[1])
        own = [tuple(cell)] if tuple(cell) not in barred else []
        if (self.maze.in_bounds(*far) and self.maze.is_free(*far) and far not in barred
                and u.grid.get(far[1], far[0]) is None):
            return own + [far]
        return own

    def _drop_cost(self, cell, f) -> int:
        """Turns (and steps) before putting something down on ``f`` from ``cell``, the robot
        as it stands (its first action counted)."""
        if f == tuple(cell):
            return 3                               # into the door, face back
        if not adjacent(cell, f):
            return 1                               # into the door: the far doorstep ahead
        return self.drv.drop_turns(DIR_DELTA.index((f[0] - cell[0], f[1] - cell[1])))

    def _drop_barred(self) -> set:
        """Maze objects' cells nothing is put down on (the start too, unless no goal after
        this one is the start: no way back to it is needed then)."""
        later = self.plan[len(self.agent.executive.goals_reached) + 1:]
        if all(s.letter != 'h' for s in later):
            return self._letter_cells - {self.world.start}
        return self._letter_cells

    def _floor_next_to(self, cell, target) -> list:
        u, out = self.drv.u, []
        letters = self._drop_barred()
        for dr, dc in DIR_DELTA:
            f = (cell[0] + dr, cell[1] + dc)
            if (adjacent(f, target) and self.maze.is_free(*f) and f not in letters
                    and u.grid.get(f[1], f[0]) is None):
                out.append(f)
        return out

    def _some_drop_keeps_the_way(self, target) -> bool:
        """Is there a cell next to ``target`` to put the object down on, and one to stand
        on beside it, that leave the next goal in reach? Then only such cells are taken
        (the object put down shuts no way the robot needs next)."""
        key = (tuple(target), len(self.agent.executive.goals_reached))
        if key not in self._drop_memo:
            found = False
            for f in self.maze.neighbours(target):
                for r in self.maze.neighbours(f):
                    if (self.maze.in_bounds(*r) and self.maze.is_free(*r) and r != tuple(target)
                            and f in self._floor_next_to(r, target)
                            and self.next_goal_reachable(r, f)):
                        found = True
                        break
                if found:
                    break
            self._drop_memo[key] = found
        return self._drop_memo[key]

    def arrive(self, cell, target):
        """Next to a subgoal one cannot (or need not) stand on: step into a door, or face
        the object and pick it up / open it; standing in a door to open, step off it and
        open it anew. Returns (robot cell, cell of the map query)."""
        mode = self.mode()
        if mode == 'open' and tuple(cell) == tuple(target):
            letter = self.agent.names[self.agent.executive.subgoal]
            if not self.drv.leave_door():
                raise ActionFailed(f'{self.world.info[letter].label} {letter!r} does not open')
            self.reopen(letter)
            return self.drv.pos, target
        if mode == 'dropnext':
            if not self.drop_cells(cell, target):
                if tuple(cell) == tuple(target):     # standing on it is not putting down
                    raise ActionFailed(f'nowhere to put the carried object down next to '
                                       f'{target}')
                return None
        elif mode == 'stand' or not adjacent(cell, target) or (
                mode == 'pass' and self.maze.is_free(*target)):
            return None
        letter = self.agent.names[self.agent.executive.subgoal]
        if mode == 'pass':
            self.step_in(letter)
            return self.drv.pos, self.drv.pos
        if mode == 'dropnext':
            return self.then_same_object(letter, self.drop_next(cell, target), target)
        self.drv.face_cell(target)
        if mode == 'openbox':
            self.drv.act(ACT_TOGGLE)               # the box gives way to what it holds
            if self.drv.front() is None or self.drv.front().type == 'box':
                raise ActionFailed(f'{self.world.info[letter].label} held nothing')
        if mode in ('pickup', 'clear', 'openbox'):
            self.take(letter, target)
        elif mode == 'dropat':
            self.drv.drop()
            if self.drv.u.carrying is not None and not self.drv.done:
                raise ActionFailed(f'could not put the {self.drv.u.carrying.type} down at {target}')
        elif mode == 'open':
            self.reopen(letter)
        return cell, target

    def reopen(self, letter):
        """Open a door (closing it first if it stands open: the mission asks for the act)."""
        if not self.open_door_ahead(letter, anew=True):
            raise ActionFailed(f'{self.world.info[letter].label} {letter!r} does not open')

    def then_same_object(self, letter, cell, target):
        """After putting something down next to ``letter``: when the next goal is that same
        object ("go to" it, pick it up, open it), do it now, for the map answers that the
        robot stands at it (the executive counts the next goal reached at once): stepping
        off a door it was put down from, and raising ActionFailed when no floor beside the
        object is left to face it from. Returns (robot cell, cell of the map query)."""
        k = len(self.agent.executive.goals_reached) + 1
        verb = self.plan[k].verb if k < len(self.plan) and self.plan[k].letter == letter else None
        if verb not in ('goto', 'pickup', 'open'):
            return cell, target
        if not self.drv.step_to_face(target):
            label = self.world.info[letter].label
            raise ActionFailed(f'no floor left beside the {label} to face it from')
        if verb == 'pickup':
            self.take(letter, target)
        elif verb == 'open':
            self.reopen(letter)
        return self.drv.pos, target

    def take(self, letter, target):
        """Pick up the object ahead (putting down what is carried first)."""
        self.hands_free_in_door(target)
        ok, dropped = self.drv.pickup(target)
        if dropped is not None:
            self.maze.obstacles[dropped] = True     # what was put down is in the way
        if not ok and not self.drv.done:
            raise ActionFailed(f'pickup of {self.world.info[letter].label} failed')
        self.key_picked(letter)

    def hands_free_in_door(self, target):
        """Standing in a door with something in hand, to pick up an object on its far
        doorstep: put what is carried down off the near doorstep, not on it (it would shut
        the door behind the robot): step back out, put it down on a cell next to no door,
        step back in. Not for the last goal: nothing needs that door again."""
        drv, u = self.drv, self.drv.u
        doors = self._door_cells
        here = drv.pos
        last = len(self.agent.executive.goals_reached) + 1 >= len(self.plan)
        if u.carrying is None or here not in doors or last:
            return
        back = (2 * here[0] - target[0], 2 * here[1] - target[1])
        if not (self.maze.in_bounds(*back) and u.grid.get(back[1], back[0]) is None
                and not self.maze.walls[back]):
            return
        spots = [f for f in self.maze.neighbours(back) if f != here and self.maze.in_bounds(*f)
                 and not self.maze.walls[f] and u.grid.get(f[1], f[0]) is None
                 and not any(n in doors for n in self.maze.neighbours(f))]
        if not spots:
            return
        drv.face_cell(back)
        drv.act(ACT_FORWARD)
        if drv.pos != back:
            return
        drv.face_cell(spots[0])
        drv.drop()
        if u.carrying is None:
            self.maze.obstacles[spots[0]] = True
        drv.face_cell(here)
        drv.act(ACT_FORWARD)

    def drop_next(self, cell, target):
        """Put what is carried down on the drop cell the fewest turns away; returns the
        robot's cell. Next to a door, the object put down shuts that side of it: when the
        next goal lies through the door, the robot steps onto the drop cell and into the
        door, and puts the object down behind it."""
        if self.drv.u.carrying is None:
            raise ActionFailed('nothing is carried to put down next to the target')
        cells = self.drop_cells(cell, target)
        f = min(cells, key=lambda f: self._drop_cost(cell, f))
        if not adjacent(cell, f) and f != tuple(cell):        # the far doorstep
            self.step_in(self.agent.names[self.agent.executive.subgoal])
            cell = self.drv.pos
        elif f == tuple(cell) or not self.next_goal_reachable(cell, f):
            if self.into_door(cell, f, target):           # its own cell: from the door
                cell = self.drv.pos
            elif f == tuple(cell):
                raise ActionFailed(f'could not step into the door at {target} to put down')
        self.drv.face_cell(f)
        self.drv.drop()
        if self.drv.u.carrying is not None and not self.drv.done:
            raise ActionFailed(f'could not put the {self.drv.u.carrying.type} down at {f}')
        self.maze.obstacles[f] = True            # it is in the way now
        if f == self.world.start:                # and C_O routes no way through the start
            self.keep_off('h')
        return cell

    def keep_off(self, letter):
        """C_O plans no way through ``letter`` any more (what was put down on the start
        fills it): a goal-only node, as in the graph, where it reaches C_O with the
        layout's ``goal_only`` (a layout's closed doors name doors only). No goal after
        this one is that node (_drop_barred)."""
        self.goal_only.add(letter)
        self.agent.planner.goal_only = set(self.goal_only)

    def next_goal_reachable(self, cell, shut) -> bool:
        """With the cell ``shut`` taken, is the goal after this one still in reach of the
        robot at ``cell`` within its room (no door passed), or else the door it stands
        at? A room the object put down cuts off from that door holds the robot in."""
        k = len(self.agent.executive.goals_reached) + 1
        if k >= len(self.plan):
            return True
        goal = self.world.info[self.plan[k].letter].cell
        door = self.agent.executive.target_cell
        return (self.in_room_reach(cell, goal, shut)
                or (door is not None and self.in_room_reach(cell, door, shut)))

    def in_room_reach(self, cell, target, shut=None) -> bool:
        """Can the robot at ``cell`` get onto or next to ``target`` over free floor, no
        closed door or object passed (``shut``: a cell taken as well)?"""
        maze, seen, queue = self.maze, {tuple(cell)}, [tuple(cell)]
        target = tuple(target)
        while queue:
            c = queue.pop()
            if c == target or adjacent(c, target):
                return True
            for n in maze.neighbours(c):
                if (n not in seen and n != shut and maze.in_bounds(*n) and not maze.walls[n]
                        and not maze.obstacles[n] and n not in maze.blocked):
                    seen.add(n)
                    queue.append(n)
        return False

    def reroute(self, agent, cell, target) -> bool:
        """A leg toward a door the robot cannot get to in its room: the side it stands on
        was shut (an object put down next to the door). The door is closed in C_O's
        gating, so C_O plans another way; a door that was a goal only to pass it on the
        way is passed over. True when C_O is to plan again."""
        ex = agent.executive
        letter = agent.names[ex.subgoal]
        inf = self.world.info.get(letter)
        if inf is None or inf.kind not in ('door', 'doorway') or self.in_room_reach(cell, target):
            return False
        if letter == agent.names[ex.goal]:
            if self.goal_verb() != 'pass':
                return False
            ex.pass_goal()
        agent.planner.close(letter)
        ex.drop_subgoal()
        return True

    def into_door(self, cell, f, target) -> bool:
        """From ``cell`` step onto the drop cell ``f`` and into the door ``target`` next to
        it (opening it), facing back; False (and no move) unless the door opens."""
        inf = self.world.info.get(self.agent.names[self.agent.executive.subgoal])
        if inf is None or inf.kind not in ('door', 'doorway') or tuple(target) != inf.cell:
            return False
        door = self.drv.u.grid.get(target[1], target[0])
        if door is not None and door.type == 'door' and door.is_locked:
            return False
        if tuple(cell) != tuple(f):
            self.drv.face_cell(f)
            self.drv.act(ACT_FORWARD)
            if self.drv.pos != tuple(f):
                raise ActionFailed(f'could not step onto {f} next to {inf.label}')
        self.step_in(inf.letter)
        return True

    def key_picked(self, letter):
        """A picked-up object leaves its cell; a carried key opens its doors in C_O."""
        self.maze.blocked.discard(self.world.info[letter].cell)
        carrying = self.drv.u.carrying
        for d in self.world.doors(locked=True):
            if (carrying is not None and carrying.type == 'key'
                    and may_open(self.world, f'{carrying.color} key', self.world.info[d])):
                self.maze.closed_doors.discard(d)
                self.agent.planner.open(d)

    def open_door_ahead(self, letter, anew: bool = False) -> bool:
        """Face a door and open it (toggle) unless it is open (``anew``: open it again);
        True when it is open. A locked door tried with a key in hand is a trial for the
        causal memory: did the key open it?"""
        cell = self.world.info[letter].cell
        door, held = self.drv.u.grid.get(cell[1], cell[0]), self.drv.u.carrying
        trial = (self.world.causal is not None and door is not None and door.type == 'door'
                 and door.is_locked and held is not None and held.type == 'key')
        opened = self.drv.open_ahead(cell, anew)
        if trial:
            self.world.causal.record(f'{held.color} key', f'{door.color} door', opened)
        if opened:
            self.maze.blocked.discard(cell)
            return True
        return False

    def step_in(self, letter):
        cell = self.world.info[letter].cell
        if not self.open_door_ahead(letter):
            raise ActionFailed(f'{self.world.info[letter].label} {letter!r} does not open '
                               '(no matching key?)')
        self.drv.act(ACT_FORWARD)
        if self.drv.pos != cell and not self.drv.done:
            raise ActionFailed(f'could not step into {self.world.info[letter].label} at {cell}')

    # -- C_O's gating and the start of a leg -------------------------------------------------
    def before_plan(self, agent):
        """"Go to" (or put next to) a locked door: its face is reachable, so it is open in
        C_O's gating until the goal changes and the robot has left it for another object
        (then closed again if it is still locked: C_O plans on from the door it faced)."""
        ex, planner, names = agent.executive, agent.planner, agent.names
        if (self.reclose is not None and names[ex.goal] != self.reclose
                and (ex.current is None or names[ex.current] != self.reclose)):
            if self.reclose in self.maze.closed_doors:
                planner.close(self.reclose)
            self.reclose = None
        goal = names[ex.goal]
        if goal in planner.closed and self.goal_verb() in ('goto', 'dropnext'):
            planner.open(goal)
            self.reclose = goal

    def begin_leg(self, agent, cell):
        """Leaving a door the robot only faced, toward its far side: go through it."""
        ex, names = agent.executive, agent.names
        cur, sub = names[ex.current], names[ex.subgoal]
        inf = self.world.info[cur]
        if (inf.kind == 'door' and cell != inf.cell and adjacent(cell, inf.cell)
                and self.maze.room_of[cell] not in self.maze.object_rooms[sub] and sub != cur):
            self.step_in(cur)
            return self.drv.pos
        return cell


# How often an episode reads the world again and derives the rest of the goal sequence
# after a leg failed (the way shut by what was put down, an object no longer where it was).
REPLANS = 2


def run_cml_episode(env, world: MinigridWorld | None = None,
                    config: AgentConfig | None = None, max_leg_moves: int = 0,
                    lookahead: bool = True, grid=None, replans: int = REPLANS) -> EpisodeOutcome:
    """One episode of the CML-HDC hierarchy on a reset Minigrid env: the core episode loop
    (core.episode.Episode) in a :class:`MinigridEpisodeWorld`, with the pocket-aware path
    tracker and, by default, the lookahead. ``grid`` is the grid CML to use (default: the
    learned one, shared_grid; GridCML(..., trained=False) gives its computed fixed point
    without the training time). When the executive fails a goal before the env ends
    (``replans`` times at most, a key tried on a door it does not open aside), or
    completes a goal sequence that stops short of the
    mission (a later clause names an object put down where the robot chose), the world is
    read again from where the robot stands and the mission's clauses not yet done get a
    new goal sequence."""
    world = world or MinigridWorld.from_env(env)
    drv, path, skip, failures = Driver(env), [], 0, 0
    clauses = max(world.order, default=len(world.clauses) - 1) + 1
    first = config or AgentConfig(d=capacity_dim(len(world.info)))
    agent, world, plan, d = _read_or_make_way(
        lambda: _setup(env, world, first, max_leg_moves, grid, 0),
        env, drv, world, 0, config, max_leg_moves, grid)
    for _ in range(replans + clauses + len(COLOR_NAMES) + 1):
        trials = world.causal.trials if world.causal is not None else 0
        mworld = MinigridEpisodeWorld(drv, world, agent, plan)
        episode = Episode(agent, mworld, tracker='pockets', lookahead=lookahead, leg_slack=2)
        letters = [s.letter for s in plan]
        budget = agent.executive.leg_budget * (len(letters) + 1) * 4
        walk = episode.run(letters, drv.pos, max_moves=max(budget, int(drv.u.max_steps)),
                           chunk=policy_capacity(d))
        path += walk.path[1:] if path else walk.path
        ex = agent.executive
        done = clauses_done(plan, ex.goals_reached, skip)
        taught = world.causal is not None and world.causal.trials > trials
        failures += ex.state == 'failed' and not taught    # a key tried is no failure
        if drv.done or failures > replans or (ex.state != 'failed' and done >= clauses):
            break
        skip = redo_carried(drv.u.mission, done)
        if drv.leave_door():
            path.append(drv.pos)
        if episode.cut_off is not None:          # objects in the way of that leg
            make_way(env, drv, world, skip, [episode.cut_off])
        try:
            agent, world, plan, d = _read_or_make_way(
                lambda: _read_again(env, drv, world, skip, config, max_leg_moves, grid),
                env, drv, world, skip, config, max_leg_moves, grid)
        except MinigridError:
            break
    return _outcome(agent, world, drv, plan, path)


def _read_or_make_way(read, env, drv, world, skip, config, max_leg_moves, grid):
    """``read()``: (agent, world, plan, d) of a goal sequence. When no goal sequence
    reaches a clause (MinigridError), make way to it and read the world again; that
    failing too raises MinigridError."""
    try:
        return read()
    except MinigridError:
        if not make_way(env, drv, world, skip):
            raise
        return _read_again(env, drv, world, skip, config, max_leg_moves, grid)


def make_way(env, drv, world, skip, cells=None) -> bool:
    """Objects in the way cut the robot off from ``cells`` (default: the world read again
    finds a clause none of whose objects C_O can reach, a room packed with objects): walk
    the cheapest way to the nearest of them, making room on it (Driver.make_way: what is
    in the way is picked up and put down beside it, as the bot does). True when the robot
    got there."""
    if cells is None:
        try:
            cells = cut_off(MinigridWorld.from_env(env, skip=skip, first=world))
        except MinigridError:
            return False
    walls, items, start = MinigridWorld.read_grid(env)
    held = drv.u.carrying
    shut = {c for c, o in items.items() if o.type == 'door' and o.is_locked and not (
        held is not None and held.type == 'key' and may_open(world, f'{held.color} key', o))}
    routes = [r for r in (blocker_route(walls, items, start, t, shut=shut - {t})
                          for t in cells) if r is not None]
    if not routes:
        return False
    return drv.make_way(min(routes, key=lambda r: (len(r[0]), len(r[1])))[1])


def _read_again(env, drv, world, skip, config, max_leg_moves, grid):
    """The world read again mid-episode (``world``: the reading before) and the goal
    sequence of the clauses after the first ``skip``: (agent, world, plan, d). What is
    carried is put down first when that sequence needs the hands before it would be put
    down; its pickup, which ``skip`` lists (:func:`redo_carried`), is then a goal of the
    sequence read again."""
    for _ in range(2):
        again = MinigridWorld.from_env(env, skip=skip, first=world)
        cfg = config or AgentConfig(d=capacity_dim(len(again.info)))
        if config is not None and grid is None:
            cfg = replace(config, d=max(config.d, capacity_dim(len(again.info))))
        agent, again, plan, d = _setup(env, again, cfg, max_leg_moves, grid, skip)
        if drv.u.carrying is None or not hands_needed_first(plan) \
                or drv.drop_aside() is None:
            break
    return agent, again, plan, d


def hands_needed_first(plan) -> bool:
    """Does the goal sequence pick something up before it puts anything down?"""
    for step in plan:
        if step.verb == 'dropnext':
            return False
        if step.verb in ('pickup', 'clear', 'openbox'):
            return True
    return False


def clauses_done(plan, reached, before: int = 0) -> int:
    """How many of the mission's clauses the goals reached so far have done."""
    places = [s.clause for s in plan[:len(reached)] if s.clause >= 0]
    return max(places) + 1 if places else before


def _setup(env, world, config, max_leg_moves, grid, skip):
    """The agent for a world and its goal sequence: (agent, world, plan, d)."""
    maze = world.maze
    if max_leg_moves:
        config = replace(config, max_leg_moves=max_leg_moves)
    if grid is None:
        grid = shared_grid(maze.rows, maze.cols, config.d, config.seed)
    elif (grid.rows, grid.cols, grid.d) != (maze.rows, maze.cols, config.d):
        raise MinigridError(f'grid CML is {grid.rows}x{grid.cols} with d={grid.d}, the maze '
                            f'needs {maze.rows}x{maze.cols} with d={config.d}')
    agent = Agent(maze, config, grid=grid, landmarks=False)   # the env's own rooms and doors
    plan = derive_policy(world, agent.planner)
    world, agent, plan = _without_idle(env, world, agent, plan, config, grid, skip)
    return agent, world, plan, config.d


def _without_idle(env, world, agent, plan, config, grid, skip=0):
    """Keys, balls and boxes the goal sequence does not use are obstacles like any
    distractor, not maze objects: C_O then plans no route past one (a key on the inner
    doorstep of a door makes that door a dead end). The world is read again without them
    and the sequence derived again; if that fails, the first reading stays."""
    idle = idle_cells(world, plan)
    if not idle:
        return world, agent, plan
    try:
        again = MinigridWorld.from_env(env, idle=idle, skip=skip, first=world)
        other = Agent(again.maze, config, grid=grid, landmarks=False)
        return again, other, derive_policy(again, other.planner)
    except MinigridError:
        return world, agent, plan


def spot_names(world) -> set:
    """The spots of a world (cells to put a blocker down on): C_O's goal-only nodes."""
    return {n for n, inf in world.info.items() if inf.kind == 'spot'}


def idle_cells(world, plan) -> frozenset:
    """Cells of the keys, balls and boxes the goal sequence ``plan`` does not use."""
    used = {s.letter for s in plan}
    return frozenset(i.cell for n, i in world.info.items()
                     if i.kind in ('key', 'ball', 'box') and n not in used)


def _outcome(agent, world, drv, plan, path) -> EpisodeOutcome:
    """Declare completion when the policy is done, then read Minigrid's verdict."""
    ex = agent.executive
    if ex.state == 'complete' and not drv.done:
        drv.act(ACT_DONE)                     # missions that ask to declare completion
    out = EpisodeOutcome(drv.terminated and drv.reward > 0, drv.steps, drv.reward, path=path,
                         policy=[f'{s.letter}:{s.verb} {world.info[s.letter].label}' for s in plan])
    out.object_path = [f'{n}:{world.info[n].label}' for n in ex.object_path]
    if out.success:
        out.reason = ''
    elif ex.state == 'failed':
        out.reason = ex.reason
    elif drv.done:
        out.reason = drv.verdict()[1]
    else:
        out.reason = 'policy complete but the mission is not accomplished'
    return out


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
