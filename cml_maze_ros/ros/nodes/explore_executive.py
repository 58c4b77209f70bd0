"""The executive with ``knowledge:=explore``: core.explore_module.ExploreExecutiveModule on
the graph.

The module decides everything (the exploring agent's run of moves, the policies, the
statuses); this part of the executive node converts maze_sim's ``observation`` and the
users' ``policy_names`` for it and publishes what it queues: each move as a
``grid_target`` one cell away, each discovery on ``discoveries`` (and in
``executive_discoveries.jsonl`` in the state folder), each move's reading in
``executive_readings.jsonl`` (O(1) a move), the run's state in the state file. A respawned
executive hands the saved state, discoveries and readings back to the module, which
rebuilds the same C_O and belief and goes on with the goals not yet reached.
"""
from __future__ import annotations

import os
import time
import traceback

from .. import ros_io
from ...core.belief import check_view_radius
from ...core.explore_module import ExploreExecutiveModule
from .common import AppendLog, StateFile, after_listeners


class ExploreExecutive:
    """Publishers and subscriptions of an exploring executive, around its module."""

    def __init__(self, node):
        self.node = node
        self.params, self.config = node.params, node.config
        rows, cols = int(self.params['rows']), int(self.params['cols'])
        if str(self.params.get('world', '') or '').strip():
            raise ValueError('knowledge explore is for maze worlds, not a Minigrid world')
        self.logic = ExploreExecutiveModule(self.config, node.grid, rows, cols,
                                            check_view_radius(self.params['view_radius']),
                                            markers=bool(self.params['standard_topics']))
        self.store = StateFile(self.params['state_dir'], 'executive')
        self.log = AppendLog(self.params['state_dir'], 'executive_discoveries')
        self.readings = AppendLog(self.params['state_dir'], 'executive_readings')
        self.status_pub = ros_io.make_publisher(node, 'status')
        self.map_pub = ros_io.make_publisher(node, 'map')
        self.target_pub = ros_io.make_publisher(node, 'grid_target')
        self.discovery_pub = ros_io.make_publisher(node, 'discoveries')
        self.markers_pub = (ros_io.make_watched_publisher(node, 'markers')
                            if self.params['standard_topics'] else None)
        ros_io.make_subscription(node, 'observation', self.on_observation)
        ros_io.make_subscription(node, 'policy_names', self.on_policy_names)
        ros_io.make_subscription(node, 'policy', self.on_policy)
        for topic in ('close_door', 'open_door', 'move_object'):
            ros_io.make_subscription(node, topic, lambda msg, t=topic: self.forward(
                self.logic.reject, t, 'knowledge explore: the world is not edited while the '
                'agent learns it'))
        self.forward(self.logic.status, 'started',
                     message='executive up (knowledge explore), waiting for an observation')

    # --- forwarding -------------------------------------------------------------------
    def forward(self, call, *args, **kw):
        """Call the module, then publish what it queued. A module that breaks says why
        and the process dies as a crashed node does: the launcher respawns it, and the
        respawn resumes the saved run."""
        try:
            call(*args, **kw)
        except Exception as err:          # noqa: BLE001  (a dying executive must say why)
            self.node.get_logger().fatal(f'explorer: {err!r}\n' + traceback.format_exc())
            self.logic.status('failed', error=f'explorer: {err}')
            self.publish()
            time.sleep(0.5)
            os._exit(1)
        self.publish()

    def publish(self):
        for out in self.logic.take():
            kind = out[0]
            if kind == 'status':
                self.status_pub.publish(ros_io.status_to_msg(out[1], out[2], **out[3]))
            elif kind == 'grid_target':
                self.target_pub.publish(ros_io.float_to_msg(out[1], self.config.d, seq=out[2],
                                                            name='grid_target', allow_zero=True))
            elif kind == 'reading':
                self.readings.append(out[1])
            elif kind == 'discovery':
                if out[2]:
                    self.log.append(out[1])
                self.discovery_pub.publish(ros_io.discovery_to_msg(out[1]))
            elif kind == 'map':
                self.map_pub.publish(ros_io.map_to_msg(out[1], self.config.d, seq=out[2]))
            elif kind == 'save':
                self.store.save(out[1])
            elif kind == 'reset_logs':
                self.log.rewrite([])
                self.readings.rewrite([])
            elif kind == 'markers':
                stamp, m = self.node.get_clock().now().to_msg(), out[1]
                self.markers_pub.offer(lambda: ros_io.markers_to_msg(
                    stamp=stamp, resolution=float(self.params['resolution']), **m))
            elif kind == 'warning':
                self.node.get_logger().warning(out[1])

    # --- input ------------------------------------------------------------------------
    def on_observation(self, msg):
        try:
            obs, meta = ros_io.msg_to_observation(msg)
        except ValueError as err:
            self.node.get_logger().error(f'bad observation: {err}')
            return
        first = self.logic.agent is None
        self.forward(self.logic.observe, obs, meta)
        if first:
            self.forward(self.start)

    def start(self):
        """The first observation: the agent where the robot stands, resumed or new."""
        logic = self.logic
        if logic.start_agent(self.store.load(), self.log.read(), self.readings.read()):
            logic.resume()
        elif str(self.params['policy']).strip():      # once the listeners watch
            after_listeners(self.node, self.status_pub, self.params,
                            lambda: self.forward(logic.go, self.params['policy']))
        else:
            logic.go()

    def on_policy_names(self, msg):
        self.forward(self.logic.policy_names, ros_io.msg_to_text(msg))

    def on_policy(self, msg):
        self.forward(self.logic.reject, 'policy', 'knowledge explore takes a policy by names '
                     '(policy_names): the agent knows no object symbols before it finds the '
                     'objects')
