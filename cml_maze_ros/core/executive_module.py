"""The executive as the node graph wires it: messages in, messages out.

``ExecutiveModule`` holds the core Executive (policy, map, goal sequencing) for the
executive node and every decision the node's topics ask of it: the layout's map and
graph, world edits, policies, C_O's answers, the robot's moves and the world's verdicts.
Each input is a method taking what the topic carries (plain values and arrays, as ros_io
decodes them); what the executive publishes in answer is queued as ``(topic, payload)``
and taken by :meth:`take`. The node converts messages, forwards them here and publishes
what comes out; it decides nothing.

Bus-specific, and so here rather than in the Executive: every request is numbered (a late
answer to a dropped request can never pass for another's), and C_O is asked one leg ahead
(``prefetch``), so an arrival waits on no object_planner round trip.
"""
from __future__ import annotations

import numpy as np

from .cml import PlanningError
from .hierarchy import PolicyEncoder, build_executive, build_map, build_symbols, parse_policy_names
from .world import object_long_name

SEQ_MAX = 2 ** 32 - 1   # a message's seq travels as a uint32
SAVED_FIELDS = ('goal', 'current', 'subgoal', 'goals_reached', 'object_path', 'state',
                'reason', 'leg_moves')


def next_seq(seq: int) -> int:
    """The request counter after ``seq``: 1, 2, ..., 2**32-1, 1, ... (0 = no request)."""
    return 1 if seq >= SEQ_MAX else int(seq) + 1


def query_key(target, current) -> tuple:
    return (np.asarray(target).tobytes(), np.asarray(current).tobytes())


class ExecutiveModule:
    """The executive node's decisions (see the module docstring). ``legs``: a world that
    acts at arrivals (Minigrid) also gets each leg on ``leg``; ``markers``: C_O's nodes,
    goal and subgoal are drawn on ``markers``.

    Outputs: ('status', state, extra), ('accepted_policy', hv, seq), ('map', vectors, seq),
    ('object_query', target, current, seq), ('grid_target', p*, seq), ('leg', dict),
    ('markers', dict), ('save', state dict), ('warning', text), ('watch_pose', bool),
    ('drive_soon',): call :meth:`drive` again in a moment (a door edit reaches
    object_planner too), ('dropped', topic, why): an input dropped as malformed or forged
    (counted in ``dropped``, reported on every status; the node rate-limits the warning).

    Inputs that do not fit (a subgoal of the wrong shape or matching no node, an answer
    to a query not asked, a move_result with a cell off the maze or out of reach of the
    moves it counts, a stale move count) are dropped and counted, never acted on: only
    the answer the module waits for moves a run on. :meth:`tick` is the progress
    watchdog: a running policy with no move and no event for ``timeout`` seconds is
    re-planned from the robot's cell, and failed with the reason when that does not
    help either."""

    def __init__(self, config, grid, legs: bool = False, markers: bool = False):
        self.config, self.grid = config, grid
        self.legs, self.markers = legs, markers
        self.out: list = []
        self.ex = None
        self.cell = None
        self.moves = 0
        self.status_seq = 0
        self.query_seq = 0          # outstanding object_query seq (0: none)
        self.prefetch = None        # the query of the next arrival, asked a leg ahead
        self._deferred = None       # 'subgoal' statuses held back while observe() reports
        self.last_query_seq = 0     # every query gets a new seq
        self.target_seq = 0
        self.sent_target = None
        self.policy_rev = 0
        self.world = None           # (maze, C_O's graph) of the latest layout
        self.markers_key = None     # what the published markers show
        self.saved = None           # a saved run to resume once the layout is in
        self.dropped: dict = {}     # topic -> inputs dropped as malformed or forged
        self.progress = 0           # counts what moves a run on (events, subgoals, moves)
        self._watch = None          # (progress mark, since, re-plans made) while running
        self.last_result = None     # (moves, cell) of the last move_result taken
        self.layout_seq = None      # the seq of the latest layout
        self.held_result = None     # a move_result that follows a layout not in yet

    def take(self) -> list:
        out, self.out = self.out, []
        return out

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
        if self.dropped:
            extra.setdefault('dropped', dict(self.dropped))
        self.out.append(('status', state, self.status_seq, extra))
        if state != 'started' and self.ex is not None:
            self.out.append(('save', self.state()))
        self.publish_markers()

    def publish_markers(self):
        """markers: every node of C_O labelled, goal and subgoal highlighted, closed doors
        marked; only when one of those changed."""
        if not self.markers or self.world is None:
            return
        ex, (maze, graph) = self.ex, self.world
        goal = None if ex is None or ex.goal is None else ex.names[ex.goal]
        subgoal = None if ex is None or ex.subgoal is None else ex.names[ex.subgoal]
        key = (id(self.world), goal, subgoal)
        if key == self.markers_key:
            return
        self.markers_key = key
        self.out.append(('markers', {
            'objects': maze.objects, 'rows': maze.rows, 'landmarks': graph.landmark_cells(),
            'doors': maze.doors, 'closed_doors': maze.closed_doors, 'goal': goal,
            'subgoal': subgoal}))

    def reject(self, what, err):
        self.out.append(('warning', f'rejected {what}: {err}'))
        self.status('input_rejected', input=what, error=str(err))

    def count_drop(self, topic: str):
        """Count an input the node dropped before it reached the module."""
        self.dropped[topic] = self.dropped.get(topic, 0) + 1

    def drop(self, topic: str, why):
        """An internal message that does not fit (malformed, forged, stale): counted and
        dropped; the run goes on as if it had never come."""
        self.dropped[topic] = self.dropped.get(topic, 0) + 1
        self.out.append(('dropped', topic, str(why)))

    # --- persistence ------------------------------------------------------------------
    def state(self) -> dict:
        ex = self.ex
        state = {k: getattr(ex, k) for k in SAVED_FIELDS}
        state.update(policy=None if ex.policy is None else ex.policy.astype(int).tolist(),
                     target_cell=ex.target_cell, leg_cells=sorted(ex.leg_cells),
                     names=ex.names, status_seq=self.status_seq, target_seq=self.target_seq,
                     query_seq=self.query_seq, last_query_seq=self.last_query_seq,
                     policy_rev=self.policy_rev, moves=self.moves)
        return state

    def restore(self, saved) -> bool:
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
        self.target_seq = next_seq(max(saved['target_seq'], saved['query_seq'],
                                       saved.get('last_query_seq', 0)) + 1000)
        self.query_seq = 0
        return True

    # --- world ------------------------------------------------------------------------
    def layout(self, layout: dict, maze, graph, policy_text: str = '') -> bool:
        """A layout (decoded, with its maze and C_O's graph). The first builds the
        executive (resuming ``self.saved`` when it is this run's); True when a fresh run
        should start ``policy_text`` (the node waits for its listeners first)."""
        self.world = (maze, graph)
        self.layout_seq = layout.get('seq')
        if self.ex is None:
            return self._first_layout(layout, maze, graph, policy_text)
        # A new layout: a world edit, or maze_sim (re)started. Watch the latched pose until
        # move_results arrive again, in case moves were made that we did not see.
        self.moves = max(self.moves, int(layout.get('moves', 0)))
        self.out.append(('watch_pose', True))
        self.prefetch = None                      # the object graph may have changed
        self.world_changed(maze, graph)
        self.publish_markers()
        held, self.held_result = self.held_result, None
        if held is not None:
            self.move_result(held)                # the answer that waited for this layout
        else:
            self.drive()
        return False

    def _first_layout(self, layout, maze, graph, policy_text) -> bool:
        self.goal_names = maze.object_names
        self.install_graph(graph)
        self.ex = build_executive(self.names, self.symbols, self.map, maze, self.config,
                                  n_goals=len(self.goal_names))
        self.encoder = PolicyEncoder(self.goal_names, self.symbols[:len(self.goal_names)],
                                     self.config)
        self.moves = int(layout.get('moves', 0))
        resumed = self.restore(self.saved)
        self.publish_map()
        start = False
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
            start = not resumed and bool(str(policy_text).strip())
        self.publish_markers()
        return start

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

    def initial_policy(self, text: str):
        """The ``policy`` parameter, once the listeners watch: unless a user's came first."""
        if self.ex.policy is not None or self.ex.state != 'idle':
            return
        try:
            hv = self.encoder(text)
        except ValueError as err:          # SymbolError: an unknown object name
            self.reject('policy parameter', err)
            return
        self.accept_policy(hv, 'policy parameter')
        self.drive()

    def publish_map(self):
        # (k, d): one row per map bundle (one unless the objects exceed map_capacity)
        self.out.append(('map', self.map.vectors, next_seq(self.policy_rev)))

    def off_maze(self, cell) -> str | None:
        """Why ``cell`` cannot be where the robot stands (None when it can)."""
        if self.world is None:
            return None
        maze = self.world[0]
        if not maze.in_bounds(*cell):
            return f'cell {tuple(cell)} is outside the {maze.rows}x{maze.cols} maze'
        if maze.walls[cell[0], cell[1]]:
            return f'cell {tuple(cell)} is a wall'
        return None

    def pose(self, cell):
        """The latched pose: the start cell, or where the robot is after a maze_sim respawn."""
        why = self.off_maze(cell)
        if why is not None:
            return self.drop('pose', why)
        if self.cell is None:
            self.cell = cell
            if self.ex is not None:
                self.observe(moved=False)
        elif self.ex is not None and cell != self.cell:
            # Moves this node did not see: a respawned maze_sim answered grid_planner before
            # its move_result reached us. Catch up, or the run would stall at the subgoal.
            self.cell = cell
            self.observe(moved=True)

    def observe(self, moved: bool):
        """Observe p_t = self.cell (map query, arrival, next goal; Alg. A.2), then drive the
        planners before the status lines go out: the robot waits on the next object_query
        or grid_target, nobody waits on status. ``moved`` is False for a cell reached
        without a move of ours (the start, or resumed after a respawn)."""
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

    def move_result(self, result: dict):
        """maze_sim's answer to a move: where the robot is, and what the world did."""
        cell = (int(result['row']), int(result['col']))
        why = self.implausible(result, cell)
        if why is not None:
            return self.drop('move_result', why)
        if self.ex is not None and isinstance(self.layout_seq, int) and \
                result.get('layout_seq', 0) > self.layout_seq:
            # it follows a world edit whose layout is on its way (another topic): what the
            # arrival decides (the prefetched subgoal, C_O's gating) waits for that layout
            self.held_result = result
            return
        self.held_result = None                   # a later answer supersedes a held one
        self.last_result = (int(result.get('moves', self.moves)), cell)
        moved = int(result.get('moves', self.moves)) > self.moves
        self.moves = int(result.get('moves', self.moves))
        if self.ex is None:
            return
        if moved or cell != self.cell:
            self.progress += 1
        self.out.append(('watch_pose', False))   # move_result reaches us: pose not needed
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

    def implausible(self, result: dict, cell) -> str | None:
        """Why ``result`` cannot be maze_sim's answer to a move (None when it can): a cell
        off the maze or on a wall, a move count behind ours, or (a maze world, where each
        move goes one cell at most) a cell farther from the robot than the moves it counts
        could take it."""
        why = self.off_maze(cell)
        if why is not None:
            return why
        moves = result.get('moves', self.moves)
        if isinstance(moves, bool) or not isinstance(moves, int) or moves < 0:
            return f'moves must be a count, got {moves!r}'
        if self.last_result is None or self.legs:
            # a world that acts at arrivals (Minigrid) moves the robot on its own there:
            # through a door it passes, two cells for one move
            return None
        last_moves, last_cell = self.last_result
        if moves < last_moves:
            return f'stale: {moves} moves, {last_moves} seen'
        if moves - last_moves < abs(cell[0] - last_cell[0]) + abs(cell[1] - last_cell[1]):
            return (f'cell {cell} is {moves - last_moves} move(s) on from {last_cell}: '
                    'out of reach')
        return None

    def world_verdict(self, summary):
        """A Minigrid world that ended the episode before the policy did (the mission met
        on the way, a time limit): complete or fail with its verdict."""
        if not summary or not (summary.get('terminated') or summary.get('truncated')):
            return
        if self.ex.state == 'running':
            self._report(self.ex.world_ended(bool(summary.get('success')),
                                             str(summary.get('why') or '')))

    def arrival(self, cell, seen, moved: bool):
        """maze_sim acted at the arrival (a Minigrid world): Executive.arrival, then on."""
        events = self.ex.arrival(cell, seen, moved)
        self.cell = cell
        self.sent_target = None                    # the next leg is sent even to the same cell
        self._report(events)

    def report(self, event):
        kind = event.kind
        self.progress += 1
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
            if prefetch is not None and prefetch['key'] == query_key(target, current):
                if prefetch['answer'] is None:
                    self.query_seq = prefetch['seq']   # asked already: wait for that answer
                else:
                    self.take_subgoal(*prefetch['answer'])
                return
            self.query_seq = self.send_query(target, current)
            return
        self.send_target()

    def send_query(self, target, current) -> int:
        seq = self.last_query_seq = next_seq(max(self.last_query_seq, self.query_seq,
                                                 self.target_seq))
        self.out.append(('object_query', target, current, seq))
        return seq

    def prefetch_next(self):
        """Ask C_O now for the subgoal after the one just accepted (Executive.next_request),
        so that the arrival there needs no object_planner round trip. Any policy, door or
        layout change drops it, and the arrival then asks afresh."""
        request = self.ex.next_request()
        if request is None:
            return
        self.prefetch = {'key': query_key(*request), 'answer': None, 'seq': 0}
        self.prefetch['seq'] = self.send_query(*request)

    def send_target(self, force=False):
        ex = self.ex
        if ex.target_cell is None or (ex.target_cell == self.sent_target and not force):
            return
        self.sent_target = ex.target_cell
        self.target_seq = next_seq(self.target_seq)
        if self.legs:                              # before its grid_target: maze_sim waits on it
            self.out.append(('leg', {
                'seq': self.target_seq,
                'subgoal': ex.names[ex.subgoal] if ex.subgoal is not None else None,
                'goal': ex.names[ex.goal] if ex.goal is not None else None,
                'reached': list(ex.goals_reached), 'cell': ex.target_cell}))
        self.out.append(('grid_target', self.grid.state(ex.target_cell), self.target_seq))

    def subgoal(self, seq: int, hv, error=None):
        """C_O's answer to query ``seq``: ô_{t+1} (``hv``), or why it could not be read."""
        if self.ex is None:
            return
        waited = seq and (seq == self.query_seq or (
            self.prefetch is not None and seq == self.prefetch['seq']))
        if not waited:
            if not 0 < seq <= self.last_query_seq:  # never asked: forged
                self.drop('subgoal', f'seq {seq}: no query of that seq was sent')
            return                                 # a late answer to a dropped query
        why = error if error is not None else self.ex.unknown_subgoal(hv)
        if why is not None:                        # still waiting for the real answer
            return self.drop('subgoal', f'seq {seq}: {why}')
        if seq != self.query_seq:
            self.prefetch['answer'] = (hv, error)  # kept for the arrival it was asked for
            return
        self.query_seq = 0
        self.take_subgoal(hv, error)

    def take_subgoal(self, hv, error=None):
        """C_O's answer ô_{t+1} becomes the grid target."""
        try:
            if error is not None:
                raise ValueError(error)
            self.ex.accept_subgoal(hv)
        except (ValueError, PlanningError) as err:
            self.ex.fail(f'bad subgoal: {err}')
            self.status('failed', error=self.ex.reason)
            return
        self.progress += 1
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
        if self.cell is not None and self.ex.target_cell is not None and \
                tuple(self.ex.target_cell) == tuple(self.cell):
            # the robot stands on the subgoal already (after an arrival next to an object
            # in a Minigrid world; a run started or re-planned there): an arrival, as
            # Episode observes it at once. No move would come to tell it.
            self._report(self.ex.observe(self.cell))

    def planner_error(self, seq, error):
        if isinstance(seq, bool) or not isinstance(seq, int) or not isinstance(error, str):
            return self.drop('planner_error', f'seq {seq!r}, error {error!r}: malformed')
        if not seq or not (seq in (self.query_seq, self.last_query_seq) or (
                self.prefetch is not None and seq == self.prefetch['seq'])):
            if not 0 < seq <= self.last_query_seq:
                self.drop('planner_error', f'seq {seq}: no query of that seq was sent')
            return
        if self.prefetch is not None and seq == self.prefetch['seq']:
            self.prefetch = None                   # the arrival asks again and reports it
        if self.ex is None or seq != self.query_seq:
            return
        self.query_seq = 0
        self.ex.fail(str(error))
        self.status('failed', error=self.ex.reason)

    # --- the progress watchdog ----------------------------------------------------------
    def tick(self, now: float, timeout: float):
        """The progress watchdog, called every so often with the time ``now`` (s): a
        running policy with no move and no event for ``timeout`` seconds is re-planned from
        the robot's cell (a lost query, answer or target, a planner that restarted); when
        another ``timeout`` passes with none, the run fails with the reason. ``timeout``
        <= 0 turns it off."""
        ex = self.ex
        if ex is None or ex.state != 'running' or timeout <= 0:
            self._watch = None
            return
        if self._watch is None or self._watch[0] != self.progress:
            self._watch = (self.progress, now, 0)
            return
        mark, since, replans = self._watch
        if now - since < timeout:
            return
        if replans:
            ex.fail(f'no progress: no move and no event for {timeout:g} s, and none after '
                    f're-planning from {self.cell}')
            self.status('failed', error=ex.reason)
            return
        self.status('stalled', message=f'no move and no event for {timeout:g} s: '
                    f're-planning from {self.cell}')
        self.replan()
        self._watch = (self.progress, now, 1)

    def replan(self):
        """Plan afresh from the robot's cell: an arrival if it stands on the subgoal, else
        C_O asked again from the last object (new seqs, so nothing late is taken for the
        answer) and the leg sent to C_P again."""
        ex = self.ex
        self.query_seq, self.prefetch, self.sent_target = 0, None, None
        if self.cell is not None and ex.target_cell is not None and \
                tuple(ex.target_cell) == tuple(self.cell):
            self._report(ex.observe(self.cell))
            return
        ex.drop_subgoal()
        self.drive()

    # --- user input -------------------------------------------------------------------
    def accept_policy(self, hv, source):
        ex = self.ex
        before = (ex.subgoal, ex.target_cell)
        fresh = ex.state != 'running'
        ex.set_policy(hv)                           # validates; raises on a bad policy
        self.prefetch = None
        if fresh:                                   # nothing of the last run is under way
            self.query_seq, self.sent_target = 0, None
        self.policy_rev = next_seq(self.policy_rev)
        self.out.append(('accepted_policy', hv, self.policy_rev))
        if (ex.subgoal, ex.target_cell) != before:
            self.query_seq = 0                      # abandon an answer still on its way
        self.progress += 1
        self._watch = None
        self.status('policy_accepted', source=source,
                    goals=None if ex.goal is None else ex.names[ex.goal],
                    starts_from=ex.starts_from())
        if ex.state == 'complete':
            self.status('complete', message='policy complete')
        self.drive()
        if ex.state == 'running' and ex.subgoal is not None and not self.query_seq:
            self.prefetch_next()                    # heading on: ask for the next leg again

    def halt(self, reason: str):
        """Stop the run where the robot stands (a RunPolicy goal canceled): the policy is
        dropped, the executive idles at its last object, and C_P's target becomes the
        robot's own cell (a move already on its way lands and is walked back). A new
        policy starts from here as any policy does."""
        ex = self.ex
        if ex is None or ex.state != 'running':
            return
        ex.policy, ex.state, ex.reason = None, 'idle', reason
        ex.goal = ex.subgoal = ex.target_cell = None
        self.prefetch, self.query_seq = None, 0
        if self.cell is not None:
            self.sent_target = self.cell
            self.target_seq = next_seq(self.target_seq)
            if self.legs:
                self.out.append(('leg', {'seq': self.target_seq, 'subgoal': None, 'goal': None,
                                         'reached': list(ex.goals_reached), 'cell': self.cell}))
            self.out.append(('grid_target', self.grid.state(self.cell), self.target_seq))
        self.status('canceled', message=reason)

    def policy(self, hv, error=None):
        """A policy hypervector (or why the message could not be read as one)."""
        if self.ex is None:
            return self.reject('policy', 'no maze layout yet')
        try:
            if error is not None:
                raise ValueError(error)
            self.accept_policy(hv, 'policy')
        except ValueError as err:
            self.reject('policy', err)

    def policy_names(self, text: str):
        if self.ex is None:
            return self.reject('policy_names', 'no maze layout yet')
        try:
            self.accept_policy(self.encoder(text), f'policy_names {text!r}')
        except ValueError as err:
            self.reject('policy_names', err)

    def door_edit(self, text: str, closing: bool):
        """A door closed or opened: replan when the robot was heading for a door that closed."""
        if self.ex is None:
            return
        try:
            names = parse_policy_names(text, self.goal_names)
            if len(names) != 1:
                raise ValueError(f'name exactly one door, got {text!r}')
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
            self.out.append(('drive_soon',))

    def move_object(self, name: str):
        """A move_object request (maze_sim moves it): only its name is checked here."""
        if self.ex is None:
            return
        try:
            parse_policy_names(name, self.goal_names)
        except ValueError as err:
            self.reject('move_object', err)
