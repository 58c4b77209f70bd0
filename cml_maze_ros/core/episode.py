"""One episode of Algorithm A.2, over a small world interface.

The loop is the paper's: the executive decodes the policy (o*), asks C_O for the next
subgoal ô_{t+1}, reads its position p* from the map, and C_P steps toward it with the
world's touch sensors as gating, until the map says the robot stands on the subgoal.
Everything a world adds is behind :class:`World`:

* ``touch(cell)``: the touch sensors g = [E, S, N, W] (Eq. 15) at a cell;
* ``gating(touch, heading)``: the sensors as edge-weight gating 1/w, w the cost of each
  move (a maze: the sensors as they are; a robot that turns: 1 + the turns it needs);
* ``move_cost(heading, move)``: what one move costs and the heading after it;
* ``move(cell, move)``: make the move in the world, returning the new cell (the same
  cell when the world did not let it move: the loop then plans again from there);
* ``done`` / ``outcome()``: the world ended the episode (a Minigrid mission met on the
  way, a time limit) and its verdict (success, why not): the executive completes or
  fails with it;
* ``wait()``: when every move is blocked, wait a step (objects that move) or give up;
* ``arrive(cell, target)``: the action at an arrival next to a subgoal one cannot stand on
  (pick up a key, open a door, step through it), returning the cell the executive's map
  query is made at, or None when the world has no such action here;
* ``arrived(cell, target)`` / ``arrival_cost(cell, heading, target)``: the same arrival
  in imagination (the lookahead);
* ``before_plan(agent)`` / ``begin_leg(agent, cell)``: edits of C_O's gating before it
  plans, and a move to make when a leg starts (leaving a door the robot only faced);
* ``reroute(agent, cell, target)``: at a leg's start, a subgoal the world finds cut off
  (C_O's gating edited; the loop asks C_O again).

The paper maze (:class:`MazeWorld`) implements the defaults; the Minigrid world
(``worlds/minigrid_actions.py``) the turns, pickups and toggles. The node graph runs the
same steps distributed over its processes (executive, object_planner, grid_planner,
maze_sim).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cml import PlanningError
from .grid import HEADING_OF_MOVE, adjacent, heading_gating, next_cell, turns_between
from .grid_planner import GridPlannerModule
from .world import DELTAS, MOVES


class ActionFailed(RuntimeError):
    """A world action that did not do what it should (a door that does not open, a move
    the world refused): the episode fails with this reason."""


class World:
    """The world an episode runs in: the defaults are a maze the robot walks cell by cell
    with no heading (every move costs 1), no action at an arrival."""

    heading: int | None = None
    done: bool = False
    moving: bool = False          # objects move by themselves: plan afresh each step
    believed: bool = False        # the maze is what was seen of it: no way imagined may
                                  # still be a way (a leg then gets a capped budget)

    def __init__(self, maze):
        self.maze = maze

    def touch(self, cell):
        return self.maze.touch(cell)

    def gating(self, touch, heading):
        return touch

    def move_cost(self, heading, move: str):
        return 1, heading

    def move(self, cell, move: str):
        return self.maze.move(cell, move)

    def arrive(self, cell, target):
        return None

    def wait(self) -> bool:
        """Boxed in: wait a step (the world may change) instead of failing? Default no."""
        return False

    def outcome(self) -> tuple[bool, str]:
        """Once ``done``: did the world's task succeed, and if not, why."""
        return False, 'the world ended the episode'

    def arrived(self, cell, target) -> bool:
        return tuple(cell) == tuple(target)

    def arrival_cost(self, cell, heading, target) -> float:
        return 0.0

    def before_plan(self, agent):
        pass

    def reroute(self, agent, cell, target) -> bool:
        """At a leg's start: the world finds the subgoal cannot be walked to now and has
        edited C_O's gating (or the goal) so that C_O plans again. Default never."""
        return False

    def begin_leg(self, agent, cell):
        return cell


MazeWorld = World


def heading_toward(cell, other) -> int:
    """The heading that faces ``other`` from the cell next to it."""
    delta = (other[0] - cell[0], other[1] - cell[1])
    return HEADING_OF_MOVE[next(m for m in MOVES if DELTAS[m] == delta)]


class TurningWorld(World):
    """A robot that turns before it moves (a Minigrid agent): each move costs 1 + the
    quarter turns it needs, and a subgoal one cannot stand on (a key, a closed door) is
    reached next to it, facing it. As a planner imagines it from a map: the maze, plus
    ``blocked`` cells the touch sensors read as walls (objects in the way); ``sensed``
    (a cell and its touch sensors) overrides the map where the robot reads them."""

    def __init__(self, maze, blocked=()):
        super().__init__(maze)
        self.blocked = {tuple(c) for c in blocked}
        self.sensed = None               # (cell, touch): what the sensors read there

    def touch(self, cell):
        if self.sensed is not None and tuple(cell) == self.sensed[0]:
            return self.sensed[1]
        touch = self.maze.touch(cell)
        if self.blocked:
            touch = np.array([t and next_cell(cell, m) not in self.blocked
                              for t, m in zip(touch, MOVES)], dtype=np.int8)
        return touch

    def gating(self, touch, heading):
        return heading_gating(touch, heading)

    def move_cost(self, heading, move: str):
        h = HEADING_OF_MOVE[move]
        return turns_between(heading, h) + 1, h

    def arrived(self, cell, target) -> bool:
        if tuple(target) not in self.blocked and self.maze.is_free(*target):
            return tuple(cell) == tuple(target)
        return adjacent(cell, target)

    def arrival_cost(self, cell, heading, target) -> float:
        if tuple(cell) == tuple(target):
            return 0.0
        return float(turns_between(heading, heading_toward(cell, target)))


@dataclass
class Trajectory:
    """What the loop did: the cells it stood on (start first) and the moves it made."""
    path: list
    moves: int = 0
    events: list = field(default_factory=list)


class Episode:
    """Algorithm A.2 for one agent (core.hierarchy.Agent) in one world.

    The bus of the in-process agent: the executive, C_O (``agent.planner``) and C_P
    (:class:`GridPlannerModule`, which takes ``tracker`` and ``lookahead``) called
    directly, the world's sensors read from ``world``. ``on_move(agent, cell)`` is
    called after every move (world edits mid-run go through it). ``leg_slack``: when
    set, a leg's move budget is that many times its imagination limit
    (grid_planner.imagination_limit, from the grid distance
    at the leg's start) instead of the executive's fixed one, so a leg that cannot arrive
    fails after a few times its length, not after twice the grid's cells; a leg with no
    way to its target at its start fails there (unless the world's objects move by
    themselves, ``world.moving``).
    """

    def __init__(self, agent, world: World, tracker: str | None = 'visited',
                 lookahead: bool = False, on_move=None, leg_slack: float | None = None):
        self.agent, self.world = agent, world
        self.cp = GridPlannerModule(agent.grid, tracker, lookahead)
        self.lookahead, self.on_move = lookahead, on_move
        self.leg_slack = leg_slack
        self.cut_off = None            # the target of a leg that had no way to it (leg_slack)

    def run(self, goals, start, max_moves: int | None = None,
            chunk: int | None = None) -> Trajectory:
        """Run the policy ``goals`` (object names, in order) from ``start`` until the
        executive completes or fails it, the world is done or ``max_moves`` are made.
        ``chunk``: the most goals one policy hypervector holds (its capacity at this d);
        a longer sequence is handed over as consecutive policies, the next one when the
        executive completes the last (goals_reached runs on over all of them)."""
        agent, world = self.agent, self.world
        ex = agent.executive
        pos = tuple(start)
        goals = list(goals)
        chunk = chunk or max(len(goals), 1)
        parts = [goals[i:i + chunk] for i in range(0, len(goals), chunk)] or [[]]
        ex.observe(pos)
        ex.set_policy(agent.encode_policy(parts.pop(0)))
        out = Trajectory([pos])
        self.max_moves = max_moves or ex.leg_budget * (len(goals) + 1) * 4
        self._leg = None
        self._budget = self.cp.budget = ex.leg_budget
        try:
            while not world.done:
                if ex.state == 'complete' and parts:
                    done = list(ex.goals_reached)
                    ex.set_policy(agent.encode_policy(parts.pop(0)))
                    ex.goals_reached[:0] = done
                if ex.state != 'running':
                    break
                new = self._cycle(pos, out)
                if new is None and not (ex.state == 'complete' and parts):
                    break
                pos = tuple(ex.cell) if new is None else new
        except ActionFailed as err:
            if ex.state == 'running':
                ex.fail(str(err))
        finally:
            if world.done and ex.state == 'running':
                out.events += ex.world_ended(*world.outcome())
            ex.leg_budget = self._budget
        return out

    def _plan(self, pos, out):
        """C_O's next subgoal, accepted by the executive; then the world's leg start.
        Returns the robot's cell, or None when the episode ends here."""
        agent, ex = self.agent, self.agent.executive
        self.world.before_plan(agent)
        try:
            _, hv, _ = agent.planner.plan(*ex.subgoal_request())
        except PlanningError as err:
            ex.fail(str(err))
            return None
        ex.accept_subgoal(hv)
        if ex.state != 'running':
            return None
        cell = tuple(self.world.begin_leg(agent, pos))
        if cell != pos:
            out.path.append(cell)
            ex.observe(cell, moved=True)
        return cell if ex.state == 'running' and not self.world.done else None

    def _cycle(self, pos, out):
        """One step of the loop: plan if needed, act at an arrival or make one C_P move.
        Returns the robot's cell, or None when the episode ends."""
        agent, ex, world = self.agent, self.agent.executive, self.world
        if ex.needs_subgoal:
            pos = self._plan(pos, out)
            if pos is None:
                return None
        target = tuple(ex.target_cell)
        seen = world.arrive(pos, target)
        if seen is None and pos == target:     # already standing on it
            out.events += ex.observe(pos)
            self._leg = None
            return pos
        if seen is not None:                   # the world's action at the object
            return self._acted(pos, seen, out)
        if target != self._leg:
            if world.reroute(agent, pos, target):  # the way there was shut: plan again
                self._leg = None
                return pos
            self._leg = target
            cp = self.cp
            cp.start_leg(pos, agent.grid.state(target), target)
            if self.leg_slack:
                if cp.leg_limit(world.maze) >= self._budget:    # no way there now
                    if not (world.moving or world.believed):
                        self.cut_off = target
                        ex.fail(f'no way from {pos} to {target} now')
                        return None
                    cp.limit = min(self._budget, world.maze.rows + world.maze.cols)
                ex.leg_budget = min(self._budget, int(self.leg_slack * cp.limit))
        step = self.cp.choose(pos, world, world.heading)
        if step is None:
            if world.wait():
                return pos
            ex.fail(f'robot at {pos} is boxed in: every touch sensor reads a wall')
            return None
        new = tuple(world.move(pos, MOVES[step.move]))
        if new == pos and new != next_cell(pos, MOVES[step.move]):
            return pos                             # the world did not let it move: replan
        pos = new
        self.cp.moved(pos, step.next_state)        # path integration s_t + a
        out.path.append(pos)
        out.moves += 1
        if self.on_move:
            self.on_move(agent, pos)
        if out.moves > self.max_moves:
            ex.fail(f'dithering: more than {self.max_moves} moves in all')
            return None
        if pos == target:                      # onto it: its action first, if it has one
            seen = world.arrive(pos, target)
            if seen is not None:
                return self._acted(pos, seen, out, moved=True)
        out.events += ex.observe(pos, moved=True)
        return pos

    def _acted(self, pos, seen, out, moved: bool = False):
        """After the world's action at the object (``moved``: right after a move of the
        leg): the robot where the action left it, the map queried where the world says
        (Executive.arrival). Returns the robot's cell."""
        cell, seen = seen
        if tuple(cell) != pos:
            pos = tuple(cell)
            out.path.append(pos)
        out.events += self.agent.executive.arrival(pos, seen, moved)
        self._leg = None
        return pos
