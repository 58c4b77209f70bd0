"""A Minigrid env as the world of the ROS node graph (``world: minigrid:<ENV_ID>``).

maze_sim holds a :class:`MinigridSim`: the env's grid turned into our maze by the adapter
(:class:`~cml_maze_ros.worlds.minigrid_adapter.MinigridWorld`), published as the usual
layout, and each N/E/S/W move the grid planner asks for executed on the env itself:

* the turns to face the move (turn-left / turn-right, counted by Minigrid as steps), then
  ``forward``;
* a move into a key: ``pickup`` first (putting down what is carried on a free neighbour,
  which then reads as blocked), so the robot stands on the key's cell holding the key;
* a move into a closed door: ``toggle`` first (a locked one opens only with its key);
* a move onto the goal square ends the episode with Minigrid's reward.

Locked doors are the layout's closed doors until the robot carries their key; then they
leave ``closed_doors`` (maze_sim republishes the layout and the object planner reopens
them in its gating). Lava, walls, distractor objects and balls/boxes read as blocked on
the touch sensors. The planners and the executive are the ordinary nodes: they see a maze
with letters, as for a maze file.

The run state is the list of Minigrid actions taken: a respawned maze_sim resets the env
with the same seed and replays them (Minigrid is deterministic given the seed).

No rclpy here, so the same logic runs in-process (:func:`run_graph_semantics`).
"""
from __future__ import annotations

import numpy as np

from ..core.episode import World
from ..core.grid import heading_gating
from ..core.hierarchy import Agent, AgentConfig, ObjectPlanner, build_symbols
from ..core.world import DELTAS, MOVES, MazeError, parse_maze
from .minigrid_adapter import (ACT_FORWARD, ACT_PICKUP, ACT_TOGGLE, MOVE_TO_DIR, Driver,
                               MinigridError, MinigridWorld, derive_policy, make_env,
                               reset_env)

WORLD_PREFIX = 'minigrid:'
# Objects the graph can make a goal: the robot ends a leg standing on the object's cell.
GOAL_KINDS = ('start', 'door', 'doorway', 'key', 'goal')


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


class MinigridSim:
    """One Minigrid episode as maze_sim's world: maze, robot cell, moves, touch."""

    def __init__(self, env_id: str, seed: int = 0):
        self.env_id, self.seed = str(env_id), int(seed)
        self.env = make_env(self.env_id)
        try:
            self._reset()
        except BaseException:
            self.env.close()
            raise

    def _reset(self):
        reset_env(self.env, self.seed)
        self.world = MinigridWorld.from_env(self.env)
        self.maze = self.world.maze
        self.actions: list[int] = []
        self.drv = _RecordingDriver(self.env, self.actions)
        self.sync()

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
                'mission': self.world.mission}

    def replay(self, actions):
        """Reset with the same seed and send ``actions`` again (a respawned maze_sim)."""
        self._reset()
        for a in actions:
            self.drv.act(int(a))
        self.sync()

    def sync(self) -> bool:
        """Read the env's grid back into the maze: locked doors without their key carried
        are closed, other Minigrid objects that are not maze objects (or a put-down key)
        are obstacles, balls and boxes that are maze objects are blocked. Returns True
        when the closed doors changed (the layout must be republished)."""
        u = self.env.unwrapped
        grid, carrying = u.grid, u.carrying
        cells = {i.cell: n for n, i in self.world.info.items()}
        closed, blocked = set(), set()
        obstacles = np.zeros(self.maze.shape, dtype=bool)
        for y in range(grid.height):
            for x in range(grid.width):
                obj = grid.get(x, y)
                cell = (y, x)
                if obj is None or obj.type in ('wall', 'lava', 'floor') or self.maze.walls[cell]:
                    continue
                letter = cells.get(cell)
                if letter is None:
                    obstacles[cell] = True
                elif obj.type == 'door':
                    if obj.is_locked and not (carrying is not None and carrying.type == 'key'
                                              and carrying.color == obj.color):
                        closed.add(letter)
                elif obj.type in ('ball', 'box') or (obj.type == 'key'
                                                      and self.world.info[letter].kind != 'key'):
                    blocked.add(cell)         # a ball / box, or a key put down on a letter
        changed = closed != set(self.maze.closed_doors)
        self.maze.closed_doors, self.maze.blocked, self.maze.obstacles = closed, blocked, obstacles
        return changed

    def touch(self, cell=None) -> np.ndarray:
        return self.maze.touch(self.robot if cell is None else cell)

    def layout_edges(self) -> list[list[str]]:
        """The object graph for the layout ('edges'): the adapter's graph, which adds to the
        core's line of sight the pairs of objects side by side (e.g. key and start in a
        one-wide corridor) and joins non-convex rooms; parse_maze of the text alone would
        miss those."""
        return [[a, b] for a, b in self.maze.edges]

    # --- moves ---------------------------------------------------------------------------
    def move(self, move: str) -> tuple[bool, str | None, bool]:
        """Execute one N/E/S/W move on the env. Returns (accepted, error, changed): changed
        when the closed doors changed or the episode ended (republish the layout)."""
        if move not in DELTAS:
            return False, f'unknown move {move!r}: expected one of {MOVES}', False
        if self.done:
            return False, ('the Minigrid episode is over '
                           f'({"reward " + str(round(self.drv.reward, 4)) if self.success else "no reward"})'), False
        r, c = self.robot
        target = (r + DELTAS[move][0], c + DELTAS[move][1])
        if not self.maze.is_free(*target):
            return False, f'blocked: move {move} from {(r, c)} runs into a wall', False
        u = self.env.unwrapped
        obj = u.grid.get(target[1], target[0])
        self.drv.face(MOVE_TO_DIR[move])
        if obj is not None and obj.type == 'key' and not self.done:
            if u.carrying is not None and self.drv.drop_aside(target) is None:
                return False, f'cannot put down the {u.carrying.type} to pick up the key', self.sync()
            self.drv.act(ACT_PICKUP)
        elif obj is not None and obj.type == 'door' and not obj.is_open and not self.done:
            self.drv.act(ACT_TOGGLE)
            if not obj.is_open:
                return False, f'the {obj.color} door at {target} does not open', self.sync()
        if not self.done:
            self.drv.act(ACT_FORWARD)
        changed = self.sync() or self.done        # the episode's end is news for the layout
        if self.robot != target:
            if self.drv.truncated:
                return False, f'the Minigrid episode hit its time limit ({self.drv.steps} steps)', changed
            return False, f'move {move} from {(r, c)} was blocked in Minigrid', changed
        return True, None, changed

    # --- the task ------------------------------------------------------------------------
    def policy_letters(self, config: AgentConfig | None = None) -> list[str]:
        """The goal sequence the mission asks for (minigrid_adapter.derive_policy), as the
        letters of the layout. MinigridError for goals the graph cannot do (a "go to" a
        ball or box: the robot cannot stand on it)."""
        config = config or AgentConfig()
        maze = self.maze.copy()
        planner = ObjectPlanner(maze, build_symbols(maze.object_names, config), config.theta,
                                distance_aware=not config.paper)
        plan = derive_policy(self.world, planner)
        bad = [s for s in plan if self.world.info[s.letter].kind not in GOAL_KINDS]
        if bad:
            labels = ', '.join(self.world.info[s.letter].label for s in bad)
            raise MinigridError(f'{self.env_id}: the node graph reaches goals by standing on '
                                f'them, which {labels} does not allow; use cml-maze minigrid')
        return [s.letter for s in plan]


def run_graph_semantics(sim: MinigridSim, config: AgentConfig | None = None,
                        max_moves: int = 0):
    """The node graph's chain in one process: the planners see the layout text (as the
    executive and object_planner parse it), the grid CML is gated by maze_sim's touch
    sensors, moves are executed by the sim, a layout change reopens doors in C_O's gating.
    Returns the core EpisodeResult; ``sim`` holds the Minigrid outcome."""
    config = config or AgentConfig()
    letters = sim.policy_letters(config)
    maze = parse_maze(sim.maze.to_text().lower(), source='layout')
    maze.closed_doors = set(sim.maze.closed_doors)
    maze.edges = [tuple(e) for e in sim.layout_edges()]      # the layout's 'edges'
    agent = Agent(maze, config, landmarks=False)             # the env's own object graph
    return agent.run(letters, max_moves=max_moves or None, world=SimWorld(sim, agent))


class SimWorld(World):
    """The episode's world backed by the sim: touch from maze_sim, moves on the env, each
    move gated as grid_planner gates it (by touch and the turns it costs, heading_gating);
    a layout change (a door unlocked by its key) reopens the door in C_O's gating."""

    def __init__(self, sim: MinigridSim, agent: Agent):
        super().__init__(agent.maze)
        self.sim, self.agent = sim, agent

    @property
    def heading(self) -> int:
        return self.sim.heading

    @property
    def done(self) -> bool:
        return self.sim.done

    def touch(self, cell):
        return self.sim.touch(cell)

    def gating(self, touch, heading):
        return heading_gating(touch, heading)

    def move(self, cell, move):
        accepted, error, changed = self.sim.move(move)
        if not accepted:
            raise MazeError(error)
        if changed:
            maze, planner = self.agent.maze, self.agent.planner
            maze.closed_doors = set(self.sim.maze.closed_doors)
            planner.closed = set(maze.closed_doors)
            planner.rebuild(maze)
        return self.sim.robot
