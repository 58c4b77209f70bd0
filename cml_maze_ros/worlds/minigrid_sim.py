"""A Minigrid env as the world of the ROS node graph (``world: minigrid:<ENV_ID>``).

maze_sim holds a :class:`MinigridSim`: the env's grid turned into our maze by the adapter
(:class:`~cml_maze_ros.worlds.minigrid_grid.MinigridWorld`, keys, balls and boxes the goal
sequence does not use read as obstacles, as in-process), published as the usual layout.
The world side of the in-process episode (:class:`~cml_maze_ros.worlds.minigrid_actions.
MinigridEpisodeWorld`) runs here on the env, over a :class:`LegView` of the executive's
leg (its subgoal, goal and the goals reached, sent on ``leg``):

* each N/E/S/W move the grid planner asks for: the turns to face it, a look ahead
  (objects that move: wait a step rather than bump), then ``forward``;
* the action at an arrival: before and after each move, when the robot is where the leg's
  subgoal is reached without standing on it (next to a key, ball, box or closed door, a
  "go to" goal, a cell to put the carried object down next to the target), the same
  action as in-process -- face it and pick up / toggle / drop next to / open the box, or
  step into the door. The answer names the robot's cell and the cell of the map query
  (``seen``), and the grid planner stops: the leg is done;
* the touch sensors (objects that move read as where they are now) and the heading;
* the mission declared done (Minigrid's ``done``) once the last goal is reached.

Locked doors are the layout's closed doors until the robot carries their key; then they
leave ``closed_doors`` (maze_sim republishes the layout and the object planner reopens
them in its gating). The layout also names C_O's goal-only nodes (``goal_only``: the
spots to put a blocker down on) and the cells the touch sensors read as closed
(``blocked``: objects in the way), over which grid_planner imagines its route on (the
lookahead) as the in-process episode does.

The run state is the list of Minigrid actions taken: a respawned maze_sim resets the env
with the same seed and replays them (Minigrid is deterministic given the seed).

No rclpy here, so the same steps run in-process (:func:`run_graph_semantics`).
"""
from __future__ import annotations

from types import SimpleNamespace

from ..core.episode import ActionFailed, TurningWorld
from ..core.hierarchy import Agent, AgentConfig, ObjectPlanner, build_symbols
from ..core.landmarks import ObjectGraph, line_of_sight_graph
from ..core.world import DELTAS, MOVES, parse_maze
from .minigrid_actions import MinigridEpisodeWorld, idle_cells
from .minigrid_driver import Driver
from .minigrid_env import ACT_DONE, MinigridError, make_env, reset_env
from .minigrid_grid import MinigridWorld
from .minigrid_policy import derive_policy

WORLD_PREFIX = 'minigrid:'


def minigrid_env_id(world: str) -> str | None:
    """'minigrid:MiniGrid-DoorKey-8x8-v0' -> the env id; '' -> None; anything else is an error."""
    world = str(world or '').strip()
    if not world:
        return None
    if world.startswith(WORLD_PREFIX) and len(world) > len(WORLD_PREFIX):
        return world[len(WORLD_PREFIX):]
    raise MinigridError(f"unknown world {world!r}: use '' (maze_file / maze_seed) or "
                        f"'{WORLD_PREFIX}<ENV_ID>', e.g. {WORLD_PREFIX}MiniGrid-DoorKey-8x8-v0")


class _RecordingDriver(Driver):
    """A Driver that keeps every action it sends (the run state to replay)."""

    def __init__(self, env, actions: list):
        super().__init__(env)
        self.actions = actions

    def act(self, action: int):
        if not self.done:
            self.actions.append(int(action))
        super().act(action)


class _Gating:
    """What the world side edits of C_O's gating (the object planner owns the real one:
    it learns the doors a carried key opens from the layout's closed doors)."""

    def __init__(self):
        self.closed = set()

    def open(self, name):
        self.closed.discard(name)

    def close(self, name):
        self.closed.add(name)

    def close_all(self, names):
        self.closed.update(names)


class LegView:
    """The executive's leg as the world side reads it (the ``agent`` of
    MinigridEpisodeWorld): object names, and an executive with the subgoal, the goal, the
    goals reached and the target cell of the leg last sent on ``leg``.

    The world side acts by the mission's plan (``plan``: its letters), the step after the
    goals reached. A leg names the goals its policy reached; a policy that is not the
    mission from its start (a RunPolicy goal for the goals left after a cancel, one goal
    on its own) is placed in the plan by its goal: ``goals_reached`` is the plan up to
    that goal (:func:`mission_reached`)."""

    def __init__(self, names, plan=()):
        self.names = list(names)
        self.plan = [str(p) for p in plan]
        self.planner = _Gating()
        self.executive = SimpleNamespace(goals_reached=[], subgoal=None, goal=None,
                                         target_cell=None, current=None)

    def set(self, leg: dict):
        """Take a leg {seq, subgoal, goal, reached, row, col} (letters of the layout)."""
        ex, names = self.executive, self.names
        for key in ('subgoal', 'goal'):
            if leg.get(key) is not None and leg[key] not in names:
                raise ValueError(f'leg names an unknown object {leg[key]!r}')
        ex.subgoal = None if leg.get('subgoal') is None else names.index(leg['subgoal'])
        ex.goal = None if leg.get('goal') is None else names.index(leg['goal'])
        reached = [str(n) for n in leg.get('reached', [])]
        if leg.get('goal') is not None or reached:     # (a halt's leg: nothing new done)
            ex.goals_reached = mission_reached(self.plan, reached, leg.get('goal'))
        ex.target_cell = (None if leg.get('row') is None
                          else (int(leg['row']), int(leg['col'])))

    @property
    def target(self):
        ex = self.executive
        return None if ex.subgoal is None or ex.target_cell is None else ex.target_cell


def mission_reached(plan, reached, goal) -> list:
    """The mission's goals done when a policy has reached ``reached`` and pursues ``goal``
    (letters; ``plan``: the mission's): ``reached`` itself when the policy is the mission
    from its start, else the plan before the first step that is ``goal`` with ``reached``
    just before it (``reached`` when there is none: the plan does not hold that policy)."""
    n = len(reached)
    fits = [k for k in range(n, len(plan) + 1) if plan[k - n:k] == reached
            and (goal is None or (k < len(plan) and plan[k] == goal))]
    if not fits or n in fits:
        return list(reached)
    return list(plan[:fits[0]])


def episode_world(env, config: AgentConfig):
    """The env read as our world and its goal sequence, as the in-process episode reads it:
    (MinigridWorld, plan); keys, balls and boxes the sequence does not use are obstacles
    (run_cml_episode's first reading)."""
    world = MinigridWorld.from_env(env)

    def derive(w):
        maze = w.maze         # (no copy: it would find the start walled in by obstacles)
        planner = ObjectPlanner(maze, build_symbols(maze.object_names, config), config.theta,
                                distance_aware=not config.paper)
        return derive_policy(w, planner)
    plan = derive(world)
    idle = idle_cells(world, plan)
    if idle:
        try:
            again = MinigridWorld.from_env(env, idle=idle)
            return again, derive(again)
        except MinigridError:
            pass
    return world, plan


class MinigridSim:
    """One Minigrid episode as maze_sim's world: maze, robot cell, moves, arrivals, touch."""

    def __init__(self, env_id: str, seed: int = 0, config: AgentConfig | None = None):
        self.env_id, self.seed = str(env_id), int(seed)
        self.config = config or AgentConfig()
        self.env = make_env(self.env_id)
        try:
            self._reset()
        except BaseException:
            self.env.close()
            raise

    def _reset(self):
        reset_env(self.env, self.seed)
        self.world, self.plan = episode_world(self.env, self.config)
        self.maze = self.world.maze
        # C_O's object graph as the in-process agent builds it at the episode's start: its
        # edge lengths measured once, around the objects in the way then (the layout's
        # 'graph': C_O keeps them whatever is picked up or moved later)
        self.graph = line_of_sight_graph(self.maze)
        self.actions: list[int] = []
        self.drv = _RecordingDriver(self.env, self.actions)
        self.leg = LegView(self.maze.object_names, [p.letter for p in self.plan])
        self.side = MinigridEpisodeWorld(self.drv, self.world, self.leg, self.plan)

    def close(self):
        self.env.close()

    # --- state --------------------------------------------------------------------------
    @property
    def heading(self) -> int:
        """The agent's heading (agent_dir: 0 E, 1 S, 2 W, 3 N; core/grid.HEADING_OF_MOVE)."""
        return int(self.drv.dir)

    @property
    def robot(self) -> tuple[int, int]:
        return self.drv.pos

    @property
    def done(self) -> bool:
        return self.drv.done

    @property
    def success(self) -> bool:
        return self.drv.terminated and self.drv.reward > 0

    def summary(self) -> dict:
        """What maze_sim adds to layout / move_result about the Minigrid episode."""
        return {'env_id': self.env_id, 'env_seed': self.seed, 'env_steps': self.drv.steps,
                'reward': round(self.drv.reward, 6), 'terminated': self.drv.terminated,
                'truncated': self.drv.truncated, 'success': self.success,
                'why': self.drv.verdict()[1], 'mission': self.world.mission}

    def replay(self, actions):
        """Reset with the same seed and send ``actions`` again (a respawned maze_sim), then
        read the grid back into the maze (what was picked up, opened, put down)."""
        self._reset()
        for a in actions:
            self.drv.act(int(a))
        self.resync()

    def resync(self):
        """The maze from the env's grid as it is now: objects no longer on their cells are
        not in the way, locked doors whose key is carried are open, what was put down or
        moves is an obstacle (MinigridEpisodeWorld.refresh)."""
        u, maze = self.env.unwrapped, self.maze
        for inf in self.world.info.values():
            obj = u.grid.get(inf.cell[1], inf.cell[0])
            if inf.kind in ('key', 'ball', 'box') and (obj is None or obj.type != inf.kind):
                maze.blocked.discard(inf.cell)
            if inf.kind == 'door' and obj is not None and obj.is_open:
                maze.blocked.discard(inf.cell)
        carrying = u.carrying
        for d in self.world.doors(locked=True):
            if (carrying is not None and carrying.type == 'key'
                    and carrying.color == self.world.info[d].color):
                maze.closed_doors.discard(d)
        self.side.refresh()

    def touch(self, cell=None):
        return self.side.touch(self.robot if cell is None else tuple(cell))

    def layout_graph(self) -> dict:
        """C_O's object graph for the layout ('graph'): the episode's, from its start."""
        return self.graph.to_json()

    def layout_edges(self) -> list[list[str]]:
        """The object graph for the layout ('edges'): the adapter's graph, which adds to the
        core's line of sight the pairs of objects side by side (e.g. key and start in a
        one-wide corridor) and joins non-convex rooms; parse_maze of the text alone would
        miss those."""
        return [[a, b] for a, b in self.maze.edges]

    # --- the leg, moves and arrivals ------------------------------------------------------
    def set_leg(self, leg: dict) -> bool:
        """The executive's current leg (the ``leg`` topic): what an arrival does. True when
        the layout's closed doors changed with it (layout_closed)."""
        before = self.gating()
        self.leg.set(leg)
        return self.gating() != before

    def gating(self) -> tuple:
        """What the layout says of the gating, to compare before and after a step: (closed
        doors of C_O, a key of the cells the touch sensors read as closed, whether objects
        move by themselves, C_O's goal-only nodes)."""
        return (self.layout_closed(), self.side.closed_key(), self.moving,
                frozenset(self.side.goal_only))

    def closed_cells(self) -> set:
        """The layout's 'blocked': cells off the walls the touch sensors read as closed."""
        return self.side.closed_cells()

    @property
    def moving(self) -> bool:
        """The layout's 'moving': objects move by themselves (Dynamic-Obstacles)."""
        return self.side.moving

    def goal_only(self) -> set:
        """C_O's goal-only nodes (the layout's 'goal_only'), the world side's as in-process
        (MinigridEpisodeWorld.goal_only): the spots to put a blocker down on are goals,
        never waypoints, and so is the start once something was put down on it
        (MinigridEpisodeWorld.keep_off)."""
        return set(self.side.goal_only)

    def layout_closed(self) -> set:
        """The closed doors of the layout (C_O's gating in the graph): the maze's, but a
        locked door to go to or put something next to is open while it is the goal or the
        goal after it (its face is reachable; MinigridEpisodeWorld.before_plan opens it
        in-process while it is the goal -- the graph's executive asks C_O for the next goal
        before maze_sim hears of it)."""
        k = len(self.leg.executive.goals_reached)
        faced = {p.letter for p in self.plan[k:k + 2] if p.verb in ('goto', 'dropnext')}
        return set(self.maze.closed_doors) - faced

    def step(self, move: str | None, explicit: bool = False) -> dict:
        """One request of the grid planner: the action at an arrival if the robot is
        already there, else ``move`` and then the arrival if it got there. Returns
        {accepted, moved, error, changed, seen, failed}: ``seen`` the cell of the map query when
        an arrival was made (the leg is done), ``failed`` when an action did not do what
        it should (the run fails), ``changed`` when the layout must be republished.
        ``explicit``: a null move the grid planner sent, every move being blocked -- with
        no arrival to make, wait a step (objects that move) or the run fails boxed in."""
        before, out = (self.gating(), self.done), {
            'accepted': True, 'moved': False, 'error': None, 'seen': None, 'failed': False}
        try:
            out['seen'] = self.arrive()
            if out['seen'] is None and move is not None:
                out['accepted'], out['error'] = self.move(move)
                out['moved'] = out['accepted']
                if out['accepted']:
                    out['seen'] = self.arrive()
            elif out['seen'] is None and explicit and not self.side.wait():
                raise ActionFailed(f'robot at {self.robot} is boxed in: every touch sensor '
                                   'reads a wall')
        except ActionFailed as err:
            out.update(accepted=False, error=str(err), failed=True)
        self._declare_done(out['seen'])
        out['changed'] = (self.gating(), self.done) != before
        return out

    def move(self, move: str) -> tuple[bool, str | None]:
        """Execute one N/E/S/W move on the env (MinigridEpisodeWorld.move: turn, look,
        forward). Returns (moved, why not); ActionFailed when it runs into something."""
        if move not in DELTAS:
            return False, f'unknown move {move!r}: expected one of {MOVES}'
        if self.done:
            return False, ('the Minigrid episode is over '
                           f'({"reward " + str(round(self.drv.reward, 4)) if self.success else "no reward"})')
        r, c = self.robot
        target = (r + DELTAS[move][0], c + DELTAS[move][1])
        if not self.maze.in_bounds(*target) or self.maze.walls[target]:
            return False, f'blocked: move {move} from {(r, c)} runs into a wall'
        new = tuple(self.side.move((r, c), move))
        if new == target:
            return True, None
        if self.drv.truncated:
            return False, f'the Minigrid episode hit its time limit ({self.drv.steps} steps)'
        return False, f'move {move} from {(r, c)}: the way is taken, waited a step'

    def arrive(self):
        """The action at an arrival when the robot is where the leg's subgoal is reached
        without standing on it (MinigridEpisodeWorld.reached / arrive); returns the cell
        of the map query, or None when there is nothing to do here."""
        target, cell = self.leg.target, self.robot
        if target is None or self.done or cell == tuple(target):
            return None
        if not self.side.reached(cell, target):
            return None
        done = self.side.arrive(cell, target)
        return None if done is None else tuple(done[1])

    def _declare_done(self, seen):
        """The last goal reached: declare the mission done (missions that ask for it)."""
        ex = self.leg.executive
        if self.done or ex.subgoal is None or ex.subgoal != ex.goal:
            return
        if len(ex.goals_reached) + 1 < len(self.plan):
            return
        if seen is not None or self.robot == self.leg.target:
            self.drv.act(ACT_DONE)

    # --- the task ------------------------------------------------------------------------
    def policy_letters(self, config: AgentConfig | None = None) -> list[str]:
        """The goal sequence the mission asks for (minigrid_policy.derive_policy), as the
        letters of the layout. MinigridError for a mission no skill serves."""
        if config is not None and config != self.config:
            self.config = config
            self._reset()
        return [s.letter for s in self.plan]


def leg_of(agent) -> dict:
    """The leg message of an executive (core Executive of ``agent``): what the world side
    needs to act at the arrival."""
    ex, names = agent.executive, agent.names
    leg = {'subgoal': None if ex.subgoal is None else names[ex.subgoal],
           'goal': None if ex.goal is None else names[ex.goal],
           'reached': list(ex.goals_reached)}
    if ex.target_cell is not None:
        leg['row'], leg['col'] = (int(v) for v in ex.target_cell)
    return leg


def run_graph_semantics(sim: MinigridSim, config: AgentConfig | None = None,
                        max_moves: int = 0):
    """The node graph's chain in one process: the planners see the layout text (as the
    executive and object_planner parse it), the grid CML is gated by maze_sim's touch
    sensors and heading and imagines its route on (the lookahead) over the layout's
    maze and closed cells, each C_P move and each arrival is the sim's step on the leg the
    executive would send, a layout change reopens doors in C_O's gating. Returns the core
    EpisodeResult; ``sim`` holds the Minigrid outcome."""
    config = config or AgentConfig()
    letters = sim.policy_letters(config)
    maze = parse_maze(sim.maze.to_text().lower(), source='layout')
    maze.closed_doors = sim.layout_closed()
    maze.edges = [tuple(e) for e in sim.layout_edges()]      # the layout's 'edges'
    agent = Agent(maze, config, landmarks=False)             # the env's own object graph
    world = SimWorld(sim, agent)
    agent.planner.closed = set(maze.closed_doors)
    agent.planner.goal_only = sim.goal_only()
    agent.planner.rebuild(world.graph)
    return agent.run(letters, max_moves=max_moves or None, world=world, lookahead=True)


class SimWorld(TurningWorld):
    """The episode's world backed by the sim, as the graph's nodes see it: touch and
    heading from maze_sim, each move gated as grid_planner gates it (heading_gating) and
    imagined over the layout (its maze and closed cells), a move or an arrival made by
    the sim's step on the executive's leg; a layout change (a door unlocked by its key,
    an object picked up) reopens the door in C_O's gating and the cell in C_P's."""

    def __init__(self, sim: MinigridSim, agent: Agent):
        super().__init__(agent.maze, sim.closed_cells())
        self.sim, self.agent = sim, agent
        self.graph = ObjectGraph.from_json(sim.layout_graph(), agent.maze.objects)  # the layout's

    @property
    def heading(self) -> int:
        return self.sim.heading

    @property
    def moving(self) -> bool:
        return self.sim.moving

    @property
    def done(self) -> bool:
        """The episode is over (an arrival made with the last move is observed first)."""
        return self.sim.done and getattr(self, '_seen', None) is None

    def touch(self, cell):
        return self.sim.touch(cell)

    def outcome(self):
        return self.sim.drv.verdict()

    def _layout(self):
        maze, planner = self.agent.maze, self.agent.planner
        maze.closed_doors = self.sim.layout_closed()
        self.blocked = self.sim.closed_cells()
        planner.closed = set(maze.closed_doors)
        planner.goal_only = self.sim.goal_only()
        planner.rebuild(self.graph)

    def wait(self) -> bool:
        """Every move blocked: grid_planner's null move (wait a step for objects that
        move, else the run fails boxed in)."""
        return not self._step(None, explicit=True, fail=False)['failed']

    def _step(self, move, explicit: bool = False, fail: bool = True):
        changed = self.sim.set_leg(leg_of(self.agent))
        out = self.sim.step(move, explicit)
        if out['failed'] and fail:
            raise ActionFailed(out['error'])
        if out['changed'] or changed:
            self._layout()
        return out

    def arrive(self, cell, target):
        seen, self._seen = getattr(self, '_seen', None), None
        if seen is None:                 # no arrival made with the last move: ask now
            seen = self._step(None)['seen']
        return None if seen is None else (self.sim.robot, seen)

    def move(self, cell, move):
        self._seen = self._step(move)['seen']   # the executive observes it next
        return self.sim.robot
