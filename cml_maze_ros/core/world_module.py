"""The world as the node graph wires it: messages in, messages out.

``WorldModule`` holds maze_sim's world -- a maze, or a Minigrid episode
(worlds/minigrid_sim.py MinigridSim, held as maze_sim held it) -- with the robot, its
touch sensors and every decision maze_sim's topics ask of it: which move request is new,
a re-send or stale (retry.MoveLedger), the move in the maze or on the env, the
move_result, the layout (with C_O's object graph derived from the world, its landmarks
kept), the world edits and their checks, knowledge explore's sensor readings, and the
saved state a respawned maze_sim resumes. Each input is a method taking what the topic
carries (plain values, as ros_io decodes them); what maze_sim publishes in answer is
queued, in the order it goes out, and taken by :meth:`take`. The node converts
messages, forwards them here and publishes what comes out (the standard topics, which
need clocks and message types, and the state and walked-path files stay there).

Outputs: ('layout', dict), ('observation', Observation, seq, moves) (knowledge explore:
the agent's reading), ('world',) (the layout went out: the standard topics' view of the
world, OccupancyGrid and walked Path, follows), ('pose', cell, touch), ('move_result',
dict), ('walk', cell) (the robot walked onto ``cell``: the walked path grows),
('save', state dict) (what :meth:`restore` takes back), ('warning', text).
"""
from __future__ import annotations

from .retry import EXECUTE, REPLAY, MoveLedger
from .belief import Sensors, check_view_radius
from .grid import shared_grid
from .hierarchy import AgentConfig, parse_policy_names, world_graph
from .world import MazeError


def parse_move_object(text: str) -> tuple[str, int, int]:
    """'<name> <row> <col>' -> (name, row, col); raises ValueError saying what is wrong
    (ros_io re-exports it)."""
    parts = str(text).split()
    if len(parts) != 3:
        raise ValueError(f"move_object needs '<name> <row> <col>', got {text!r}")
    try:
        return parts[0], int(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f'move_object row and col must be integers, got {text!r}') from None


def resume_walked(logged: list, robot) -> list | None:
    """The walked path (row, col, stamp) to go on with after a restore, from what the
    walked log holds: the log without a last step that the state save never saw (logged,
    then killed before the save), when it ends where the robot is; None when it is not
    this run's log (start it again at the robot)."""
    walked = [tuple(p) for p in logged]
    robot = tuple(robot)
    if len(walked) > 1 and tuple(walked[-2][:2]) == robot and tuple(walked[-1][:2]) != robot:
        walked.pop()
    if walked and tuple(walked[-1][:2]) == robot:
        return walked
    return None


class WorldModule:
    """maze_sim's decisions (see the module docstring) over ``maze``, or over the Minigrid
    world ``sim`` (its maze and robot are the sim's).

    ``config``: the AgentConfig C_O's graph is derived with, or a callable giving it (read
    at the first graph: a world that derives none never needs it); ``grid``: the grid CML
    of that derivation (default: the shared one of the maze's size). ``explore``:
    knowledge explore (an observation at start and after every move; no graph in the
    layout), with sensors of ``view_radius``. ``world``: (world parameter, world seed)
    of a Minigrid world, saved with its env actions and checked on restore."""

    def __init__(self, maze=None, sim=None, *, config=None, grid=None, explore: bool = False,
                 view_radius: int = 0, world: tuple | None = None):
        self.sim = sim
        if sim is not None:
            maze, self.robot = sim.maze, sim.robot
        elif maze is None:
            raise ValueError('a WorldModule needs a maze or a Minigrid sim')
        else:
            self.robot = maze.objects['h']
        self.maze = maze
        self.initial = maze.to_text()          # the trial's world, before any edit
        self.explore, self.view_radius = bool(explore), view_radius
        if self.explore and sim is not None:
            raise ValueError('knowledge explore is for maze worlds, not a Minigrid world')
        self.world = world
        self._config = AgentConfig() if config is None else config
        self._grid = grid
        self.out: list = []
        self.sensors = None            # knowledge explore: what the agent may read
        self.moves = 0
        self.layout_seq = 0
        self.ledger = MoveLedger()     # (session, seq) of the last executed move
        self.last_result = None        # its move_result, replayed for a re-sent request
        self.graph = None              # C_O's object graph (objects + landmarks), maze worlds
        self._landmarks = {}           # landmarks of the saved run, kept as nodes
        self.leg_seq, self.held = 0, None       # a Minigrid world: the executive's leg

    def take(self) -> list:
        """What was queued since the last take, in order."""
        out, self.out = self.out, []
        return out

    # --- saved state -------------------------------------------------------------------
    def state(self) -> dict:
        """The saved run: enough for :meth:`restore` to resume it in a respawned maze_sim."""
        return {'maze': self.initial, 'robot': list(self.robot),
                'moves': self.moves, 'layout_seq': self.layout_seq,
                'objects': {k: list(v) for k, v in self.maze.objects.items()},
                'closed_doors': sorted(self.maze.closed_doors),
                'ledger': self.ledger.to_json(),
                'last_result': self.last_result,
                'landmarks': {} if self.graph is None else self.graph.to_json()['landmarks'],
                **({'world': self.world[0], 'world_seed': self.world[1],
                    'env_actions': list(self.sim.actions)} if self.sim else {})}

    def restore(self, saved) -> bool:
        """Resume ``saved`` (a :meth:`state`) when it is this trial's (the same initial
        world; a Minigrid world: the same env and seed, its actions replayed); False, and
        nothing changed, when it is not."""
        if not saved or saved.get('maze') != self.initial:
            return False
        if self.sim is not None:
            if saved.get('world') != self.world[0] or saved.get('world_seed') != self.world[1]:
                return False
            self.sim.replay(saved.get('env_actions', []))
            saved = dict(saved, robot=list(self.sim.robot), closed_doors=[], objects={})
        for name, cell in saved['objects'].items():
            if self.maze.objects.get(name) != tuple(cell):
                self.maze.move_object(name, tuple(cell))
        for door in saved['closed_doors']:
            self.maze.close_door(door)
        self.robot = tuple(saved['robot'])
        self.moves = saved['moves']
        self.layout_seq = saved['layout_seq']
        self.ledger = MoveLedger.from_json(saved.get('ledger'))
        self.last_result = saved['last_result']
        self._landmarks = {n: tuple(c) for n, c in saved.get('landmarks', {}).items()}
        return True

    def _save(self):
        self.out.append(('save', self.state()))

    # --- what the world shows ----------------------------------------------------------
    @property
    def config(self) -> AgentConfig:
        if callable(self._config):
            self._config = self._config()
        return self._config

    def derive_graph(self):
        """C_O's object graph for the world as it is now (core world_graph): the landmarks
        of the previous graph (or of the saved run) are kept as nodes."""
        config = self.config
        if self._grid is None:
            self._grid = shared_grid(self.maze.rows, self.maze.cols, config.d, config.seed)
        anchors = self._landmarks if self.graph is None else self.graph.landmark_cells()
        self.graph = world_graph(self.maze, self._grid, not config.paper, anchors)
        return self.graph

    def layout(self) -> dict:
        """Publish the world: the layout (a new seq), knowledge explore's reading, the
        pose and touch; then save. Returns the layout."""
        self.layout_seq += 1
        maze, sim = self.maze, self.sim
        layout = {
            'seq': self.layout_seq, 'rows': maze.rows, 'cols': maze.cols,
            'maze': maze.to_text(), 'objects': dict(maze.objects),
            'doors': list(maze.doors), 'closed_doors': sorted(
                maze.closed_doors if sim is None else sim.layout_closed()),
            'robot': self.robot, 'moves': self.moves}
        if sim is not None:
            layout['edges'] = sim.layout_edges()
            layout['graph'] = sim.layout_graph()
            layout['minigrid'] = sim.summary()
            layout['heading'] = sim.heading
            layout['goal_only'] = sorted(sim.goal_only())
            layout['blocked'] = sorted(sim.closed_cells())
            layout['moving'] = sim.moving
        elif not self.explore:
            layout['graph'] = self.derive_graph().to_json()
        self.out.append(('layout', layout))
        if self.explore:
            self.sensors = Sensors(maze, self.view_radius)      # after every world edit
            self._observe(self.ledger_seq())
        self.out.append(('world',))
        self._pose()
        self._save()
        return layout

    def set_view_radius(self, radius) -> int:
        """Knowledge explore: the sensors see ``radius`` from the next observation on;
        ValueError for a bad radius or a world that is not explored."""
        if not self.explore:
            raise ValueError('the view radius is read with knowledge explore only')
        self.view_radius = check_view_radius(radius)
        if self.sensors is not None:
            self.sensors = Sensors(self.maze, self.view_radius)
        return self.view_radius

    def _observe(self, seq: int):
        self.out.append(('observation', self.sensors.sense(self.robot), seq, self.moves))

    def ledger_seq(self) -> int:
        """The seq of the last move answered (0: none)."""
        return int(self.last_result['seq']) if self.last_result else 0

    def _pose(self):
        self.out.append(('pose', self.robot, self.touch()))

    def touch(self):
        """The touch sensors where the robot stands (a Minigrid world: objects that move
        are read where they are now)."""
        return self.maze.touch(self.robot) if self.sim is None else self.sim.touch()

    # --- moves -------------------------------------------------------------------------
    def leg(self, leg: dict):
        """The executive's leg (a Minigrid world): what to do at its arrival. A move held
        back for it goes now."""
        if self.sim is None:
            self.out.append(('warning', 'rejected leg: the world is a maze, not a Minigrid env'))
            return
        try:
            changed = self.sim.set_leg(leg)
        except ValueError as err:
            self.out.append(('warning', f'rejected leg: {err}'))
            return
        self.leg_seq = leg['seq']
        if changed:
            self.layout()             # a door to go to is open in C_O's gating now
        held, self.held = self.held, None
        if held is not None:
            self.move(held)

    def move(self, request: dict):
        """A move request (ros_io.msg_to_move's dict): executed once per (session, seq),
        answered again when re-sent, dropped when stale; a Minigrid world holds a move of
        a leg it has not heard of yet until that leg comes."""
        sim = self.sim
        if sim is not None and int(request.get('target_seq', 0)) > self.leg_seq:
            self.held = request      # a move of a leg whose arrival is not known yet
            return
        session, seq = str(request.get('session', '')), request['seq']
        verdict = self.ledger.classify(session, seq)
        if verdict == REPLAY and self.last_result is not None:
            # A re-sent request (its answer was lost): answer again, do not move twice.
            self.out.append(('move_result', self.last_result))
            return
        if verdict != EXECUTE:
            return     # stale: older than the last move of its session, or a replaced session
        accepted, error, changed, out, before = True, None, False, None, self.robot
        if sim is not None:
            out = sim.step(request['move'], explicit=request['move'] is None)
            accepted, error, changed = out['accepted'], out['error'], out['changed']
            self.robot = sim.robot
            self.moves += int(out['moved'])
            if error:
                self.out.append(('warning', error))
            if self.robot != before:
                self.out.append(('walk', self.robot))
        else:
            try:
                if request['move'] is None:
                    raise MazeError('a null move is for a Minigrid world')
                self.robot = self.maze.move(self.robot, request['move'])
                self.moves += 1
            except MazeError as err:
                accepted, error = False, f'blocked: {err}'
                self.out.append(('warning', error))
        if accepted and sim is None:
            self.out.append(('walk', self.robot))
        touch = self.touch()
        self.ledger.executed(session, seq)
        result = {'seq': request['seq'], 'row': self.robot[0], 'col': self.robot[1],
                  'touch': touch.astype(int).tolist(), 'accepted': accepted,
                  'error': error, 'moves': self.moves,
                  'session': request.get('session', '')}
        if sim is not None:
            result['minigrid'] = sim.summary()
            result['heading'] = sim.heading
            result['target_seq'] = int(request.get('target_seq', 0))
            if out['seen'] is not None:
                result['seen'] = list(out['seen'])
            if out['failed']:
                result['failed'] = True
        if changed:
            self.layout()             # a key picked up unlocks its door: layout first
        # The layout this answer follows: layout and move_result are two topics, whose
        # samples may reach a node in either order; a node takes the answer once it has
        # that layout (what it decides next may depend on the edit).
        result['layout_seq'] = self.layout_seq
        self.last_result = result
        self._save()
        if self.explore:              # the agent's reading first: the executive waits on it
            self._observe(request['seq'])
        self.out.append(('move_result', result))
        self._pose()

    # --- world edits -------------------------------------------------------------------
    def _door(self, text: str):
        names = parse_policy_names(text, self.maze.object_names)
        if len(names) != 1:
            raise MazeError('name exactly one door')
        return names[0]

    def close_door(self, text: str):
        """A user's close_door (a door's name): refused while the robot stands in it."""
        def edit():
            door = self._door(text)
            if door in self.maze.objects and tuple(self.maze.objects[door]) == tuple(self.robot):
                raise MazeError(f'cannot close {door}: the robot stands in it')
            self.maze.close_door(door)
        self._edit(edit, 'close_door', text)

    def open_door(self, text: str):
        self._edit(lambda: self.maze.open_door(self._door(text)), 'open_door', text)

    def move_object(self, text: str):
        """A user's move_object: '<name> <row> <col>'."""
        def edit():
            name, row, col = parse_move_object(text)
            letter = parse_policy_names(name, self.maze.object_names)[0]
            self.maze.move_object(letter, (row, col))
        self._edit(edit, 'move_object', text)

    def _edit(self, edit, what: str, text: str):
        """A world edit: refused with one warning line (a Minigrid world, or what the edit
        names is wrong), else made; either way the layout goes out again."""
        if self.sim is not None:
            self.out.append(('warning', f'rejected {what} {text!r}: the world is a Minigrid '
                                        'env, edit it in Minigrid'))
            return
        try:
            edit()
        except ValueError as err:
            self.out.append(('warning', f'rejected {what} {text!r}: {err}'))
            # object_planner applies door edits on its own: the layout, unchanged, brings
            # every node back to the world as it is
            self.layout()
            return
        self.layout()
