"""object_planner: the object CML C_O. Given the target object o* and the current object o_t
it answers with the next subgoal ô_{t+1} and the edge utilities. It owns the gating G, so
closing or opening a door is an edit here only; the object graph (objects and landmarks,
edges and their lengths) comes from maze_sim's layout.

C_O's decisions live in core.object_planner.ObjectPlannerModule; this node converts the
messages and forwards them to it. With ``knowledge:=explore`` there is no given graph: C_O
is learned online from the executive's ``discoveries`` (core/explore_log.py: each node found added, each traversal's
edge trained by the delta rule with its measured length), in order, and saved in the
state file after each one, so a respawned object_planner starts from what it learned and
catches up on the rest from the latched topic. object_query is answered on it.
"""
from __future__ import annotations

from rclpy.node import Node

from .. import ros_io
from ...core.cml import PlanningError
from ...core.explore import check_knowledge
from ...core.explore_log import DiscoveryLog
from ...core.hierarchy import build_symbols, parse_policy_names
from ...core.object_planner import ObjectPlannerModule
from .common import StateFile, agent_config, declare_parameters, spin


class ObjectPlannerNode(Node):

    def __init__(self):
        super().__init__('object_planner')
        self.params = declare_parameters(self)
        self.config = agent_config(self.params)
        self.co = ObjectPlannerModule(lambda names: build_symbols(names, self.config),
                                      self.config.theta, distance_aware=not self.config.paper)
        self.layout_seq = None
        self.answered = None                  # seq of the last query answered
        self.subgoal_pub = ros_io.make_publisher(self, 'subgoal')
        self.edge_pub = ros_io.make_publisher(self, 'edge_action')
        self.error_pub = ros_io.make_publisher(self, 'planner_error')
        self.last_query = None
        if check_knowledge(str(self.params['knowledge'])) == 'explore':
            self.start_learning()
            return
        ros_io.make_subscription(self, 'layout', self.on_layout)
        ros_io.make_subscription(self, 'object_query', self.on_query)
        ros_io.make_subscription(self, 'close_door', self.on_close_door)
        ros_io.make_subscription(self, 'open_door', self.on_open_door)

    # --- knowledge explore ----------------------------------------------------------------
    def start_learning(self):
        self.store = StateFile(self.params['state_dir'], 'object_planner')
        saved = self.store.load() or {}
        events = saved.get('events', []) if saved.get('knowledge') == 'explore' and \
            saved.get('config') == self._config_key() else []
        try:
            self.log = DiscoveryLog(self.config, events)
        except (KeyError, ValueError) as err:
            self.get_logger().warning(f'saved discoveries not used: {err}')
            self.log = DiscoveryLog(self.config)
        self.co.learn_from(self.log.graph)
        if self.log.events:
            self.get_logger().info(f'resumed the learned C_O: {self._size()}')
        ros_io.make_subscription(self, 'discoveries', self.on_discovery)
        ros_io.make_subscription(self, 'object_query', self.on_query)

    def _config_key(self) -> list:
        return [self.config.d, self.config.seed, self.config.theta, self.config.encoding]

    def _size(self) -> str:
        graph = self.log.graph
        return (f'{len(graph.names)} nodes, {len(graph.edges)} edges '
                f'({len(self.log.events)} discoveries)')

    def on_discovery(self, msg):
        try:
            applied = self.log.offer(ros_io.msg_to_discovery(msg))
        except (KeyError, ValueError) as err:
            ros_io.input_guard(self).note('discoveries', err)
            return
        if not applied:
            return                            # seen already, or waiting for an earlier one
        self.store.save({'knowledge': 'explore', 'config': self._config_key(),
                         'events': self.log.events, 'learned': self.log.graph.to_json()})
        self.get_logger().info(f'learned C_O: {self._size()}')

    def on_layout(self, msg):
        try:
            layout = ros_io.msg_to_json(msg, 'layout')
            graph, closed, goal_only = ros_io.layout_graph(
                layout, (int(self.params['rows']), int(self.params['cols'])))
        except ValueError as err:
            ros_io.input_guard(self).note('layout', err)
            return
        self.co.take_graph(graph, closed, goal_only)
        self.layout_seq = layout['seq']
        if self.last_query is not None and self.answered != ros_io.msg_seq(self.last_query):
            self.on_query(self.last_query)

    def on_close_door(self, msg):
        self.on_door(msg, closing=True)

    def on_open_door(self, msg):
        self.on_door(msg, closing=False)

    def on_door(self, msg, closing: bool):
        if self.co.planner is None:
            return
        try:
            names = parse_policy_names(ros_io.msg_to_text(msg), self.co.planner.names)
            if len(names) != 1:
                raise ValueError('name exactly one door')
            self.co.door(names[0], closing)
        except ValueError as err:
            what = 'close_door' if closing else 'open_door'
            ros_io.input_guard(self).note(what, f'{msg.data!r:.100}: {err}')

    def on_query(self, msg):
        self.last_query = msg
        if not self.co.ready:
            return
        seq = ros_io.msg_seq(msg)
        try:
            target, current = ros_io.msg_to_object_query(msg, self.config.d)
        except ValueError as err:      # not the executive's: no answer (it waits for its own)
            ros_io.input_guard(self).note('object_query', err)
            return
        try:
            _index, subgoal = self.co.answer(target, current)
        except (PlanningError, ValueError) as err:
            self.error_pub.publish(ros_io.json_to_msg({'seq': seq, 'error': str(err)}))
            self.answered = seq
            return
        self.answered = seq
        # subgoal first: the executive (and behind it the robot) waits for it; edge_action
        # is for watchers, and its utilities are computed after the answer is out.
        self.subgoal_pub.publish(ros_io.hv_to_int8_msg(subgoal, self.config.d, seq=seq,
                                                       name='subgoal'))
        u = self.co.edge_utilities(target, current)
        self.edge_pub.publish(ros_io.float_to_msg(u, len(u), seq=seq, name='edge utilities',
                                                  label='a', allow_zero=True))


def main(args=None):
    return spin(ObjectPlannerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
