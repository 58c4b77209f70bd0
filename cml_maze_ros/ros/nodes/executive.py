"""executive: the policy/map executive of Algorithm A.2, as a node.

Every decision is core.executive_module.ExecutiveModule's: this node converts each
message it gets (ros_io), forwards it to the module and publishes what the module queues.
The module holds the policy hypervector and unpermutes it once per completed goal, builds the map
from maze_sim's object layout, queries it for each subgoal's position and at each new
position, and drives the object planner (object_query -> subgoal) and the grid planner
(grid_target) over topics. Users publish policy / policy_names / close_door / move_object;
every event and every rejected input is one JSON line on status. Its run state is saved
after each change, so a respawned executive continues the same run. With
``standard_topics`` it draws C_O's nodes, goal and subgoal as ``markers``.

With ``knowledge:=explore`` none of this runs: the node hosts ExploreExecutive
(explore_executive.py), the exploring agent behind maze_sim's sensor readings.
"""
from __future__ import annotations

from rclpy.node import Node

from .. import ros_io
from ...core.executive_module import ExecutiveModule
from ...core.explore import check_knowledge
from ...core.grid import shared_grid
from .common import StateFile, after_listeners, agent_config, declare_parameters, spin
from .explore_executive import ExploreExecutive
from ..action_server import ExecutiveInterfaces, interfaces_available


class ExecutiveNode(Node):

    def __init__(self):
        super().__init__('executive')
        self.params = declare_parameters(self)
        self.config = agent_config(self.params)
        self.grid = shared_grid(int(self.params['rows']), int(self.params['cols']),
                                self.config.d, self.config.seed)
        self.explorer = None
        if check_knowledge(str(self.params['knowledge'])) == 'explore':
            self.explorer = ExploreExecutive(self)     # sensors only, C_O learned online
            return
        # a Minigrid world: each leg goes to maze_sim too, which acts at its arrival
        legs = bool(str(self.params.get('world', '') or '').strip())
        self.logic = ExecutiveModule(self.config, self.grid, legs=legs,
                                     markers=bool(self.params['standard_topics']))
        self.store = StateFile(self.params['state_dir'], 'executive')
        self.resolution = float(self.params['resolution'])
        self.status_pub = ros_io.make_publisher(self, 'status')
        self.policy_pub = ros_io.make_publisher(self, 'accepted_policy')
        self.map_pub = ros_io.make_publisher(self, 'map')
        self.query_pub = ros_io.make_publisher(self, 'object_query')
        self.target_pub = ros_io.make_publisher(self, 'grid_target')
        self.leg_pub = ros_io.make_publisher(self, 'leg') if legs else None
        self.markers_pub = None
        if self.params['standard_topics']:
            self.markers_pub = ros_io.make_watched_publisher(self, 'markers')
        ros_io.make_subscription(self, 'layout', self.on_layout)
        self.pose_sub = ros_io.make_droppable_subscription(self, 'pose', self.on_pose)
        ros_io.make_subscription(self, 'move_result', self.on_move_result)
        ros_io.make_subscription(self, 'subgoal', self.on_subgoal)
        ros_io.make_subscription(self, 'planner_error', self.on_planner_error)
        ros_io.make_subscription(self, 'policy', self.on_policy)
        ros_io.make_subscription(self, 'policy_names', self.on_policy_names)
        ros_io.make_subscription(self, 'close_door', self.on_close_door)
        ros_io.make_subscription(self, 'open_door', self.on_open_door)
        ros_io.make_subscription(self, 'move_object', self.on_move_object)
        # the RunPolicy action, status_msg, get_map and get_plan (action_server.py)
        self.interfaces = ExecutiveInterfaces(self) if interfaces_available() else None
        self.guard = ros_io.input_guard(self)
        self.guard.on_drop = lambda topic, why: self.logic.count_drop(topic)
        self.progress_timeout = float(self.params['progress_timeout'])
        if self.progress_timeout > 0:             # the progress watchdog (ExecutiveModule.tick)
            self.create_timer(min(1.0, self.progress_timeout / 4), self.on_watchdog)
        self.logic.status('started', message='executive up, waiting for the layout')
        self.publish()

    def on_watchdog(self):
        self.logic.tick(self.get_clock().now().nanoseconds * 1e-9, self.progress_timeout)
        self.publish()

    # --- what the module queued, published --------------------------------------------
    def publish(self):
        d = self.config.d
        outputs = self.logic.take()
        for out in outputs:
            kind = out[0]
            if kind == 'status':
                self.status_pub.publish(ros_io.status_to_msg(out[1], out[2], **out[3]))
            elif kind == 'save':
                self.store.save(out[1])
            elif kind == 'object_query':
                self.query_pub.publish(ros_io.object_query_to_msg(out[1], out[2], d, seq=out[3]))
            elif kind == 'grid_target':
                self.target_pub.publish(ros_io.float_to_msg(out[1], d, seq=out[2],
                                                            name='grid_target', allow_zero=True))
            elif kind == 'leg':
                leg = out[1]
                self.leg_pub.publish(ros_io.leg_to_msg(leg['seq'], leg['subgoal'], leg['goal'],
                                                       leg['reached'], leg['cell']))
            elif kind == 'map':
                self.map_pub.publish(ros_io.map_to_msg(out[1], d, seq=out[2]))
            elif kind == 'accepted_policy':
                self.policy_pub.publish(ros_io.hv_to_int8_msg(out[1], d, seq=out[2],
                                                              name='policy'))
            elif kind == 'markers':
                self.publish_markers(out[1])
            elif kind == 'warning':              # rejected input: a flood logs one a while
                self.guard.note('rejected input', out[1], count=False, head='')
            elif kind == 'dropped':
                self.guard.note(out[1], out[2], count=False)
            elif kind == 'watch_pose':
                self._watch_pose(out[1])
            elif kind == 'drive_soon':
                # one-shot: give object_planner a moment to apply the same door edit first
                self.create_timer(0.05, self._drive_once)
        if self.interfaces is not None:           # after the planners' messages: off the step path
            self.interfaces.observe(outputs)

    def publish_markers(self, m):
        stamp = self.get_clock().now().to_msg()
        self.markers_pub.offer(lambda: ros_io.markers_to_msg(
            m['objects'], m['rows'], stamp, landmarks=m['landmarks'], doors=m['doors'],
            closed_doors=m['closed_doors'], goal=m['goal'], subgoal=m['subgoal'],
            resolution=self.resolution))

    def _drive_once(self):
        for timer in list(self.timers):
            if timer.callback == self._drive_once:
                timer.cancel()
                self.destroy_timer(timer)
        self.logic.drive()
        self.publish()

    def _watch_pose(self, on: bool):
        """The latched pose is watched until move_results arrive (one wake-up per move
        here would cost the graph more than the whole callback), and again after each new
        layout."""
        if on and self.pose_sub is None:
            self.pose_sub = ros_io.make_droppable_subscription(self, 'pose', self.on_pose)
        elif not on and self.pose_sub is not None:
            self.destroy_subscription(self.pose_sub)
            self.pose_sub = None

    # --- input: converted, forwarded -------------------------------------------------
    def on_layout(self, msg):
        try:
            layout = ros_io.msg_to_json(msg, 'layout')
            maze, graph = ros_io.layout_world(layout, (self.grid.rows, self.grid.cols))
        except ValueError as err:
            self.logic.drop('layout', err)
            self.publish()
            return
        if self.logic.ex is None:
            self.logic.saved = self.store.load()
        if self.logic.layout(layout, maze, graph, self.params['policy']):
            self.start_initial_policy()
        self.publish()

    def start_initial_policy(self):
        """Accept the ``policy`` parameter once the listeners watch (after_listeners)."""
        def start():
            self.logic.initial_policy(self.params['policy'])
            self.publish()
        after_listeners(self, self.status_pub, self.params, start)

    def on_pose(self, msg):
        try:
            cell = ros_io.msg_to_pose(msg)
        except ValueError as err:
            self.logic.drop('pose', err)
        else:
            self.logic.pose(cell)
        self.publish()

    def on_move_result(self, msg):
        try:
            result = ros_io.msg_to_move_result(msg)
        except ValueError as err:
            self.logic.drop('move_result', err)
        else:
            self.logic.move_result(result)
        self.publish()

    def on_subgoal(self, msg):
        hv, error = None, None
        try:
            hv = ros_io.int8_msg_to_hv(msg, self.config.d, name='subgoal')
        except ValueError as err:
            error = str(err)
        self.logic.subgoal(ros_io.msg_seq(msg), hv, error)
        self.publish()

    def on_planner_error(self, msg):
        try:
            answer = ros_io.msg_to_json(msg)
        except ValueError as err:
            self.logic.drop('planner_error', err)
        else:
            self.logic.planner_error(answer.get('seq'), answer.get('error'))
        self.publish()

    def on_policy(self, msg):
        hv, error = None, None
        try:
            hv = ros_io.int8_msg_to_hv(msg, self.config.d, name='policy', label=None)
        except ValueError as err:
            error = str(err)
        self.logic.policy(hv, error)
        self.publish()

    def on_policy_names(self, msg):
        self.logic.policy_names(ros_io.msg_to_text(msg))
        self.publish()

    def on_close_door(self, msg):
        self.logic.door_edit(ros_io.msg_to_text(msg), closing=True)
        self.publish()

    def on_open_door(self, msg):
        self.logic.door_edit(ros_io.msg_to_text(msg), closing=False)
        self.publish()

    def on_move_object(self, msg):
        try:
            name, _row, _col = ros_io.parse_move_object(ros_io.msg_to_text(msg))
        except ValueError as err:
            if self.logic.ex is not None:
                self.logic.reject('move_object', err)
        else:
            self.logic.move_object(name)
        self.publish()


def main(args=None):
    return spin(ExecutiveNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
