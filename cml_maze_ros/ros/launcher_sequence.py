"""Policies in turn and their results (``launcher --policy P --policy Q ... --json``):
``PolicySequence`` sends each next policy on ``policy_names`` once the last has ended and
collects what the graph says of each, for one JSON line per policy with the fields of
``cml-maze solve --json`` (a Minigrid world: one line for its episode)."""
from __future__ import annotations

import re
from typing import Callable, Mapping, Sequence

from cml_maze_ros.ros.launcher_args import EXIT_FAILED, EXIT_OK, UsageError, param_values
from cml_maze_ros.ros.supervisor import default_log

FINISH_WAIT = 3.0        # s: after the last policy, wait this long at most for its last cells
_RANK_STATUS, _RANK_LAYOUT, _RANK_PATH, _RANK_MOVE = 1, 2, 3, 4   # which source a cell came from


class PolicyRun:
    """One policy of a PolicySequence: what the graph reported of it."""

    def __init__(self, text: str, goals: list):
        self.text = text
        self.goals = goals                  # as letters, e.g. ['k', 't', 'h']
        self.state = 'waiting'              # waiting | sent | running | complete | failed
        self.start_moves: int | None = None
        self.end_moves: int | None = None
        self.reason = ''
        self.status: dict = {}              # the latest status of this policy


class PolicySequence:
    """Runs ``policies`` on the graph one after the other, each from where the last ended
    (as ``cml-maze solve --policy P --policy Q`` does), and collects what the graph says
    of each for ``--json``.

    The first policy is the executive's ``policy`` parameter; each next one is published
    on ``policy_names`` once a status says the previous one is complete or failed (a
    failed policy does not stop the sequence, as in solve: every policy is run, and the
    exit code says whether all succeeded). A policy's moves and goals come from its
    status lines; its cells from move_result (one per move, with maze_sim's move count),
    with the latched layout and ``path`` (maze_sim's walked path) and the statuses' own
    row/col filling in what a busy listener missed.

    ``maze``: the world as launched (the latest layout replaces it for the optimum);
    ``knowledge``: 'given' or 'explore'; ``world``: a Minigrid world's id (one episode,
    one line: success, steps, reason), else None.
    """

    def __init__(self, policies: Sequence[str], goals: Sequence[list], *, maze=None,
                 knowledge: str = 'given', world: str | None = None, world_seed: int = 0,
                 resolution: float = 1.0, respawn: bool = True,
                 log: Callable[[str], None] | None = None):
        self.runs = [PolicyRun(t, list(g)) for t, g in zip(policies, goals)]
        self.maze = maze
        self.explore = knowledge == 'explore'
        self.world, self.world_seed = world, int(world_seed)
        self.resolution = float(resolution)
        self.respawn = respawn
        self.log = log or default_log
        self.current = 0
        if self.runs:
            self.runs[0].state = 'sent'         # the executive's policy parameter
        self.cells: dict[int, tuple] = {}       # maze_sim's move count -> the robot's cell
        self._rank: dict[int, int] = {}
        self.layout = None                      # the latest layout, decoded
        self.summary = None                     # a Minigrid world: the episode, latest
        self.summary_moves = -1
        self.last_moves = 0
        self._publisher = None

    # --- wiring -------------------------------------------------------------------------
    def attach(self, listener) -> None:
        """Make the policy_names publisher on the launcher's listener node."""
        if len(self.runs) > 1:
            self._publisher = listener.publisher('policy_names')

    def topic_hooks(self) -> dict:
        """{topic: hook(msg)} for the listener: move_result, layout and path."""
        return {'move_result': self.on_move_result, 'layout': self.on_layout,
                'path': self.on_path}

    @property
    def finished(self) -> bool:
        """Every policy has ended (complete or failed); never with no policy."""
        return bool(self.runs) and all(r.state in ('complete', 'failed') for r in self.runs)

    @property
    def exit_code(self) -> int:
        """0 when every policy succeeded (a Minigrid world: the episode), else 1."""
        if self.world is not None:
            return EXIT_OK if self.runs and self._episode('')['success'] else EXIT_FAILED
        return EXIT_OK if all(r.state == 'complete' for r in self.runs) else EXIT_FAILED

    # --- what the topics say ------------------------------------------------------------
    def _put(self, moves, cell, rank: int) -> None:
        try:
            moves, cell = int(moves), (int(cell[0]), int(cell[1]))
        except (TypeError, ValueError, IndexError):
            return
        if self._rank.get(moves, 0) <= rank:
            self.cells[moves], self._rank[moves] = cell, rank
        self.last_moves = max(self.last_moves, moves)

    def on_move_result(self, msg) -> None:
        from cml_maze_ros.ros import ros_io
        try:
            result = ros_io.msg_to_move_result(msg)
        except ValueError:
            return
        if 'moves' in result:
            self._put(result['moves'], (result['row'], result['col']), _RANK_MOVE)
            if isinstance(result.get('minigrid'), dict):
                self._summary(result['minigrid'], int(result['moves']))

    def on_layout(self, msg) -> None:
        from cml_maze_ros.ros import ros_io
        try:
            layout = ros_io.msg_to_json(msg, 'layout')
        except ValueError:
            return
        self.layout = layout
        if 'robot' in layout and 'moves' in layout:
            self._put(layout['moves'], layout['robot'], _RANK_LAYOUT)
        if isinstance(layout.get('minigrid'), dict):
            self._summary(layout['minigrid'], int(layout.get('moves', 0)))

    def on_path(self, msg) -> None:
        """maze_sim's walked path (one cell per move since the start: index = move count)."""
        from cml_maze_ros.ros import ros_io
        rows = self._rows()
        if rows is None or self.world is not None:
            return
        try:
            cells = ros_io.msg_to_path(msg, rows, self.resolution)
        except (ValueError, AttributeError):
            return
        for moves, cell in enumerate(cells):
            self._put(moves, cell, _RANK_PATH)

    def _rows(self):
        if self.layout is not None and 'rows' in self.layout:
            return int(self.layout['rows'])
        return None if self.maze is None else self.maze.rows

    def _summary(self, summary: dict, moves: int) -> None:
        if moves >= self.summary_moves:
            self.summary, self.summary_moves = dict(summary), moves

    def on_status(self, status: Mapping) -> None:
        if 'row' in status and 'col' in status and 'moves' in status:
            self._put(status['moves'], (status['row'], status['col']), _RANK_STATUS)
        if self.current >= len(self.runs):
            return
        run, state = self.runs[self.current], status.get('state')
        if run.state == 'sent':
            source = str(status.get('source', ''))
            wanted = 'policy parameter' if self.current == 0 else 'policy_names'
            if state == 'policy_accepted' and source.startswith(wanted):
                run.state, run.status = 'running', dict(status)
                run.start_moves = int(status.get('moves', self.last_moves))
            elif state == 'input_rejected' and str(status.get('input', '')).startswith(wanted):
                run.start_moves = run.end_moves = int(status.get('moves', self.last_moves))
                self._end(run, 'failed', f'policy rejected: {status.get("error")}')
            return
        if run.state != 'running':
            return
        run.status = dict(status)
        if state == 'complete':
            self._end(run, 'complete', '')
        elif state == 'failed':
            error = str(status.get('error', ''))
            if self.explore and self.respawn and error.startswith('explorer thread:'):
                return      # the executive dies with it; its respawn resumes this policy
            self._end(run, 'failed', error)

    def _end(self, run: PolicyRun, state: str, reason: str) -> None:
        status = run.status
        run.state, run.reason = state, reason
        if 'moves' in status:
            run.end_moves = int(status['moves'])
            if self.explore and 'policy_moves' in status:
                run.start_moves = run.end_moves - int(status['policy_moves'])
        if run.start_moves is None:
            run.start_moves = run.end_moves if run.end_moves is not None else self.last_moves
        if run.end_moves is None:
            run.end_moves = run.start_moves
        self.current += 1
        if self.current < len(self.runs):
            self.runs[self.current].state = 'waiting'

    def tick(self) -> None:
        """Send the next policy once the previous one has ended (and the executive
        subscribes to policy_names: it may be respawning)."""
        from cml_maze_ros.ros import ros_io
        if self.current >= len(self.runs) or self._publisher is None:
            return
        run = self.runs[self.current]
        if run.state == 'waiting' and self._publisher.get_subscription_count() > 0:
            self._publisher.publish(ros_io.text_to_msg(run.text))
            run.state = 'sent'
            self.log(f'policy {self.current + 1} of {len(self.runs)}: {run.text!r}')

    def ready(self) -> bool:
        """Every cell of every ended policy is known (and a Minigrid episode's summary is
        as recent as its last move)."""
        for run in self.runs:
            if run.state not in ('complete', 'failed'):
                continue
            if self.world is not None:
                if self.summary_moves < run.end_moves:
                    return False
            elif any(m not in self.cells for m in range(run.start_moves, run.end_moves + 1)):
                return False
        return True

    # --- the results ----------------------------------------------------------------------
    def _world_maze(self):
        """The maze as the latest layout has it (doors closed, objects moved), else as
        launched."""
        if self.layout is not None:
            from cml_maze_ros.ros import ros_io
            try:
                return ros_io.layout_world(self.layout)[0]
            except (ValueError, KeyError):
                pass
        return self.maze

    def results(self, stopped: str = '') -> list[dict]:
        """One dict per policy with the fields of ``cml-maze solve --json`` (given:
        success, goals, goals_reached, moves, optimal_moves, path, reason; explore:
        success, goals, goals_reached, moves, optimal_moves, explore_moves, reason,
        learned_nodes, learned_edges, and the path too), or for a Minigrid world one per
        episode (env_id, seed, mission, success, steps, reward, reason). ``stopped``: why
        the launcher stopped, for a policy that did not end."""
        stopped = re.sub(r': stopping( all nodes)?$', '', stopped)
        if self.world is not None:
            return [self._episode(stopped)] if self.runs else []
        maze = self._world_maze()
        return [self._policy_line(i, run, maze, stopped) for i, run in enumerate(self.runs)]

    def _policy_line(self, i: int, run: PolicyRun, maze, stopped: str) -> dict:
        """The ``cml-maze solve --json`` line of the policy ``run`` (number ``i + 1``)."""
        ended = run.state in ('complete', 'failed')
        started = run.start_moves is not None
        end = run.end_moves if ended else self.last_moves
        path = ([list(self.cells[m]) for m in range(run.start_moves, end + 1)
                 if m in self.cells] if started else [])
        if ended and len(path) != end - run.start_moves + 1:
            self.log(f'policy {i + 1}: {end - run.start_moves + 1 - len(path)} cell(s) '
                     'of its path were not heard')
        reason = run.reason
        if not ended:
            reason = (f'not finished: {stopped}' if started else
                      f'not started: {stopped or "the launcher stopped first"}')
        moves = (end - run.start_moves) if started else 0
        line = {'success': run.state == 'complete', 'goals': run.goals,
                'goals_reached': list(run.status.get('goals_completed') or []),
                'moves': moves, 'optimal_moves': self._optimal(maze, path, run.goals)}
        if self.explore:
            line['explore_moves'] = int(run.status.get('explore_moves', 0))
            line['reason'] = reason
            line['learned_nodes'] = int(run.status.get('learned_nodes', 0))
            line['learned_edges'] = int(run.status.get('learned_edges', 0))
            line['path'] = path
        else:
            line['path'] = path
            line['reason'] = reason
        return line

    def _optimal(self, maze, path: list, goals: list):
        """The fewest moves from the path's first cell through ``goals`` (None: no path)."""
        start = tuple(path[0]) if path else None
        if start is None:
            return None
        if self.explore:
            from cml_maze_ros.core.explore import optimal_moves
            return optimal_moves(maze, start, goals)
        return maze.optimal_moves(start, [maze.objects[g] for g in goals])

    def _episode(self, stopped: str) -> dict:
        run, summary = self.runs[0], self.summary or {}
        ended = run.state in ('complete', 'failed')
        success = bool(summary.get('success')) if summary else run.state == 'complete'
        if not ended:
            reason = f'not finished: {stopped}'
        elif success:
            reason = ''
        else:
            reason = run.reason or str(summary.get('why') or '') or 'the mission was not met'
        return {'env_id': summary.get('env_id', self.world), 'seed': summary.get('env_seed',
                                                                               self.world_seed),
                'mission': summary.get('mission'), 'success': success and ended,
                'steps': int(summary.get('env_steps', 0)), 'reward': summary.get('reward', 0.0),
                'reason': reason}


def policy_sequence(policies: Sequence[str] | None, items: Sequence[str], params_file: str, *,
                    respawn: bool = True) -> PolicySequence:
    """The PolicySequence of ``policies`` (None: the ``policy`` parameter) on the world the
    nodes will open: the params file with the ``-p`` ``items`` over it, resolved as
    maze_sim resolves it (nodes/common.py open_world, load_world). Each policy is checked
    against the maze as ``cml-maze solve`` checks it (an unknown object raises
    SymbolError, a ValueError, before any node starts)."""
    from cml_maze_ros.core.explore import check_knowledge, policy_goals
    from cml_maze_ros.ros.nodes.common import load_world, open_world
    values = param_values(items, params_file)
    knowledge = check_knowledge(str(values.get('knowledge', 'given')))
    world = str(values.get('world', '') or '').strip() or None
    sim = open_world(values)               # resolves policy: mission, rows/cols
    if sim is not None:
        sim.close()
        if len(policies or ()) > 1:
            raise ValueError('several --policy runs are for maze worlds: a Minigrid world runs '
                             'one episode')
        text = str(values.get('policy', '') or '').strip()
        return PolicySequence([text] if text else [], [text.split()] if text else [],
                              knowledge=knowledge, world=world,
                              world_seed=int(values.get('world_seed', 0)),
                              resolution=float(values.get('resolution', 1.0)), respawn=respawn)
    maze = load_world(values)
    if not policies:
        text = str(values.get('policy', '') or '').strip()
        policies = [text] if text else []
    goals = []
    for text in policies:
        try:
            goals.append(policy_goals(text, maze))
        except ValueError as err:
            raise ValueError(f'--policy {text!r}: {err}') from None
    return PolicySequence(list(policies), goals, maze=maze, knowledge=knowledge,
                          resolution=float(values.get('resolution', 1.0)), respawn=respawn)


def sequence_for_args(args, params: Sequence[str], params_file: str) -> PolicySequence | None:
    """The PolicySequence of ``--policy`` / ``--json`` (UsageError for a policy that does
    not fit the maze), or None for one policy without --json: the run as it always was."""
    if not (args.policy or args.json):
        return None
    try:
        sequence = policy_sequence(args.policy, params, params_file,
                                   respawn=not args.no_respawn)
    except ValueError as err:          # MazeError, SymbolError: one line
        raise UsageError(str(err)) from None
    if not args.json and len(args.policy or ()) < 2:
        return None                    # one policy, no --json: the run as it always was
    return sequence
