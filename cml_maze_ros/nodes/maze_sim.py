"""maze_sim: owns the world — the maze, object positions, the robot — and its touch sensors.

Publishes layout (latched), pose and touch; executes each move it receives and answers on
move_result (a move into a wall is refused and says so). The layout carries C_O's object
graph, derived here from the world (objects plus landmarks, core/landmarks.py) and again
after every edit. Door and object edits from users change the world. Its state is saved after every change, so a killed and respawned
maze_sim resumes the same trial with the robot where it was.

With ``standard_topics`` it also publishes the world as an OccupancyGrid (``occupancy``),
the robot as a PoseStamped (``pose_stamped``) and the path walked since the start as a
Path (``path``, at most ten times a second), in the map frame of ros_std.

With ``world: minigrid:<ENV_ID>`` the world is a Minigrid env (worlds/minigrid_sim.py):
the layout is its grid as a maze (plus the env's object graph, ``edges``, and the episode's
``minigrid`` summary), each move runs on the env as turns + forward, and the action at an
arrival (pick up, toggle, put down next to, open a box, step into a door) runs there on
the executive's ``leg`` before and after each move; its move_result then names the cell
of the map query (``seen``). World edits are refused there.

With ``knowledge:=explore`` the agent's nodes get only what its sensors read
(core/belief.py Sensors, ``view_radius``): one ``observation`` at start and after every
move (touch, the object on the robot's cell, the cells in view). The layout is still
published, for the launcher's view and users, but without C_O's graph.
"""
from __future__ import annotations

import time

from rclpy.node import Node

from .. import ros_io
from ..core.belief import Sensors, check_view_radius
from ..core.explore import check_knowledge
from ..core.grid import shared_grid
from ..core.hierarchy import parse_policy_names, world_graph
from ..core.world import MazeError
from ..retry import EXECUTE, REPLAY, MoveLedger
from .common import AppendLog, StateFile, agent_config, declare_world, load_world, spin


PATH_PERIOD = 0.1    # s: the walked path is republished at most this often


class MazeSim(Node):

    def __init__(self):
        super().__init__('maze_sim')
        # self.sim: None unless world: minigrid:<ENV_ID>
        self.params, self.sim = declare_world(self)
        if self.sim is not None:
            self.maze = self.sim.maze
            self.robot = self.sim.robot
        else:
            self.maze = load_world(self.params)
            self.robot = self.maze.objects['h']
        self._initial = self.maze.to_text()       # the trial's world, before any edit
        self.explore = check_knowledge(str(self.params['knowledge'])) == 'explore'
        self.view_radius = check_view_radius(self.params['view_radius'])
        if self.explore and self.sim is not None:
            raise ValueError('knowledge explore is for maze worlds, not a Minigrid world')
        self.sensors = None            # knowledge explore: what the agent may read
        self.moves = 0
        self.layout_seq = 0
        self.ledger = MoveLedger()     # (session, seq) of the last executed move
        self.last_result = None        # its move_result, replayed for a re-sent request
        self.state = StateFile(self.params['state_dir'], 'maze_sim')
        self.walked_log = AppendLog(self.params['state_dir'], 'maze_sim_walked')
        self.graph = None              # C_O's object graph (objects + landmarks), maze worlds
        self._landmarks = {}           # landmarks of the saved run, kept as nodes
        self.walked = [(*self.robot, time.time())]   # (row, col, stamp): the path so far
        if not self._restore():
            self.walked_log.rewrite(self.walked)

        self.layout_pub = ros_io.make_publisher(self, 'layout')
        self.pose_pub = ros_io.make_publisher(self, 'pose')
        self.touch_pub = ros_io.make_publisher(self, 'touch')
        self.result_pub = ros_io.make_publisher(self, 'move_result')
        self.observation_pub = ros_io.make_publisher(self, 'observation') if self.explore else None
        ros_io.make_subscription(self, 'move', self.on_move)
        self.leg_seq, self.held = 0, None       # a Minigrid world: the executive's leg
        if self.sim is not None:
            ros_io.make_subscription(self, 'leg', self.on_leg)
        ros_io.make_subscription(self, 'close_door', self.on_close_door)
        ros_io.make_subscription(self, 'open_door', self.on_open_door)
        ros_io.make_subscription(self, 'move_object', self.on_move_object)
        self.std = bool(self.params['standard_topics'])
        self.resolution = float(self.params['resolution'])
        if self.std:
            # built only while someone subscribes (ros_io.WatchedPublisher)
            self.occupancy_pub = ros_io.make_watched_publisher(self, 'occupancy')
            self.pose_stamped_pub = ros_io.make_watched_publisher(self, 'pose_stamped')
            self.path_pub = ros_io.make_watched_publisher(self, 'path')
            self.path_msg = None           # the walked path as a Path, grown one pose a move
            self.path_sent = 0             # its length when last published
            self.create_timer(PATH_PERIOD, self.publish_path)
        self.publish_world()
        self.get_logger().info(f'maze {self.maze.rows}x{self.maze.cols}, robot at {self.robot}, '
                               f'{self.moves} moves so far')

    # --- persistence ------------------------------------------------------------------
    def _restore(self):
        saved = self.state.load()
        if not saved or saved.get('maze') != self._initial:
            return False
        if self.sim is not None:
            if saved.get('world') != self.params['world'] or \
                    saved.get('world_seed') != int(self.params['world_seed']):
                return False
            self.sim.replay(saved.get('env_actions', []))
            saved['robot'], saved['closed_doors'] = list(self.sim.robot), []
            saved['objects'] = {}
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
        walked = [tuple(p) for p in self.walked_log.read()]
        if len(walked) > 1 and tuple(walked[-2][:2]) == self.robot and \
                tuple(walked[-1][:2]) != self.robot:
            walked.pop()                           # logged, then killed before the state save
        if walked and tuple(walked[-1][:2]) == self.robot:
            self.walked = walked
        else:                                      # not this run's log: start it here
            self.walked = [(*self.robot, time.time())]
        self.walked_log.rewrite(self.walked)
        return True

    def _save(self):
        self.state.save({'maze': self._initial, 'robot': list(self.robot),
                         'moves': self.moves, 'layout_seq': self.layout_seq,
                         'objects': {k: list(v) for k, v in self.maze.objects.items()},
                         'closed_doors': sorted(self.maze.closed_doors),
                         'ledger': self.ledger.to_json(),
                         'last_result': self.last_result,
                         'landmarks': {} if self.graph is None else self.graph.to_json()['landmarks'],
                         **({'world': self.params['world'],
                             'world_seed': int(self.params['world_seed']),
                             'env_actions': list(self.sim.actions)} if self.sim else {})})

    # --- publishing -------------------------------------------------------------------
    def publish_world(self):
        self.layout_seq += 1
        layout = {
            'seq': self.layout_seq, 'rows': self.maze.rows, 'cols': self.maze.cols,
            'maze': self.maze.to_text(), 'objects': self.maze.objects,
            'doors': self.maze.doors, 'closed_doors': sorted(
                self.maze.closed_doors if self.sim is None else self.sim.layout_closed()),
            'robot': self.robot, 'moves': self.moves}
        if self.sim is not None:
            layout['edges'] = self.sim.layout_edges()
            layout['minigrid'] = self.sim.summary()
            layout['heading'] = self.sim.heading
            layout['goal_only'] = sorted(self.sim.goal_only())
            layout['blocked'] = sorted(self.sim.closed_cells())
            layout['moving'] = self.sim.moving
        elif not self.explore:
            layout['graph'] = self.derive_graph().to_json()
        self.layout_pub.publish(ros_io.json_to_msg(layout, 'layout'))
        if self.explore:
            self.sensors = Sensors(self.maze, self.view_radius)      # after every world edit
            self.publish_observation(self.ledger_seq())
        if self.std:
            self.occupancy_pub.offer(lambda: ros_io.occupancy_to_msg(
                self.maze, self._stamp(), self.resolution))   # built only while watched
            self.publish_path()
        self.publish_pose()
        self._save()

    def publish_observation(self, seq: int):
        self.observation_pub.publish(ros_io.observation_to_msg(
            self.sensors.sense(self.robot), seq=seq, moves=self.moves))

    def ledger_seq(self) -> int:
        return int(self.last_result['seq']) if self.last_result else 0

    def derive_graph(self):
        """C_O's object graph for the world as it is now (core world_graph): the landmarks
        of the previous graph (or of the saved run) are kept as nodes."""
        config = agent_config(self.params)
        grid = shared_grid(self.maze.rows, self.maze.cols, config.d, config.seed)
        anchors = self._landmarks if self.graph is None else self.graph.landmark_cells()
        self.graph = world_graph(self.maze, grid, not config.paper, anchors)
        return self.graph

    def publish_pose(self):
        self.pose_pub.publish(ros_io.pose_to_msg(*self.robot))
        self.touch_pub.publish(ros_io.touch_to_msg(self.touch()))
        if self.std:
            cell, stamp = self.robot, self._stamp()
            self.pose_stamped_pub.offer(lambda: ros_io.pose_stamped_to_msg(
                cell, self.maze.rows, stamp, self.resolution))

    def touch(self):
        """The touch sensors where the robot stands (a Minigrid world: objects that move
        are read where they are now)."""
        return self.maze.touch(self.robot) if self.sim is None else self.sim.touch()

    def walk_to(self, cell):
        """Record an accepted move: the walked path (and its Path message, while someone
        watches it) grows by one."""
        self.walked.append((*cell, time.time()))
        self.walked_log.append(self.walked[-1])
        if self.std and self.path_msg is not None:
            if self.path_pub.watched:
                self.path_msg.poses.append(ros_io.pose_stamped_to_msg(
                    cell, self.maze.rows, self._stamp(), self.resolution))
            else:
                self.path_msg = None               # rebuilt when someone watches again

    def _path(self):
        """The walked path as a Path (built from ``walked`` once, then grown by walk_to)."""
        if self.path_msg is None:
            self.path_msg = ros_io.path_to_msg(
                [(r, c) for r, c, _t in self.walked], self.maze.rows, self._stamp(),
                self.resolution, stamps=[ros_io.stamp_of(t) for _r, _c, t in self.walked])
        self.path_msg.header.stamp = self._stamp()
        return self.path_msg

    def publish_path(self):
        """The walked path, when it grew since it was last offered (a timer calls this:
        one Path per move would cost O(moves²) on a long run)."""
        if len(self.walked) != self.path_sent:
            self.path_sent = len(self.walked)
            self.path_pub.offer(self._path)

    def before_shutdown(self):
        if self.std:
            self.publish_path()

    def _stamp(self):
        return self.get_clock().now().to_msg()

    # --- callbacks --------------------------------------------------------------------
    def on_leg(self, msg):
        """The executive's leg (a Minigrid world): what to do at its arrival. A move held
        back for it goes now."""
        try:
            leg = ros_io.msg_to_leg(msg)
            changed = self.sim.set_leg(leg)
        except ValueError as err:
            self.get_logger().warning(f'rejected leg: {err}')
            return
        self.leg_seq = leg['seq']
        if changed:
            self.publish_world()      # a door to go to is open in C_O's gating now
        held, self.held = self.held, None
        if held is not None:
            self.on_move(held)

    def on_move(self, msg):
        try:
            request = ros_io.msg_to_move(msg)
        except ValueError as err:
            self.get_logger().warning(f'rejected move: {err}')
            return
        if self.sim is not None and int(request.get('target_seq', 0)) > self.leg_seq:
            self.held = msg          # a move of a leg whose arrival is not known yet
            return
        session, seq = str(request.get('session', '')), request['seq']
        verdict = self.ledger.classify(session, seq)
        if verdict == REPLAY and self.last_result is not None:
            # A re-sent request (its answer was lost): answer again, do not move twice.
            self.result_pub.publish(ros_io.json_to_msg(self.last_result, 'move_result'))
            return
        if verdict != EXECUTE:
            return     # stale: older than the last move of its session, or a replaced session
        accepted, error, changed, out, before = True, None, False, None, self.robot
        if self.sim is not None:
            out = self.sim.step(request['move'], explicit=request['move'] is None)
            accepted, error, changed = out['accepted'], out['error'], out['changed']
            self.robot = self.sim.robot
            self.moves += int(out['moved'])
            if error:
                self.get_logger().warning(error)
            if self.robot != before:
                self.walk_to(self.robot)
        else:
            try:
                if request['move'] is None:
                    raise MazeError('a null move is for a Minigrid world')
                self.robot = self.maze.move(self.robot, request['move'])
                self.moves += 1
            except MazeError as err:
                accepted, error = False, f'blocked: {err}'
                self.get_logger().warning(error)
        if accepted and self.sim is None:
            self.walk_to(self.robot)
        touch = self.touch()
        self.ledger.executed(session, seq)
        self.last_result = {'seq': request['seq'], 'row': self.robot[0], 'col': self.robot[1],
                            'touch': touch.astype(int).tolist(), 'accepted': accepted,
                            'error': error, 'moves': self.moves,
                            'session': request.get('session', '')}
        if self.sim is not None:
            self.last_result['minigrid'] = self.sim.summary()
            self.last_result['heading'] = self.sim.heading
            self.last_result['target_seq'] = int(request.get('target_seq', 0))
            if out['seen'] is not None:
                self.last_result['seen'] = list(out['seen'])
            if out['failed']:
                self.last_result['failed'] = True
        if changed:
            self.publish_world()      # a key picked up unlocks its door: layout first
        self._save()
        if self.explore:              # the agent's reading first: the executive waits on it
            self.publish_observation(request['seq'])
        self.result_pub.publish(ros_io.json_to_msg(self.last_result, 'move_result'))
        self.publish_pose()

    def _door(self, msg):
        names = parse_policy_names(ros_io.msg_to_text(msg), self.maze.object_names)
        if len(names) != 1:
            raise MazeError('name exactly one door')
        return names[0]

    def on_close_door(self, msg):
        def edit():
            door = self._door(msg)
            if door in self.maze.objects and tuple(self.maze.objects[door]) == tuple(self.robot):
                raise MazeError(f'cannot close {door}: the robot stands in it')
            self.maze.close_door(door)
        self._edit(edit, 'close_door', msg)

    def on_open_door(self, msg):
        self._edit(lambda: self.maze.open_door(self._door(msg)), 'open_door', msg)

    def on_move_object(self, msg):
        def edit():
            name, row, col = ros_io.parse_move_object(ros_io.msg_to_text(msg))
            letter = parse_policy_names(name, self.maze.object_names)[0]
            self.maze.move_object(letter, (row, col))
        self._edit(edit, 'move_object', msg)

    def _edit(self, edit, what, msg):
        if self.sim is not None:
            self.get_logger().warning(f'rejected {what} {msg.data!r}: the world is a Minigrid '
                                      'env, edit it in Minigrid')
            return
        try:
            edit()
        except ValueError as err:
            self.get_logger().warning(f'rejected {what} {msg.data!r}: {err}')
            # object_planner applies door edits on its own: the layout, unchanged, brings
            # every node back to the world as it is
            self.publish_world()
            return
        self.publish_world()


def main(args=None):
    return spin(MazeSim, args)


if __name__ == '__main__':
    raise SystemExit(main())
