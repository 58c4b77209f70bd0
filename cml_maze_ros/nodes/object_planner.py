"""object_planner: the object CML C_O. Given the target object o* and the current object o_t
it answers with the next subgoal ô_{t+1} and the edge utilities. It owns the gating G, so
closing or opening a door is an edit here only; the object graph (objects and landmarks,
edges and their lengths) comes from maze_sim's layout.
"""
from __future__ import annotations

from rclpy.node import Node

from .. import ros_io
from ..core.cml import PlanningError
from ..core.hierarchy import ObjectPlanner, build_symbols, parse_policy_names
from .common import agent_config, declare_parameters, spin


class ObjectPlannerNode(Node):

    def __init__(self):
        super().__init__('object_planner')
        self.params = declare_parameters(self)
        self.config = agent_config(self.params)
        self.planner = None
        self.layout_seq = None
        self.answered = None                  # seq of the last query answered
        self.subgoal_pub = ros_io.make_publisher(self, 'subgoal')
        self.edge_pub = ros_io.make_publisher(self, 'edge_action')
        self.error_pub = ros_io.make_publisher(self, 'planner_error')
        ros_io.make_subscription(self, 'layout', self.on_layout)
        ros_io.make_subscription(self, 'object_query', self.on_query)
        ros_io.make_subscription(self, 'close_door', self.on_close_door)
        ros_io.make_subscription(self, 'open_door', self.on_open_door)
        self.last_query = None

    def on_layout(self, msg):
        try:
            layout = ros_io.msg_to_json(msg, 'layout')
            graph, closed = ros_io.layout_graph(layout)
        except ValueError as err:
            self.get_logger().warning(f'rejected layout: {err}')
            return
        if self.planner is None or self.planner.names != graph.names:
            symbols = build_symbols(graph.names, self.config)
            self.planner = ObjectPlanner(graph, symbols, self.config.theta,
                                         distance_aware=not self.config.paper, closed=closed)
        else:
            # Same nodes: keep states O and A; re-derive edges/weights, re-apply closures.
            self.planner.closed = set(closed)
            self.planner.rebuild(graph)
        self.layout_seq = layout['seq']
        if self.last_query is not None and self.answered != ros_io.msg_seq(self.last_query):
            self.on_query(self.last_query)

    def _door(self, msg):
        names = parse_policy_names(ros_io.msg_to_text(msg), self.planner.names)
        if len(names) != 1:
            raise ValueError('name exactly one door')
        return names[0]

    def on_close_door(self, msg):
        if self.planner is None:
            return
        try:
            self.planner.close(self._door(msg))     # zero that door's edges in G
        except ValueError as err:
            self.get_logger().warning(f'rejected close_door {msg.data!r}: {err}')

    def on_open_door(self, msg):
        if self.planner is None:
            return
        try:
            self.planner.open(self._door(msg))
        except ValueError as err:
            self.get_logger().warning(f'rejected open_door {msg.data!r}: {err}')

    def on_query(self, msg):
        self.last_query = msg
        if self.planner is None:
            return
        seq = ros_io.msg_seq(msg)
        try:
            target, current = ros_io.msg_to_object_query(msg, self.config.d)
            index, subgoal, edge = self.planner.plan(target, current)
        except (PlanningError, ValueError) as err:
            self.error_pub.publish(ros_io.json_to_msg({'seq': seq, 'error': str(err)}))
            self.answered = seq
            return
        self.answered = seq
        # subgoal first: the executive (and behind it the robot) waits for it; edge_action
        # is for watchers, and its utilities are computed after the answer is out.
        self.subgoal_pub.publish(ros_io.hv_to_int8_msg(subgoal, self.config.d, seq=seq,
                                                       name='subgoal'))
        u = self.planner.cml._U[:, self.planner.cml.recover(target)] - \
            self.planner.cml._U[:, self.planner.cml.recover(current)]
        self.edge_pub.publish(ros_io.float_to_msg(u, len(u), seq=seq, name='edge utilities',
                                                  label='a', allow_zero=True))


def main(args=None):
    return spin(ObjectPlannerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
