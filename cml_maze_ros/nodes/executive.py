"""executive: the policy/map executive of Algorithm A.2.

Holds the policy hypervector and unpermutes it once per completed goal, builds the map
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

import time

import numpy as np
from rclpy.node import Node

from .. import ros_io
from ..core.cml import PlanningError
from ..core.explore import check_knowledge
from ..core.grid import shared_grid
from ..core.hierarchy import (PolicyEncoder, build_executive, build_map, build_symbols,
                              parse_policy_names)
from ..core.world import object_long_name
from .common import LISTENER_GRACE, StateFile, agent_config, declare_parameters, spin
from .explore_executive import ExploreExecutive


SAVED_FIELDS = ('goal', 'current', 'subgoal', 'goals_reached', 'object_path', 'state',
                'reason', 'leg_moves')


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
        self.ex = None
        self.cell = None
        self.moves = 0
        self.status_seq = 0
        self.query_seq = 0          # outstanding object_query seq (0: none)
        self.prefetch = None        # the query of the next arrival, asked a leg ahead
        self._deferred = None       # 'subgoal' statuses held back while observe() reports
        self.last_query_seq = 0     # every query gets a new seq, so a late answer to a
                                    # dropped one can never pass for the answer to another
        self.target_seq = 0
        self.sent_target = None
        self.policy_rev = 0
        self.closed_doors = set()
        self.store = StateFile(self.params['state_dir'], 'executive')

        self.status_pub = ros_io.make_publisher(self, 'status')
        self.policy_pub = ros_io.make_publisher(self, 'accepted_policy')
        self.map_pub = ros_io.make_publisher(self, 'map')
        self.query_pub = ros_io.make_publisher(self, 'object_query')
        self.target_pub = ros_io.make_publisher(self, 'grid_target')
        # a Minigrid world: each leg goes to maze_sim too, which acts at its arrival
        self.leg_pub = (ros_io.make_publisher(self, 'leg')
                        if str(self.params.get('world', '') or '').strip() else None)
        self.markers_pub = None
        if self.params['standard_topics']:
            self.markers_pub = ros_io.make_watched_publisher(self, 'markers')
        self.world = None              # (maze, C_O's graph) of the latest layout
        self.markers_key = None        # what the published markers show
        ros_io.make_subscription(self, 'layout', self.on_layout)
        self.pose_sub = ros_io.make_subscription(self, 'pose', self.on_pose)
        ros_io.make_subscription(self, 'move_result', self.on_move_result)
        ros_io.make_subscription(self, 'subgoal', self.on_subgoal)
        ros_io.make_subscription(self, 'planner_error', self.on_planner_error)
        ros_io.make_subscription(self, 'policy', self.on_policy)
        ros_io.make_subscription(self, 'policy_names', self.on_policy_names)
        ros_io.make_subscription(self, 'close_door', self.on_close_door)
        ros_io.make_subscription(self, 'open_door', self.on_door_edit)
        ros_io.make_subscription(self, 'move_object', self.on_move_object)
        self.status('started', message='executive up, waiting for the layout')

    def before_shutdown(self):
        if self.explorer is not None:
            self.explorer.close()

    # --- status -----------------------------------------------------------------------
    def status(self, state, **extra):
        self.status_seq += 1
        ex = self.ex
        if ex is not None:
            extra.setdefault('goal', None if ex.goal is None else ex.names[ex.goal])
            extra.setdefault('subgoal', None if ex.subgoal is None else ex.names[ex.subgoal])
            extra.setdefault('goals_completed', list(ex.goals_reached))
            extra.setdefault('run', ex.state)
        if self.cell is not None:
            extra.setdefault('row', self.cell[0])
            extra.setdefault('col', self.cell[1])
        extra.setdefault('moves', self.moves)
        self.status_pub.publish(ros_io.status_to_msg(state, self.status_seq, **extra))
        if state != 'started':
            self.save()
        self.publish_markers()

    def publish_markers(self):
        """markers: every node of C_O labelled, goal and subgoal highlighted, closed doors
        marked; only when one of those changed."""
        if self.markers_pub is None or self.world is None:
            return
        ex, (maze, graph) = self.ex, self.world
        goal = None if ex is None or ex.goal is None else ex.names[ex.goal]
        subgoal = None if ex is None or ex.subgoal is None else ex.names[ex.subgoal]
        key = (id(self.world), goal, subgoal)
        if key == self.markers_key:
            return
        self.markers_key = key
        self.markers_pub.offer(lambda: ros_io.markers_to_msg(
            maze.objects, maze.rows, self.get_clock().now().to_msg(),
            landmarks=graph.landmark_cells(), doors=maze.doors, closed_doors=maze.closed_doors,
            goal=goal, subgoal=subgoal, resolution=float(self.params['resolution'])))

    def reject(self, what, err):
        self.get_logger().warning(f'rejected {what}: {err}')
        self.status('input_rejected', input=what, error=str(err))

    # --- persistence ------------------------------------------------------------------
    def save(self):
        if self.ex is None:
            return
        ex = self.ex
        state = {k: getattr(ex, k) for k in SAVED_FIELDS}
        state.update(policy=None if ex.policy is None else ex.policy.astype(int).tolist(),
                     target_cell=ex.target_cell, leg_cells=sorted(ex.leg_cells),
                     names=ex.names, status_seq=self.status_seq, target_seq=self.target_seq,
                     query_seq=self.query_seq, last_query_seq=self.last_query_seq,
                     policy_rev=self.policy_rev, moves=self.moves)
        self.store.save(state)

    def restore(self) -> bool:
        saved = self.store.load()
        if not saved or saved.get('names') != self.ex.names:
            return False
        ex = self.ex
        for k in SAVED_FIELDS:
            setattr(ex, k, saved[k])
        ex.policy = None if saved['policy'] is None else np.array(saved['policy'], np.int8)
        ex.target_cell = None if saved['target_cell'] is None else tuple(saved['target_cell'])
        ex.leg_cells = {tuple(c) for c in saved['leg_cells']}
        self.status_seq = saved['status_seq']
        self.moves = int(saved.get('moves', self.moves))
        self.policy_rev = saved['policy_rev']
        # No query is outstanding for this process; the next one is numbered past every
        # seq the old process may have used, so a late answer to an old query is dropped.
        self.target_seq = ros_io.next_seq(max(saved['target_seq'], saved['query_seq'],
                                              saved.get('last_query_seq', 0)) + 1000)
        self.query_seq = 0
        return True

    # --- world ------------------------------------------------------------------------
    def on_layout(self, msg):
        try:
            layout = ros_io.msg_to_json(msg, 'layout')
            maze, graph = ros_io.layout_world(layout)
        except ValueError as err:
            self.get_logger().error(f'bad layout: {err}')
            return
        self.closed_doors = set(layout['closed_doors'])
        self.world = (maze, graph)
        if self.ex is None:
            self.goal_names = maze.object_names
            self.install_graph(graph)
            self.ex = build_executive(self.names, self.symbols, self.map, maze, self.config,
                                      n_goals=len(self.goal_names))
            self.encoder = PolicyEncoder(self.goal_names, self.symbols[:len(self.goal_names)],
                                         self.config)
            self.moves = int(layout.get('moves', 0))
            resumed = self.restore()
            self.publish_map()
            if resumed:
                self.status('resumed', message='continuing the saved run')
                if self.ex.target_cell is not None:
                    self.send_target(force=True)
            elif 'robot' in layout and self.cell is None:
                # A fresh run: the layout's robot is the start cell. A resumed run waits for
                # the latched pose instead: the layout is only republished on world edits,
                # so its robot may be many moves old.
                self.cell = tuple(layout['robot'])
            if self.cell is not None:
                self.observe(moved=False)
                if not resumed and self.params['policy']:
                    self.start_initial_policy()
            self.publish_markers()
            return
        # A new layout: a world edit, or maze_sim (re)started. Watch the latched pose until
        # move_results arrive again, in case moves were made that we did not see.
        self.moves = max(self.moves, int(layout.get('moves', 0)))
        self._watch_pose(True)
        self.prefetch = None                      # the object graph may have changed
        self.world_changed(maze, graph)
        self.publish_markers()
        self.drive()

    def install_graph(self, graph):
        """Symbols and map for the nodes of C_O's graph (objects first, then landmarks)."""
        self.names = graph.names
        self.symbols = build_symbols(self.names, self.config)
        self.map = build_map(self.names, self.symbols, self.grid, graph.cells, self.config)

    def world_changed(self, maze, graph):
        """Report moved objects; with the same nodes update the moved map entries only,
        with new nodes (landmarks re-derived) take the new map and carry the run over."""
        moved = [n for n in self.goal_names if self.map.positions[n] != tuple(maze.objects[n])]
        for name in moved:
            self.status('world_changed', message=f'{object_long_name(name)} moved to '
                        f'{maze.objects[name]}')
        if graph.names != self.names:
            self.install_graph(graph)
            self.ex.retarget(self.names, self.symbols, self.map)
            self.status('graph_changed', message=f'object graph re-derived: {len(graph.names)} '
                        f'nodes, {len(graph.landmarks)} landmarks')
            self.publish_map()
            return
        changed = [n for n in self.names if self.map.positions[n] != tuple(graph.cells[n])]
        for name in changed:                      # an object moved: update its map entry only
            self.map.set_position(name, graph.cells[name])
            if self.ex.subgoal is not None and self.names[self.ex.subgoal] == name:
                self.ex.refresh_subgoal()
        if changed:
            self.publish_map()

    def start_initial_policy(self):
        """Accept the ``policy`` parameter once ``wait_for_listeners`` subscribers watch
        status (the launcher's view, ``cml-maze echo``, a recorder), or after
        ``wait_for_listener`` seconds: DDS discovery takes a few seconds here, and a fast
        run would otherwise be over before the view sees it."""
        deadline = time.monotonic() + float(self.params.get('wait_for_listener', 0.0))
        wanted = max(1, int(self.params.get('wait_for_listeners', 1)))
        seen = []

        def start():
            now = time.monotonic()
            if self.status_pub.get_subscription_count() >= wanted and not seen:
                seen.append(now)
            # Our writer matching the listener's reader is half of it: the reader matches
            # our writer on its own schedule (0.1 s and more apart here) and drops what
            # comes before, so a fast run could be past status's history by then.
            if now < deadline and not (seen and now - seen[0] >= LISTENER_GRACE):
                return
            timer.cancel()
            if self.ex.policy is None and self.ex.state == 'idle':   # no user policy came first
                try:
                    hv = self.encoder(self.params['policy'])
                except ValueError as err:          # SymbolError: an unknown object name
                    self.reject('policy parameter', err)
                    return
                self.accept_policy(hv, 'policy parameter')
                self.drive()
        timer = self.create_timer(0.05, start)

    def publish_map(self):
        # (k, d): one row per map bundle (one unless the objects exceed map_capacity)
        self.map_pub.publish(ros_io.map_to_msg(self.map.vectors, self.config.d,
                                               seq=ros_io.next_seq(self.policy_rev)))

    def on_pose(self, msg):
        """The latched pose: the start cell, or where the robot is after a maze_sim respawn.

        Moves are observed on move_result; this subscription only lives until the next
        move_result arrives (one wake-up per move here would cost the graph more than the
        whole callback), and is made again for every new layout."""
        cell = ros_io.msg_to_pose(msg)
        if self.cell is None:
            self.cell = cell
            if self.ex is not None:
                self.observe(moved=False)
        elif self.ex is not None and cell != self.cell:
            # Moves this node did not see: a respawned maze_sim answered grid_planner before
            # its move_result reached us. Catch up, or the run would stall at the subgoal.
            self.cell = cell
            self.observe(moved=True)

    def _watch_pose(self, on: bool):
        if on and self.pose_sub is None:
            self.pose_sub = ros_io.make_subscription(self, 'pose', self.on_pose)
        elif not on and self.pose_sub is not None:
            self.destroy_subscription(self.pose_sub)
            self.pose_sub = None

    def observe(self, moved: bool):
        """Observe p_t = self.cell (map query, arrival, next goal; Alg. A.2), then drive the
        planners before the status lines go out: the robot waits on the next object_query
        or grid_target, nobody waits on status. ``moved`` is False for a cell reached
        without a move of ours (the start, or resumed after a respawn: the robot may have
        reached the subgoal while this node was down)."""
        self._report(self.ex.observe(self.cell, moved=moved))

    def _report(self, events):
        """Drive the planners, then tell ``events`` (and the subgoals taken meanwhile)."""
        outer, self._deferred = self._deferred, []   # a subgoal taken from the prefetch
        try:                                          # is told after these
            self.drive()
            for event in events:
                self.report(event)
        finally:
            deferred, self._deferred = self._deferred, outer
        for extra in deferred:
            self.status('subgoal', **extra)

    def on_move_result(self, msg):
        try:
            result = ros_io.msg_to_move_result(msg)
        except ValueError:
            return
        cell = (int(result['row']), int(result['col']))
        moved = int(result.get('moves', self.moves)) > self.moves
        self.moves = int(result.get('moves', self.moves))
        if self.ex is not None:
            self._watch_pose(False)                # move_result reaches us: pose not needed
        if self.ex is None:
            return
        if result.get('failed') and self.ex.state == 'running':
            self.cell = cell                       # an action that did not do what it should
            self.ex.fail(str(result.get('error')))
            self.status('failed', error=self.ex.reason)
            return
        if result.get('seen') is not None:
            self.arrival(cell, tuple(result['seen']), moved)
        elif cell != self.cell:
            self.cell = cell
            self.observe(moved=True)
        self.world_verdict(result.get('minigrid'))

    def world_verdict(self, summary):
        """A Minigrid world that ended the episode before the policy did (the mission met
        on the way, a time limit): complete or fail with its verdict."""
        if not summary or not (summary.get('terminated') or summary.get('truncated')):
            return
        if self.ex.state == 'running':
            self._report(self.ex.world_ended(bool(summary.get('success')),
                                             str(summary.get('why') or '')))

    def arrival(self, cell, seen, moved: bool):
        """maze_sim acted at the arrival (a Minigrid world): the robot stands at ``cell``
        (reached by a move of the leg when ``moved``), the map is queried at ``seen``, the
        subgoal's cell, and then where the robot is (Episode's arrival)."""
        events = self.ex.arrival(cell, seen, moved)
        self.cell = cell
        self.sent_target = None                    # the next leg is sent even to the same cell
        self._report(events)

    def report(self, event):
        kind = event.kind
        if kind == 'failed':
            self.status('failed', error=event.detail.get('reason', self.ex.reason))
        elif kind == 'complete':
            self.status('complete', message='policy complete' if event.detail.get('by') != 'world'
                        else 'the world ended the episode with the task done')
        elif kind == 'goal_reached':
            # 'goal' names the goal just reached; the one now pursued is 'next_goal'.
            ex = self.ex
            self.status(kind, **event.detail,
                        next_goal=None if ex.goal is None else ex.names[ex.goal])
        else:
            self.status(kind, **event.detail)

    # --- the planning loop ------------------------------------------------------------
    def drive(self):
        """Ask C_O for a subgoal when one is needed, and keep C_P's target current."""
        ex = self.ex
        if ex is None or self.cell is None or ex.state != 'running':
            return
        if ex.needs_subgoal:
            if self.query_seq:
                return                             # a query is already out
            try:
                target, current = ex.subgoal_request()
            except PlanningError as err:
                ex.fail(str(err))
                self.status('failed', error=str(err))
                return
            prefetch, self.prefetch = self.prefetch, None
            if prefetch is not None and prefetch['key'] == _query_key(target, current):
                if prefetch['answer'] is None:
                    self.query_seq = prefetch['seq']   # asked already: wait for that answer
                else:
                    self.take_subgoal(prefetch['answer'])
                return
            self.query_seq = self.send_query(target, current)
            return
        self.send_target()

    def send_query(self, target, current) -> int:
        seq = self.last_query_seq = ros_io.next_seq(max(self.last_query_seq, self.query_seq,
                                                        self.target_seq))
        self.query_pub.publish(ros_io.object_query_to_msg(target, current, self.config.d, seq=seq))
        return seq

    def prefetch_next(self):
        """Ask C_O now for the subgoal after the one just accepted (Executive.next_request),
        so that the arrival there needs no object_planner round trip: an arrival used to
        cost two more DDS round trips than a move (docs/benchmarks.md, section 3). Any
        policy, door or layout change drops it, and the arrival then asks afresh."""
        request = self.ex.next_request()
        if request is None:
            return
        self.prefetch = {'key': _query_key(*request), 'answer': None, 'seq': 0}
        self.prefetch['seq'] = self.send_query(*request)

    def send_target(self, force=False):
        ex = self.ex
        if ex.target_cell is None or (ex.target_cell == self.sent_target and not force):
            return
        self.sent_target = ex.target_cell
        self.target_seq = ros_io.next_seq(self.target_seq)
        if self.leg_pub is not None:               # before its grid_target: maze_sim waits on it
            self.leg_pub.publish(ros_io.leg_to_msg(
                self.target_seq, ex.names[ex.subgoal] if ex.subgoal is not None else None,
                ex.names[ex.goal] if ex.goal is not None else None, ex.goals_reached,
                ex.target_cell))
        self.target_pub.publish(ros_io.float_to_msg(self.grid.state(ex.target_cell),
                                                    self.config.d, seq=self.target_seq,
                                                    name='grid_target', allow_zero=True))

    def on_subgoal(self, msg):
        if self.ex is None:
            return
        seq = ros_io.msg_seq(msg)
        if self.prefetch is not None and seq == self.prefetch['seq'] and seq != self.query_seq:
            self.prefetch['answer'] = msg          # kept for the arrival it was asked for
            return
        if seq != self.query_seq:
            return                                 # stale or duplicate answer
        self.query_seq = 0
        self.take_subgoal(msg)

    def take_subgoal(self, msg):
        """C_O's answer ô_{t+1} (a subgoal message) becomes the grid target."""
        try:
            hv = ros_io.int8_msg_to_hv(msg, self.config.d, name='subgoal')
            self.ex.accept_subgoal(hv)
        except (ValueError, PlanningError) as err:
            self.ex.fail(f'bad subgoal: {err}')
            self.status('failed', error=self.ex.reason)
            return
        if self.ex.state == 'failed':
            self.status('failed', error=self.ex.reason)
            return
        self.drive()                               # grid_target first: the robot waits on it
        self.prefetch_next()
        extra = {'target_row': self.ex.target_cell[0], 'target_col': self.ex.target_cell[1]}
        if self._deferred is not None:             # inside observe(): after its events
            self._deferred.append(extra)
        else:
            self.status('subgoal', **extra)
        if self.leg_pub is not None and self.cell is not None and \
                tuple(self.ex.target_cell) == tuple(self.cell):
            # a Minigrid world: after an arrival next to an object the robot may stand on
            # the next subgoal already (Episode observes it at once)
            self._report(self.ex.observe(self.cell))

    def on_planner_error(self, msg):
        try:
            answer = ros_io.msg_to_json(msg)
        except ValueError:
            return
        if self.prefetch is not None and answer.get('seq') == self.prefetch['seq']:
            self.prefetch = None                   # the arrival asks again and reports it
        if self.ex is None or answer.get('seq') != self.query_seq:
            return
        self.query_seq = 0
        self.ex.fail(str(answer.get('error')))
        self.status('failed', error=self.ex.reason)

    # --- user input -------------------------------------------------------------------
    def accept_policy(self, hv, source):
        ex = self.ex
        before = (ex.subgoal, ex.target_cell)
        ex.set_policy(hv)                           # validates; raises on a bad policy
        self.prefetch = None
        self.policy_rev = ros_io.next_seq(self.policy_rev)
        self.policy_pub.publish(ros_io.hv_to_int8_msg(hv, self.config.d, seq=self.policy_rev,
                                                      name='policy'))
        if (ex.subgoal, ex.target_cell) != before:
            self.query_seq = 0                      # abandon an answer still on its way
        self.status('policy_accepted', source=source,
                    goals=None if ex.goal is None else ex.names[ex.goal])
        if ex.state == 'complete':
            self.status('complete', message='policy complete')
        self.drive()
        if ex.state == 'running' and ex.subgoal is not None and not self.query_seq:
            self.prefetch_next()                    # heading on: ask for the next leg again

    def on_policy(self, msg):
        if self.ex is None:
            return self.reject('policy', 'no maze layout yet')
        try:
            hv = ros_io.int8_msg_to_hv(msg, self.config.d, name='policy', label=None)
            self.accept_policy(hv, 'policy')
        except ValueError as err:
            self.reject('policy', err)

    def on_policy_names(self, msg):
        if self.ex is None:
            return self.reject('policy_names', 'no maze layout yet')
        try:
            self.accept_policy(self.encoder(ros_io.msg_to_text(msg)), f'policy_names {msg.data!r}')
        except ValueError as err:
            self.reject('policy_names', err)

    def on_close_door(self, msg):
        self.on_door_edit(msg, closing=True)

    def on_door_edit(self, msg, closing: bool = False):
        if self.ex is None:
            return
        try:
            names = parse_policy_names(ros_io.msg_to_text(msg), self.goal_names)
            if len(names) != 1:
                raise ValueError(f'name exactly one door, got {msg.data!r}')
            if closing and self.cell is not None and \
                    tuple(self.map.positions[names[0]]) == tuple(self.cell):
                raise ValueError(f'cannot close {object_long_name(names[0])}: the robot '
                                 'stands in it')
        except ValueError as err:
            return self.reject('door', err)
        ex = self.ex
        self.prefetch = None                      # asked of the graph before this edit
        self.status('world_changed', message=f'door edit: {object_long_name(names[0])}')
        if ex.state == 'running' and ex.subgoal is not None and ex.names[ex.subgoal] == names[0]:
            # Heading for a door that just closed: replan from the last object reached.
            ex.drop_subgoal()
            self.query_seq = 0
            self.status('replanning', message=f'{object_long_name(names[0])} closed')
            self.create_timer(0.05, self._drive_once)

    def _drive_once(self):
        # one-shot: give object_planner a moment to apply the same door edit first
        for timer in list(self.timers):
            if timer.callback == self._drive_once:
                timer.cancel()
                self.destroy_timer(timer)
        self.drive()

    def on_move_object(self, msg):
        if self.ex is None:
            return
        try:
            name, row, col = ros_io.parse_move_object(ros_io.msg_to_text(msg))
            parse_policy_names(name, self.goal_names)
        except ValueError as err:
            self.reject('move_object', err)


def _query_key(target, current) -> tuple:
    return (np.asarray(target).tobytes(), np.asarray(current).tobytes())


def main(args=None):
    return spin(ExecutiveNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
