"""grid_planner: the grid CML C_P. Given the target grid state p* and the touch sensors it
emits the next move and the predicted next state p_{t+1} = p_t + a (path integration).

One move is outstanding at a time; a move whose answer does not come back (a sample lost
on the best-effort move hop, maze_sim restarting) is re-sent with the same seq, which
maze_sim answers without moving twice. The re-send timeout follows the measured round
trip of the moves (retry.RetryTimer: 50 ms until the first answer, then smoothed RTT + 4
deviations, 5 ms to 0.1 s, doubled after the second re-send of one move).

In a Minigrid world maze_sim acts at the arrival next to a target one cannot (or need
not) stand on; its move_result then names the cell of the map query (``seen``) and this
node waits for the next grid_target.

Every move is chosen by core.grid_planner.GridPlannerModule, the object the in-process
episode calls: this node forwards grid_target (a leg), touch and move_result to it and
publishes the move it returns. In a world where the robot turns before it moves (the
layout has a ``heading``) the module takes the pocket-aware path tracker and the
lookahead, imagining its route on over the layout's maze and ``blocked`` cells (a
TurningWorld), as the in-process Minigrid episode does; the target cell is p*'s cleanup.

With ``standard_topics`` each leg's first move also publishes ``planned_path``: the route
C_P imagines to the target (GridCML.imagine) with the touch sensors of the layout's maze
(not with ``knowledge:=explore``: there each target is one step away and the maze unknown).
"""
from __future__ import annotations

import uuid

import numpy as np
from rclpy.node import Node

from .. import ros_io
from ...core.episode import TurningWorld
from ...core.grid import shared_grid
from ...core.grid_planner import GridPlannerModule, SensedWorld
from ...core.world import MOVES
from ...core.retry import RetryTimer
from .common import agent_config, declare_parameters, spin


class GridPlanner(Node):

    def __init__(self):
        super().__init__('grid_planner')
        self.params = declare_parameters(self)
        self.config = agent_config(self.params)
        self.grid = shared_grid(int(self.params['rows']), int(self.params['cols']),
                                self.config.d, self.config.seed)
        self.tracker = not self.config.paper
        # knowledge explore: the agent does not know the maze, so no imagined planned_path
        self.explore = str(self.params['knowledge']) == 'explore'
        self.session = uuid.uuid4().hex[:8]   # lets maze_sim tell a re-send from a new move
        self.seq = 0
        self.target = None                    # (target seq, p*)
        self.cell = None
        self.touch = None
        self.heading = None                   # a world where turning costs steps (Minigrid)
        self.imagined = None                  # TurningWorld of the layout (a heading world)
        self.budget = self.config.max_leg_moves or 2 * self.grid.rows * self.grid.cols
        self.cp = GridPlannerModule(self.grid, 'visited' if self.tracker else None,
                                    budget=self.budget)
        self.leg = None                       # the target seq of the leg cp walks
        self.sensed = SensedWorld()           # the touch sensors, as C_P reads them
        self.pending = None                   # (seq, move index, predicted state)
        self.done_target = None               # a target maze_sim arrived at (Minigrid: seen)
        self.move_pub = ros_io.make_publisher(self, 'move')
        self.state_pub = ros_io.make_publisher(self, 'grid_state')
        # pose and touch give the start (latched); from the first answered move on,
        # move_result carries both and the two subscriptions are dropped (see on_result).
        ros_io.make_subscription(self, 'grid_target', self.on_target)
        self.pose_sub = ros_io.make_droppable_subscription(self, 'pose', self.on_pose)
        self.touch_sub = ros_io.make_droppable_subscription(self, 'touch', self.on_touch)
        ros_io.make_subscription(self, 'move_result', self.on_result)
        # A world edit (door, object) can change the touch sensors without a move: each new
        # layout re-subscribes to the latched touch until the next answered move.
        ros_io.make_subscription(self, 'layout', self.on_layout)
        self.layout_seq = None
        self.need_layout = 0                  # the layout the last move_result follows
        self.world = None                     # the layout's maze, for planned_path
        self.planned_for = None               # the target seq planned_path was made for
        self.plan_pub = None
        if self.params['standard_topics']:
            self.plan_pub = ros_io.make_watched_publisher(self, 'planned_path')
            self.resolution = float(self.params['resolution'])
        period = float(self.params['step_period'])
        self.immediate = period <= 0.0
        # As fast as possible, moves are driven by move_result; with a step_period a timer
        # paces them. A one-shot timer, armed per send, re-sends a move left unanswered.
        self.retry = RetryTimer()
        self.resend_timer = self.create_timer(self.retry.timeout, self.on_resend_timer)
        self.resend_timer.cancel()
        if not self.immediate:
            self.create_timer(max(period, 0.01), self.tick)

    def on_target(self, msg):
        try:
            # p* may be all zeros: the lattice's origin, the centre cell of an odd-sized maze
            p_star = ros_io.msg_to_float(msg, self.config.d, name='grid_target p*', allow_zero=True)
        except ValueError as err:
            ros_io.input_guard(self).note('grid_target', err)
            return
        seq = ros_io.msg_seq(msg)
        if self.target is not None and self.target[0] == seq:
            return
        if ros_io.lattice_cell(self.grid.P, p_star) is None:
            # the executive sends a cell's own state p*: anything else names no cell
            ros_io.input_guard(self).note('grid_target', f'seq {seq}: p* is no cell\'s state')
            return
        self.target = (seq, p_star.astype(float))
        if self.pending is None:
            self.start_leg()
        # else the executive saw the last move's answer before we did (it often does, as
        # it asks C_O a leg ahead): the leg starts where that move lands (on_result).
        # Starting it at the cell before would make the path tracker avoid that cell.
        self.maybe_step()

    def start_leg(self):
        """The leg to the latest grid_target starts at the robot's cell."""
        if self.target is not None and self.cell is not None and self.leg != self.target[0]:
            self.leg = self.target[0]
            self.cp.start_leg(self.cell, self.target[1])

    def on_pose(self, msg):
        if self.pose_sub is None:
            return      # queued before the answered move that dropped it: an older cell
        cell = ros_io.msg_to_pose(msg)
        if not self.on_grid(cell):
            ros_io.input_guard(self).note('pose', f'cell {cell} is outside the grid')
            return
        if self.pending is None and cell != self.cell:
            self.cell = cell
            self.cp.moved(cell)                   # (re)synchronise path integration
            self.maybe_step()

    def on_layout(self, msg):
        try:
            layout = ros_io.msg_to_json(msg, 'layout')
            maze = ros_io.layout_world(layout, (self.grid.rows, self.grid.cols))[0]
            blocked = ros_io.layout_blocked(layout, maze)
            heading = layout.get('heading')
            if heading is not None and heading not in (0, 1, 2, 3):
                raise ros_io.MessageError(f'layout heading must be 0-3, got {heading!r:.40}')
        except ValueError as err:
            ros_io.input_guard(self).note('layout', err)
            return
        seq = layout['seq']
        if seq != self.layout_seq:
            if self.layout_seq is not None and seq < self.layout_seq:
                self.need_layout = 0               # a world started afresh: its own count
            self.layout_seq = seq
            if self.heading is None:               # then every move_result carries it
                self.heading = heading
            self.read_maze(layout, maze, blocked)
            if self.touch_sub is None:
                self.touch_sub = ros_io.make_droppable_subscription(self, 'touch', self.on_touch)
            self.maybe_step()                      # the layout may be the last thing we waited on

    def read_maze(self, layout, maze, blocked):
        """The layout's maze: planned_path imagines on it, and in a heading world the
        lookahead (with the cells the sensors read as closed, ``blocked``)."""
        want_plan = self.plan_pub is not None and not self.explore
        if not (want_plan or (self.heading is not None and self.tracker)):
            return
        if want_plan:
            self.world = maze
            self.planned_for = None                # a world edit: plan the leg again
        if self.heading is not None and self.tracker:
            if self.imagined is None:              # C_P as the in-process Minigrid episode
                self.cp = GridPlannerModule(self.grid, 'pockets', lookahead=True,
                                            budget=self.budget)
            self.imagined = TurningWorld(maze, blocked)
            self.imagined.moving = bool(layout.get('moving'))

    def on_touch(self, msg):
        if self.touch_sub is None:
            return      # queued before the answered move that dropped it: an older reading
        try:
            self.touch = ros_io.msg_to_touch(msg)
        except ValueError as err:
            ros_io.input_guard(self).note('touch', err)
            return
        self.maybe_step()

    def on_result(self, msg):
        try:
            result = ros_io.msg_to_move_result(msg)
        except ValueError as err:
            ros_io.input_guard(self).note('move_result', err)
            return
        if self.pending is None or result['seq'] != self.pending[0] or \
                result.get('session', self.session) != self.session:
            return
        if not self.on_grid((result['row'], result['col'])):
            ros_io.input_guard(self).note('move_result', f'cell ({result["row"]}, '
                                          f'{result["col"]}) is outside the grid')
            return
        _seq, _move, predicted = self.pending
        self.pending = None
        self.resend_timer.cancel()
        self.retry.answered(self._now())
        if self.pose_sub is not None:
            # From the first answered move on, move_result is where the robot is: a pose
            # (one per move, no seq) could only arrive late and set the cell one move back,
            # and each one wakes this process on the step path for nothing.
            self.destroy_subscription(self.pose_sub)
            self.pose_sub = None
        if self.touch_sub is not None:           # move_result carries the touch sensors too
            self.destroy_subscription(self.touch_sub)
            self.touch_sub = None
        self.cell = (int(result['row']), int(result['col']))
        self.touch = np.asarray(result['touch'], dtype=np.int8)
        # an answer that follows a world edit (a drop, a door opened) waits for its
        # layout: the lookahead imagines the route on the layout's maze and blocked cells
        self.need_layout = result.get('layout_seq', 0)
        self.heading = result.get('heading', self.heading)
        self.cp.moved(self.cell, predicted if result['accepted'] else None)
        self.start_leg()
        if (result.get('seen') is not None or result.get('failed')) and \
                self.target is not None and result.get('target_seq') == self.target[0]:
            # maze_sim acted at the arrival next to the target (or the run failed): the
            # leg is done where the robot stands; wait for the next grid_target
            self.done_target = self.target[0]
            self.cp.moved(self.cell)
        if self.immediate:
            self.maybe_step()

    def tick(self):
        if self.pending is None:
            self.maybe_step(from_timer=True)

    def on_resend_timer(self):
        self.resend_timer.cancel()
        if self.pending is not None:
            seq, move, _pred = self.pending
            self.retry.resent()
            self._send(seq, move, first=False)

    def maybe_step(self, from_timer: bool = False):
        if not (from_timer or self.immediate):
            return
        if self.pending is not None or self.target is None or self.touch is None \
                or self.cell is None or self.layout_seq is None \
                or self.layout_seq < self.need_layout:
            return                             # (the layout says whether moves cost turns)
        target_seq, p_star = self.target
        if target_seq == self.done_target:
            return
        self.start_leg()
        if self.cp.arrived():
            return
        step = self.choose()
        if step is None:
            if self.heading is not None:
                # a Minigrid world: a null move -- maze_sim acts at an arrival next to the
                # target, waits a step for objects that move, or fails the run boxed in
                self.seq = ros_io.next_seq(self.seq)
                self.pending = (self.seq, None, None)
                self._send(self.seq, None, first=True)
                return
            self.get_logger().warning(f'boxed in at {self.cell}: no open move')
            return
        if self.plan_pub is not None and self.planned_for != target_seq:
            self.publish_plan(target_seq, p_star)
        self.seq = ros_io.next_seq(self.seq)
        self.pending = (self.seq, step.move, step.next_state)
        self._send(self.seq, step.move, first=True)
        if self.state_pub.get_subscription_count():   # d floats per move: only when watched
            self.state_pub.publish(ros_io.float_to_msg(step.next_state, self.config.d,
                                                       seq=target_seq, name='grid_state',
                                                       allow_zero=True))

    def choose(self):
        """C_P's move from the module, over what this node knows of the world: the touch
        sensors as read, and (a heading world) the layout's maze to imagine routes in."""
        world = self.imagined
        if world is None:
            world = self.sensed
            world.turning, world.reading = self.heading is not None, self.touch
        else:
            world.sensed = (self.cell, self.touch)
        return self.cp.choose(self.cell, world, self.heading)

    def publish_plan(self, target_seq, p_star):
        """planned_path: the leg from here to p*, imagined with the layout's touch sensors
        (only while someone watches: WatchedPublisher)."""
        self.planned_for = target_seq
        if self.world is None:
            return
        world, cell, heading = self.world, self.cell, self.heading

        def build():
            cells = self.grid.imagine(p_star, cell, world.touch, tracker=self.tracker,
                                      heading=heading)
            return ros_io.path_to_msg(cells, world.rows, self.get_clock().now().to_msg(),
                                      self.resolution)
        self.plan_pub.offer(build)

    def _send(self, seq, move, first: bool):
        msg = ros_io.json_to_msg({'move': None if move is None else MOVES[move], 'seq': seq,
                                  'target_seq': self.target[0],
                                  'session': self.session}, 'move')
        now = self._now()
        if first:
            self.retry.sent(now)
        self.move_pub.publish(msg)
        self.resend_timer.timer_period_ns = int(self.retry.timeout * 1e9)
        self.resend_timer.reset()

    def destroy_node(self):
        r = self.retry
        self.get_logger().info(
            f'{self.seq} moves sent, {r.total_resends} re-sent; round trip '
            + ('not measured' if r.srtt is None else
               f'{r.srtt * 1e3:.2f} ms ± {r.rttvar * 1e3:.2f} ms, re-send after {r.base * 1e3:.1f} ms'))
        return super().destroy_node()

    def on_grid(self, cell) -> bool:
        r, c = cell
        return all(isinstance(v, int) and not isinstance(v, bool) for v in (r, c)) and \
            0 <= r < self.grid.rows and 0 <= c < self.grid.cols

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9


def main(args=None):
    return spin(GridPlanner, args)


if __name__ == '__main__':
    raise SystemExit(main())
