"""The node graph's modules wired by direct calls: the same objects the nodes forward to.

``GraphModulesBus`` holds an ExecutiveModule, an ObjectPlannerModule, a
GridPlannerModule and a WorldModule, as the executive, object_planner, grid_planner and
maze_sim nodes do: the world module answers each move (its move_result) and takes the
door edits (its layout, with C_O's graph derived again), as maze_sim does.
Each module's queued messages are delivered in the order they were queued, as DDS
delivers one topic's messages in order; C_P moves once every message is delivered (the
graph's grid_planner waits on move_result). So this runs, in one process, the decisions
the node graph makes over DDS, and its path is compared with the in-process Episode's
(core/episode.py) on every maze kind: the two wirings make the same moves.

Given knowledge on a maze world (no Minigrid world, no exploring): those are the modes
whose every decision lives in these four modules.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .cml import PlanningError
from .executive_module import ExecutiveModule, next_seq
from .grid import shared_grid
from .grid_planner import GridPlannerModule, SensedWorld
from .hierarchy import AgentConfig, build_symbols
from .object_planner import ObjectPlannerModule
from .world import MOVES, Maze, MazeError
from .world_module import WorldModule


@dataclass
class BusRun:
    """What a policy did on the bus: the cells stood on (start first), the moves, how the
    executive ended (its run state and reason) and every status it published."""
    path: list
    moves: int = 0
    state: str = ''
    reason: str = ''
    goals_reached: list = field(default_factory=list)
    statuses: list = field(default_factory=list)


class GraphModulesBus:
    """The executive, C_O, C_P and maze_sim (world) modules of the node graph over one
    maze world."""

    def __init__(self, maze: Maze, config: AgentConfig = AgentConfig(), grid=None):
        self.maze, self.config = maze, config
        self.grid = grid or shared_grid(maze.rows, maze.cols, config.d, config.seed)
        # maze_sim's decisions over the maze: C_O's graph as its first layout carries it
        self.world = WorldModule(maze, config=config, grid=self.grid)
        self.graph = self.world.derive_graph()
        self.executive = ExecutiveModule(config, self.grid)
        self.co = ObjectPlannerModule(lambda names: build_symbols(names, config), config.theta,
                                      distance_aware=not config.paper)
        self.co.take_graph(self.graph, maze.closed_doors)
        budget = config.max_leg_moves or 2 * maze.rows * maze.cols
        self.cp = GridPlannerModule(self.grid, None if config.paper else 'visited',
                                    budget=budget)
        self.sensed = SensedWorld()
        self.robot = None
        self.on_move = None
        self.leg = None               # the grid_target seq C_P walks
        self.moves = 0
        self.move_seq = 0             # grid_planner's move request counter

    def run(self, policy: str, start=None, max_moves: int | None = None,
            on_move=None) -> BusRun:
        """Publish ``policy`` (names) to the executive and run until it completes or fails
        (or ``max_moves`` are made); the robot starts at ``start`` (home by default) on the
        first run, and where the last run left it after that. ``on_move(bus, cell)`` after
        each move (world edits mid-run go through it)."""
        self.on_move = on_move
        ex = self.executive
        if self.robot is None:
            self.robot = tuple(start or self.maze.objects['h'])
            self.world.robot = self.robot
            ex.layout({'robot': list(self.robot), 'moves': 0}, self.maze, self.graph)
        out = BusRun([self.robot])
        moves0 = self.moves
        ex.policy_names(policy)
        self.deliver(out)
        limit = max_moves or ex.ex.leg_budget * (len(policy.split()) + 1) * 4
        while ex.ex.state == 'running' and self.moves - moves0 < limit:
            if not self.step(out):
                break
        core = ex.ex
        out.moves, out.state, out.reason = self.moves - moves0, core.state, core.reason
        out.goals_reached = list(core.goals_reached)
        return out

    def close_door(self, name: str):
        """A door closed mid-run, as the graph takes it: maze_sim's world module closes it
        and sends a new layout (C_O's graph derived again, its landmarks kept),
        object_planner zeroes its edges, the executive replans when it was heading for it.
        MazeError when the world refuses the edit (its warning)."""
        self.world.close_door(name)
        queued = self.world.take()
        refused = [msg[1] for msg in queued if msg[0] == 'warning']
        if refused:
            raise MazeError(refused[0])
        layout = next(msg[1] for msg in queued if msg[0] == 'layout')
        self.graph = self.world.graph
        self.executive.door_edit(name, closing=True)
        self.co.door(name, closing=True)
        self.co.take_graph(self.graph, self.maze.closed_doors)
        self.executive.layout(layout, self.maze, self.graph)

    def deliver(self, out: BusRun):
        """Every message the executive queued, to the module that subscribes to it, until
        none is left (an answer may queue more)."""
        ex = self.executive
        while True:
            queued = ex.take()
            if not queued:
                return
            for msg in queued:
                kind = msg[0]
                if kind == 'object_query':
                    self.answer(*msg[1:])
                elif kind == 'grid_target':
                    self.leg = msg[2]
                    self.cp.start_leg(self.robot, msg[1])
                elif kind == 'status':
                    out.statuses.append((msg[1], msg[3]))
                elif kind == 'drive_soon':
                    ex.drive()

    def answer(self, target, current, seq):
        """object_planner: the query's subgoal, or its planner_error."""
        try:
            _index, subgoal = self.co.answer(target, current)
        except PlanningError as err:
            self.executive.planner_error(seq, str(err))
            return
        self.executive.subgoal(seq, subgoal)

    def step(self, out: BusRun) -> bool:
        """grid_planner's next move and maze_sim's answer (the world module's
        move_result; MazeError if it refused the move); False when C_P has none."""
        if self.leg is None or self.cp.arrived():
            return False
        self.sensed.reading = self.maze.touch(self.robot)
        step = self.cp.choose(self.robot, self.sensed)
        if step is None:
            return False                       # boxed in: the graph's grid_planner waits
        self.move_seq = next_seq(self.move_seq)
        self.world.move({'move': MOVES[step.move], 'seq': self.move_seq, 'session': 'bus'})
        result = next(msg[1] for msg in self.world.take() if msg[0] == 'move_result')
        if not result['accepted']:
            raise MazeError(result['error'])
        self.robot, self.moves = self.world.robot, self.world.moves
        out.path.append(self.robot)
        self.cp.moved(self.robot, step.next_state)
        if self.on_move is not None:
            self.on_move(self, self.robot)
        self.executive.move_result(result)
        self.deliver(out)
        return True
