"""maze_sim: owns the world — the maze, object positions, the robot — and its touch sensors.

Publishes layout (latched), pose and touch; executes each move it receives and answers on
move_result (a move into a wall is refused and says so). The layout carries C_O's object
graph, derived here from the world (objects plus landmarks, core/landmarks.py) and again
after every edit. Door and object edits from users change the world. Its state is saved after every change, so a killed and respawned
maze_sim resumes the same trial with the robot where it was.

Every decision is core.world_module.WorldModule's: this node converts each message it
gets (ros_io), forwards it to the module and publishes what the module queues; it keeps
the transport (publishers, the path timer, the standard topics' message building) and
the state and walked-path files.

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
from ...core.belief import check_view_radius
from ...core.explore import check_knowledge
from ...core.world_module import WorldModule, resume_walked
from .common import AppendLog, StateFile, agent_config, declare_world, load_world, spin


PATH_PERIOD = 0.1    # s: the walked path is republished at most this often


def _forward(name: str, settable: bool = False):
    """A node attribute that is the world module's (tests and bench poke them)."""
    def get(self):
        return getattr(self.world, name)

    def put(self, value):
        setattr(self.world, name, value)
    return property(get, put if settable else None, doc=f"the world module's {name}")


class MazeSim(Node):

    maze = _forward('maze')
    sim = _forward('sim')
    robot = _forward('robot', settable=True)
    moves = _forward('moves')
    layout_seq = _forward('layout_seq')
    last_result = _forward('last_result')
    ledger = _forward('ledger')
    graph = _forward('graph')

    def __init__(self):
        super().__init__('maze_sim')
        # sim: None unless world: minigrid:<ENV_ID>
        self.params, sim = declare_world(self)
        maze = None if sim is not None else load_world(self.params)
        explore = check_knowledge(str(self.params['knowledge'])) == 'explore'
        view_radius = check_view_radius(self.params['view_radius'])
        self.world = WorldModule(
            maze, sim, config=lambda: agent_config(self.params), explore=explore,
            view_radius=view_radius,
            world=(self.params['world'], int(self.params['world_seed'])) if sim else None)
        self.explore = explore
        self.state = StateFile(self.params['state_dir'], 'maze_sim')
        self.walked_log = AppendLog(self.params['state_dir'], 'maze_sim_walked')
        self.walked = [(*self.robot, time.time())]   # (row, col, stamp): the path so far
        if self.world.restore(self.state.load()):
            walked = resume_walked(self.walked_log.read(), self.robot)
            # not this run's log: start it here
            self.walked = walked if walked is not None else [(*self.robot, time.time())]
        self.walked_log.rewrite(self.walked)

        self.layout_pub = ros_io.make_publisher(self, 'layout')
        self.pose_pub = ros_io.make_publisher(self, 'pose')
        self.touch_pub = ros_io.make_publisher(self, 'touch')
        self.result_pub = ros_io.make_publisher(self, 'move_result')
        self.observation_pub = ros_io.make_publisher(self, 'observation') if explore else None
        ros_io.make_subscription(self, 'move', self.on_move)
        if sim is not None:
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
        self.world.layout()
        self.publish()
        self.get_logger().info(f'maze {self.maze.rows}x{self.maze.cols}, robot at {self.robot}, '
                               f'{self.moves} moves so far')

    # --- what the module queued, published --------------------------------------------
    def publish(self):
        for out in self.world.take():
            kind = out[0]
            if kind == 'pose':
                self.publish_pose(out[1], out[2])
            elif kind == 'move_result':
                self.result_pub.publish(ros_io.json_to_msg(out[1], 'move_result'))
            elif kind == 'walk':
                self.walk_to(out[1])
            elif kind == 'save':
                self.state.save(out[1])
            elif kind == 'observation':
                self.observation_pub.publish(ros_io.observation_to_msg(
                    out[1], seq=out[2], moves=out[3]))
            elif kind == 'layout':
                self.layout_pub.publish(ros_io.json_to_msg(out[1], 'layout'))
            elif kind == 'world':
                if self.std:
                    self.occupancy_pub.offer(lambda: ros_io.occupancy_to_msg(
                        self.maze, self._stamp(), self.resolution))   # built only while watched
                    self.publish_path()
            elif kind == 'warning':        # one per 5 s at most: a flood of bad edits is no log flood
                ros_io.input_guard(self).note('world', out[1], count=False, head='')

    def publish_pose(self, cell, touch):
        self.pose_pub.publish(ros_io.pose_to_msg(*cell))
        self.touch_pub.publish(ros_io.touch_to_msg(touch))
        if self.std:                          # stamped and built only while watched
            self.pose_stamped_pub.offer(lambda: ros_io.pose_stamped_to_msg(
                cell, self.maze.rows, self._stamp(), self.resolution))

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

    # --- callbacks: decode, forward, publish -------------------------------------------
    def on_leg(self, msg):
        try:
            leg = ros_io.msg_to_leg(msg)
        except ValueError as err:
            ros_io.input_guard(self).note('leg', err, head='rejected leg: ')
            return
        self.world.leg(leg)
        self.publish()

    def on_move(self, msg):
        try:
            request = ros_io.msg_to_move(msg)
        except ValueError as err:
            ros_io.input_guard(self).note('move', err, head='rejected move: ')
            return
        self.world.move(request)
        self.publish()

    def on_close_door(self, msg):
        self.world.close_door(ros_io.msg_to_text(msg))
        self.publish()

    def on_open_door(self, msg):
        self.world.open_door(ros_io.msg_to_text(msg))
        self.publish()

    def on_move_object(self, msg):
        self.world.move_object(ros_io.msg_to_text(msg))
        self.publish()


def main(args=None):
    return spin(MazeSim, args)


if __name__ == '__main__':
    raise SystemExit(main())
