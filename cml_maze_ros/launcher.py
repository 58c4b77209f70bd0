"""Start and supervise the four nodes of the graph; print the status stream.

There is no ``launch`` / ``launch_ros`` here, so this module does their job for this graph:

* ``ProcessSupervisor`` (supervisor.py, no ROS needed) runs the nodes as child
  processes, respawns one that dies (backoff, a maximum number of respawns) and stops
  them all with SIGINT -> SIGTERM -> SIGKILL, leaving no process behind.
* ``StatusListener`` subscribes to ``/cml_maze/status`` (and any other topic of
  topics.yaml) and hands each decoded message to callbacks (hooks): the status printer,
  ``--exit-on-complete`` and, later, the live ASCII view.
* ``main()`` (the ``launcher`` executable) puts the two together::

      launcher [--params-file config/params.yaml] [--exit-on-complete] [-p d:=2000] ...

  Each node is started as ``[sys.executable, '-m', 'cml_maze_ros.nodes.<name>',
  '--ros-args', '--params-file', <params>, '-r', '__ns:=/cml_maze', <-p ...>]`` with the
  launcher's full environment.
* ``PolicySequence`` runs ``--policy P --policy Q ...`` one after the other, each from
  where the last ended (the next goes on policy_names when the last is complete or
  failed), and with ``--json`` prints one JSON line per policy at exit, with the fields of
  ``cml-maze solve --json`` (a Minigrid world: one line for its episode); stdout then
  holds those lines alone (status lines, the view and node output go to stderr).

Exit codes of ``main``: 0 after a "complete" status (with --exit-on-complete), after a
stop by SIGINT/SIGTERM, or when every node exited by itself with code 0; 1 after a
"failed" status (with --exit-on-complete; with several --policy or --json: after the
last policy, 0 if every policy succeeded, else 1); 2 on a usage error (an unknown object
in a --policy too); 3 when a node kept dying and was given up; 124 when --timeout ran out.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import threading
import time
from typing import Callable, Iterable, Mapping, Sequence

from cml_maze_ros.core.kinds import KINDS, generate_maze, parse_size
from cml_maze_ros.core.world import MazeError
from cml_maze_ros.supervisor import ChildSpec, ProcessSupervisor, default_log

NODE_NAMES = ('maze_sim', 'grid_planner', 'object_planner', 'executive')
NODE_MODULE_PREFIX = 'cml_maze_ros.nodes'

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_GAVE_UP = 3
EXIT_TIMEOUT = 124


# --------------------------------------------------------------------------------------
# status listener (rclpy)
# --------------------------------------------------------------------------------------

class StatusListener:
    """An rclpy node in its own context that subscribes to ``status`` (and more topics).

    ``status_callback(status: dict)`` gets each decoded status object;
    ``topic_hooks`` maps other topic names of topics.yaml to ``callback(msg)`` (raw
    messages; decode them with ros_io), e.g. ``{'layout': ..., 'pose': ...}`` for a live
    view. rclpy's signal handlers are not installed: the launcher handles signals.
    Call ``spin_once(timeout)`` from the main loop and ``close()`` at the end.
    """

    def __init__(self, status_callback: Callable[[dict], None] | None = None, *,
                 namespace: str | None = None,
                 topic_hooks: Mapping[str, Callable] | None = None,
                 node_name: str = 'launcher', log: Callable[[str], None] | None = None,
                 executor: str = 'events'):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from cml_maze_ros import ros_io

        self._ros_io = ros_io
        self.log = log or default_log
        self._status_callbacks = [status_callback] if status_callback else []
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        ns = self.namespace = ros_io.namespace() if namespace is None else namespace
        self.node = rclpy.create_node(node_name, namespace=ns, context=self.context)
        self.executor = ros_io.make_executor(executor, context=self.context)
        self.executor.add_node(self.node)
        ros_io.make_subscription(self.node, 'status', self._on_status, namespace=ns)
        for topic, callback in (topic_hooks or {}).items():
            ros_io.make_subscription(self.node, topic, callback, namespace=ns)

    def add_status_callback(self, callback: Callable[[dict], None]) -> None:
        self._status_callbacks.append(callback)

    def publisher(self, topic: str):
        """A publisher of this node on a topic of topics.yaml (e.g. policy_names)."""
        return self._ros_io.make_publisher(self.node, topic, namespace=self.namespace)

    def _on_status(self, msg) -> None:
        try:
            status = self._ros_io.msg_to_status(msg)
        except ValueError as err:
            self.log(f'ignoring malformed status: {err}')
            return
        for callback in self._status_callbacks:
            callback(status)

    def spin_once(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def close(self) -> None:
        import rclpy
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)


def format_status(status: Mapping) -> str:
    """One status line: '[status] goal_reached {"seq": 7, ...}'."""
    rest = {k: v for k, v in status.items() if k != 'state'}
    return f'[status] {status.get("state", "?")} {json.dumps(rest, separators=(", ", ": "))}'


def print_status(status: Mapping) -> None:
    print(format_status(status), flush=True)


# --------------------------------------------------------------------------------------
# policies in turn and their results (--policy P --policy Q ..., --json)
# --------------------------------------------------------------------------------------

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
        from cml_maze_ros import ros_io
        try:
            result = ros_io.msg_to_move_result(msg)
        except ValueError:
            return
        if 'moves' in result:
            self._put(result['moves'], (result['row'], result['col']), _RANK_MOVE)
            if isinstance(result.get('minigrid'), dict):
                self._summary(result['minigrid'], int(result['moves']))

    def on_layout(self, msg) -> None:
        from cml_maze_ros import ros_io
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
        from cml_maze_ros import ros_io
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
        from cml_maze_ros import ros_io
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
            from cml_maze_ros import ros_io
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
        maze, out = self._world_maze(), []
        for i, run in enumerate(self.runs):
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
            start = tuple(path[0]) if path else None
            if start is None:
                optimal = None
            elif self.explore:
                from cml_maze_ros.core.explore import optimal_moves
                optimal = optimal_moves(maze, start, run.goals)
            else:
                optimal = maze.optimal_moves(start, [maze.objects[g] for g in run.goals])
            line = {'success': run.state == 'complete', 'goals': run.goals,
                    'goals_reached': list(run.status.get('goals_completed') or []),
                    'moves': moves, 'optimal_moves': optimal}
            if self.explore:
                line['explore_moves'] = int(run.status.get('explore_moves', 0))
                line['reason'] = reason
                line['learned_nodes'] = int(run.status.get('learned_nodes', 0))
                line['learned_edges'] = int(run.status.get('learned_edges', 0))
                line['path'] = path
            else:
                line['path'] = path
                line['reason'] = reason
            out.append(line)
        return out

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


# --------------------------------------------------------------------------------------
# the launcher
# --------------------------------------------------------------------------------------

def node_command(name: str, params_file: str, *, namespace: str | None = '/cml_maze',
                 ros_args: Sequence[str] = (), module_prefix: str = NODE_MODULE_PREFIX) -> list[str]:
    """``[python, -m, <prefix>.<name>, --ros-args, --params-file, P, -r, __ns:=NS, ...]``."""
    cmd = [sys.executable, '-m', f'{module_prefix}.{name}', '--ros-args',
           '--params-file', str(params_file)]
    if namespace:
        cmd += ['-r', f'__ns:={namespace}']
    return cmd + list(ros_args)


class Launcher:
    """Supervised node processes + status listener + hooks, run until an end condition."""

    def __init__(self, specs: Iterable[ChildSpec], *, listen: bool = True,
                 namespace: str | None = None, exit_on_complete: bool = False,
                 print_statuses: bool = True, timeout: float | None = None,
                 status_hooks: Iterable[Callable[[dict], None]] = (),
                 topic_hooks: Mapping[str, Callable] | None = None,
                 loop_hooks: Iterable[Callable[[], None]] = (),
                 log: Callable[[str], None] | None = None,
                 sequence: PolicySequence | None = None, **supervisor_kwargs):
        self.log = log or default_log
        # policies in turn (PolicySequence): with exit_on_complete, run ends after the last
        self.sequence = sequence
        self._finish_by: float | None = None
        self.loop_hooks = list(loop_hooks)     # called every main-loop turn (~20 Hz)
        self.supervisor = ProcessSupervisor(specs, log=self.log, **supervisor_kwargs)
        self.listen = listen
        self.namespace = namespace
        self.exit_on_complete = exit_on_complete
        self.timeout = timeout
        self.status_hooks: list[Callable[[dict], None]] = []
        if print_statuses:
            self.status_hooks.append(print_status)
        self.status_hooks.extend(status_hooks)
        self.topic_hooks = dict(topic_hooks or {})
        if sequence is not None:
            for topic, hook in sequence.topic_hooks().items():
                self.topic_hooks[topic] = _chain_hooks(self.topic_hooks.get(topic),
                                                       self._safe(hook, topic))
        self._exit_code: int | None = None
        self.stop_reason = ''
        self._signals = 0

    def _safe(self, hook: Callable, topic: str) -> Callable:
        def safe(msg):
            try:
                hook(msg)
            except Exception as err:  # noqa: BLE001 - a broken hook must not kill the launcher
                self.log(f'{topic} hook failed: {err!r}')
        return safe

    def add_status_hook(self, hook: Callable[[dict], None]) -> None:
        """``hook(status: dict)`` for every status message (add before ``run``)."""
        self.status_hooks.append(hook)

    def add_topic_hook(self, topic: str, hook: Callable) -> None:
        """``hook(msg)`` for every message on another topic of topics.yaml (before ``run``)."""
        self.topic_hooks[topic] = hook

    def request_stop(self, code: int = EXIT_OK, reason: str | None = None) -> None:
        """End ``run`` with ``code`` (the first request wins)."""
        if self._exit_code is None:
            self._exit_code = code
            self.stop_reason = reason or ''
            if reason:
                self.log(reason)

    def _on_status(self, status: dict) -> None:
        for hook in self.status_hooks:
            try:
                hook(status)
            except Exception as err:  # noqa: BLE001 - a broken hook must not kill the launcher
                self.log(f'status hook {getattr(hook, "__name__", hook)!r} failed: {err!r}')
        if self.sequence is not None and self.sequence.runs:
            self.sequence.on_status(status)
            if self.exit_on_complete and self.sequence.finished and self._finish_by is None:
                self._finish_by = time.monotonic() + FINISH_WAIT
            return
        if self.exit_on_complete:
            state = status.get('state')
            if state == 'complete':
                self.request_stop(EXIT_OK, 'status "complete": stopping')
            elif state == 'failed':
                self.request_stop(EXIT_FAILED, 'status "failed": stopping')

    def _on_signal(self, signum, _frame) -> None:
        self._signals += 1
        if self._signals > 1:
            self.supervisor.hurry = True      # second Ctrl-C: skip the polite waits
        self.request_stop(EXIT_OK, f'{signal.Signals(signum).name} received: stopping all nodes')

    def _sequence_turn(self) -> None:
        """Send the next policy when it is due; after the last (exit_on_complete), stop
        once its last cells have been heard, or FINISH_WAIT later."""
        self.sequence.tick()
        if self._finish_by is not None and (self.sequence.ready()
                                            or time.monotonic() >= self._finish_by):
            code = self.sequence.exit_code
            self.request_stop(code, 'every policy done: stopping' if code == EXIT_OK else
                              'every policy done, not all succeeded: stopping')

    def run(self) -> int:
        """Run until complete/failed (exit_on_complete), a signal, a given-up node,
        every node done, or the timeout; always stops every child. Returns the exit code."""
        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, self._on_signal)
        listener = None
        deadline = None if not self.timeout else time.monotonic() + self.timeout
        try:
            if self.listen:
                listener = StatusListener(self._on_status, namespace=self.namespace,
                                          topic_hooks=self.topic_hooks, log=self.log)
                if self.sequence is not None:
                    self.sequence.attach(listener)
            self.supervisor.start()
            while self._exit_code is None:
                self.supervisor.poll()
                if self.supervisor.gave_up:
                    self.request_stop(EXIT_GAVE_UP, 'giving up: ' + ', '.join(self.supervisor.gave_up)
                                      + ' kept dying')
                    break
                if self.supervisor.all_done:
                    rcs = [self.supervisor.returncode(n) for n in self.supervisor.names]
                    self.request_stop(EXIT_OK if all(rc == 0 for rc in rcs) else EXIT_FAILED,
                                      'every node has exited')
                    break
                if deadline is not None and time.monotonic() >= deadline:
                    self.request_stop(EXIT_TIMEOUT, f'timeout of {self.timeout} s: stopping')
                    break
                if listener is not None:
                    listener.spin_once(0.05)
                else:
                    time.sleep(0.05)
                for hook in self.loop_hooks:
                    hook()
                if self.sequence is not None:
                    self._sequence_turn()
        finally:
            self.supervisor.stop()
            if listener is not None:
                listener.close()
            for sig, handler in old.items():
                signal.signal(sig, handler)
        return EXIT_OK if self._exit_code is None else self._exit_code


def _chain_hooks(first: Callable | None, second: Callable) -> Callable:
    """One topic hook that calls ``first`` (if any), then ``second``."""
    if first is None:
        return second

    def hook(msg):
        first(msg)
        second(msg)
    return hook


def _generated_maze_params(args) -> list:
    """-p overrides for --seed/--kind/--size/--density, checked by generating the maze once
    here (a bad kind, size or density stops the launch before any node starts)."""
    kind = args.kind or 'paper'
    seed = 0 if args.seed is None else args.seed
    if args.density is not None and kind != 'field':
        raise MazeError(f'--density is the wall density of --kind field, not of {kind}')
    params = [f'maze_file:={_yaml_string("")}', f'maze_seed:={seed}']
    if args.kind or args.size or args.density is not None:
        rows, cols = parse_size(args.size or '10x20')
        generate_maze(kind, rows, cols, seed, args.density)
        params += [f'maze_kind:={_yaml_string(kind)}', f'maze_size:={_yaml_string(f"{rows}x{cols}")}']
        if args.density is not None:
            params.append(f'maze_density:={args.density}')
    return params


def _knowledge_params(args, overrides: Sequence[str] = ()) -> list:
    """-p overrides for --knowledge/--view-radius, checked as the nodes check them (and so
    are ``-p knowledge:=`` / ``-p view_radius:=`` among ``overrides``)."""
    import yaml

    from cml_maze_ros.core.belief import check_view_radius
    from cml_maze_ros.core.explore import check_knowledge
    for item in overrides:
        name, _, text = item.partition(':=')
        if name.strip() == 'knowledge':
            check_knowledge(yaml.safe_load(text))
        elif name.strip() == 'view_radius':
            check_view_radius(yaml.safe_load(text))
    params = []
    if args.knowledge is not None:
        params.append(f'knowledge:={_yaml_string(check_knowledge(args.knowledge))}')
    if args.view_radius is not None:
        if args.knowledge != 'explore':
            raise ValueError('--view-radius is for --knowledge explore')
        params.append(f'view_radius:={check_view_radius(args.view_radius)}')
    return params


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='launcher',
        description='Start the cml_maze_ros nodes as supervised processes and print their status.')
    p.add_argument('--params-file', '--params',
                   help='ROS 2 params file (default: config/params.yaml of the package)')
    p.add_argument('--policy', action='append', metavar='P',
                   help='policy for the executive, e.g. "k t h" (the first = -p policy:=...); '
                        'repeat it to run policies one after the other, each from where the last ended '
                        '(as cml-maze solve does): each next one goes on policy_names once the '
                        'last is complete or failed')
    p.add_argument('--json', action='store_true',
                   help='at exit print one JSON line per policy on stdout, with the fields of '
                        'cml-maze solve --json (a Minigrid world: one per episode: success, steps, '
                        'reason); status lines, node output and the view go to stderr')
    source = p.add_mutually_exclusive_group()
    source.add_argument('--maze', metavar='FILE', help='maze text file for maze_sim (= -p maze_file:=FILE)')
    source.add_argument('--seed', type=int, metavar='N',
                        help='generate the paper-class maze of this seed (= -p maze_seed:=N)')
    p.add_argument('--kind', help='maze kind for maze_sim: ' + ', '.join(KINDS) +
                   ' (= -p maze_kind:=K; with --seed N, default paper)')
    p.add_argument('--size', metavar='RxC', help='maze size, e.g. 21x41 (= -p maze_size:=RxC)')
    p.add_argument('--density', type=float, metavar='P',
                   help='wall density of --kind field, in [0, 0.6] (= -p maze_density:=P)')
    p.add_argument('--knowledge', metavar='K',
                   help='given (default): the layout\'s object graph and positions; explore: the agent '
                        'gets only its sensors and learns C_O and the map online (= -p knowledge:=K)')
    p.add_argument('--view-radius', type=int, metavar='R',
                   help='--knowledge explore: cells in line of sight within R are seen (= -p view_radius:=R)')
    p.add_argument('--view', choices=('auto', 'live', 'plain', 'none'), default='auto',
                   help='live: redraw the maze, robot and path in place; plain: status lines and '
                        'the final maze; auto (default): live on a terminal, plain otherwise')
    p.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                   help='parameter override for every node (repeatable), e.g. -p d:=2000')
    p.add_argument('--nodes', default=','.join(NODE_NAMES),
                   help=f'comma-separated nodes to start (default: {",".join(NODE_NAMES)})')
    p.add_argument('--namespace', help='namespace of nodes and topics (default: from topics.yaml, /cml_maze)')
    p.add_argument('--exit-on-complete', action='store_true',
                   help='exit 0 on a "complete" status, 1 on a "failed" status')
    p.add_argument('--no-status', action='store_true', help='do not subscribe to the status topic')
    p.add_argument('--quiet-status', action='store_true', help='do not print status lines')
    p.add_argument('--timeout', type=float, default=None, help='stop after this many seconds (exit 124)')
    p.add_argument('--no-respawn', action='store_true', help='do not respawn nodes that die')
    p.add_argument('--max-respawns', type=int, default=5, help='respawns per node before giving up (-1: no limit)')
    p.add_argument('--respawn-delay', type=float, default=1.0, help='first respawn delay, doubled each time (s)')
    p.add_argument('--sigint-timeout', type=float, default=5.0, help='wait after SIGINT before SIGTERM (s)')
    p.add_argument('--sigterm-timeout', type=float, default=3.0, help='wait after SIGTERM before SIGKILL (s)')
    p.add_argument('--output', choices=('prefix', 'inherit', 'null'), default='prefix',
                   help="node output: prefixed with '[node] ' (default), as is, or discarded")
    p.add_argument('--log-dir', help='append each node\'s output to <dir>/<node>.log instead')
    p.add_argument('--node-module-prefix', default=NODE_MODULE_PREFIX,
                   help='python package of the node modules (for tests and alternative nodes)')
    return p


def main(argv: Sequence[str] | None = None, *,
         status_hooks: Iterable[Callable[[dict], None]] = (),
         topic_hooks: Mapping[str, Callable] | None = None,
         executive_when: Callable[[], bool] | None = None) -> int:
    """The ``launcher`` executable. ``status_hooks`` / ``topic_hooks``: see ``Launcher``;
    ``executive_when``: the executive (which makes the first move) starts once it returns
    true, or after ChildSpec.start_timeout (a recorder that has discovered the others)."""
    args = build_parser().parse_args(argv)
    nodes = [n.strip() for n in args.nodes.split(',') if n.strip()]
    if not nodes:
        print('launcher: --nodes is empty', file=sys.stderr)
        return EXIT_USAGE
    from cml_maze_ros import dds_profile, ros_io
    try:
        dds_profile.apply()      # nodes and listener: LOCALHOST unless told, the Fast DDS profile
        params_file = args.params_file or str(ros_io.find_params_file())
    except (FileNotFoundError, ValueError) as err:
        print(f'launcher: {err}', file=sys.stderr)
        return EXIT_USAGE
    if not os.path.isfile(params_file):
        print(f'launcher: params file {params_file!r} does not exist', file=sys.stderr)
        return EXIT_USAGE
    try:
        params = check_param_overrides(args.param, params_file)
    except ValueError as err:
        print(f'launcher: {err}', file=sys.stderr)
        return EXIT_USAGE
    ns = args.namespace or ros_io.namespace()
    if args.policy:
        params.append(f'policy:={_yaml_string(args.policy[0])}')
    if args.no_status and (args.json or len(args.policy or ()) > 1):
        print('launcher: --json and several --policy read the status topic: drop --no-status',
              file=sys.stderr)
        return EXIT_USAGE
    try:
        params += _knowledge_params(args, params)
        check_world(params, params_file)
    except ValueError as err:
        print(f'launcher: {err}', file=sys.stderr)
        return EXIT_USAGE
    if args.maze is not None:
        if not os.path.isfile(args.maze):
            print(f'launcher: maze file {args.maze!r} does not exist', file=sys.stderr)
            return EXIT_USAGE
        params.append(f'maze_file:={_yaml_string(os.path.abspath(args.maze))}')
    elif args.seed is not None or args.kind or args.size or args.density is not None:
        try:
            params += _generated_maze_params(args)
        except MazeError as err:
            print(f'launcher: {err}', file=sys.stderr)
            return EXIT_USAGE
    sequence = None
    if args.policy or args.json:
        try:
            sequence = policy_sequence(args.policy, params, params_file,
                                       respawn=not args.no_respawn)
        except ValueError as err:          # MazeError, SymbolError: one line
            print(f'launcher: {err}', file=sys.stderr)
            return EXIT_USAGE
        if not args.json and len(args.policy or ()) < 2:
            sequence = None                # one policy, no --json: the run as it always was
    ros_args = [a for item in params for a in ('-p', item)]
    specs = [ChildSpec(name=n,
                       cmd=node_command(n, params_file, namespace=ns, ros_args=ros_args,
                                        module_prefix=args.node_module_prefix),
                       respawn=not args.no_respawn, respawn_delay=args.respawn_delay,
                       max_respawns=args.max_respawns)
             for n in nodes]
    view_mode = args.view
    # --json: stdout holds the JSON lines alone; the view and the status lines use stderr
    screen = sys.stderr if args.json else sys.stdout
    if view_mode == 'auto':
        view_mode = 'live' if screen.isatty() else 'plain'
    if args.no_status:
        view_mode = 'none'
    status_hooks, topic_hooks = list(status_hooks), dict(topic_hooks or {})
    log, loop_hooks, view = default_log, [], None
    log_dir, output, print_statuses = args.log_dir, args.output, not args.quiet_status
    if view_mode != 'none':
        from cml_maze_ros.live_view import TerminalView
        view = TerminalView(live=view_mode == 'live', stream=screen)
        status_hooks.append(view.on_status)
        _add_view_topic_hooks(topic_hooks, view, ros_io)
        if view.live:
            # The screen belongs to the view: node output goes to log files and status
            # lines / launcher messages to the view's event list.
            print_statuses = False
            if log_dir is None:
                import tempfile
                log_dir = tempfile.mkdtemp(prefix='cml_maze_logs_')
            loop_hooks.append(view.tick)

            def log(line, _view=view):
                _view.view.events.append(f'[launcher] {line}')
                _view.tick(force=True)
        # The executive starts once the view has the layout: DDS discovery between this
        # process and maze_sim can lag seconds behind the others, and a fast run would be
        # over before the view had a maze to draw the path on.
        for spec in specs:
            if spec.name == 'executive' and 'maze_sim' in nodes:
                spec.start_when = lambda v=view: v.view.grid is not None
    if executive_when is not None:
        for spec in specs:
            if spec.name == 'executive':
                first = spec.start_when
                spec.start_when = (executive_when if first is None else
                                   lambda a=first, b=executive_when: a() and b())
    launcher = Launcher(specs, listen=not args.no_status, namespace=ns,
                        exit_on_complete=args.exit_on_complete,
                        print_statuses=print_statuses, timeout=args.timeout,
                        status_hooks=status_hooks, topic_hooks=topic_hooks,
                        loop_hooks=loop_hooks, log=log,
                        output=output, log_dir=log_dir, sequence=sequence,
                        sigint_timeout=args.sigint_timeout, sigterm_timeout=args.sigterm_timeout)
    log(f'starting {", ".join(nodes)} with {params_file}')
    json_fd = _stdout_to_stderr() if args.json else None
    try:
        if view is not None:
            view.start()
        try:
            return launcher.run()
        finally:
            if view is not None:
                view.close()
                if view.live:
                    default_log(f'node logs in {log_dir}')
    finally:
        if json_fd is not None:
            _restore_stdout(json_fd)
            for line in sequence.results(launcher.stop_reason):
                print(json.dumps(line), flush=True)


def _stdout_to_stderr() -> int:
    """Point file descriptor 1 at stderr (status lines, the view, node output: whatever
    this process or a child writes to stdout) and return a copy of the real stdout, for
    ``_restore_stdout``."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    return saved


def _restore_stdout(saved: int) -> None:
    # the node output threads (--output prefix) end once their node has exited: let them
    # write their last lines to stderr first
    for thread in threading.enumerate():
        if thread.name.startswith('output-') and thread is not threading.current_thread():
            thread.join(timeout=2.0)
    sys.stdout.flush()
    os.dup2(saved, 1)
    os.close(saved)


_PARAM_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*')
_ROS_PARAMS = {'use_sim_time': False}      # declared by every rclpy node


def file_params(params_file: str) -> dict:
    """Every parameter a ROS 2 params file sets, over all its node sections: {name: value}."""
    import yaml
    try:
        with open(params_file, encoding='utf-8') as f:
            doc = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError) as err:
        raise ValueError(f'cannot read params file {params_file!r}: {err}') from None
    out = {}
    for section in (doc.values() if isinstance(doc, dict) else ()):
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            out.update(section['ros__parameters'])
    return out


def _type_name(value) -> str:
    return {bool: 'a bool', int: 'an integer', float: 'a number', str: 'a string'}.get(
        type(value), type(value).__name__)


def check_world(items: Sequence[str], params_file: str):
    """A Minigrid ``world`` (and its ``policy: mission``) opened as maze_sim will open it,
    before any node starts: an unknown env id or a mission no skill serves is one line
    (ValueError) here rather than a node dying twice."""
    import yaml
    values = dict(file_params(params_file))
    for item in items:
        name, _, text = item.partition(':=')
        values[name.strip()] = yaml.safe_load(text)
    if not str(values.get('world', '') or '').strip():
        return
    from cml_maze_ros.nodes.common import open_world
    open_world(values).close()


def policy_sequence(policies: Sequence[str] | None, items: Sequence[str], params_file: str, *,
                    respawn: bool = True) -> PolicySequence:
    """The PolicySequence of ``policies`` (None: the ``policy`` parameter) on the world the
    nodes will open: the params file with the ``-p`` ``items`` over it, resolved as
    maze_sim resolves it (nodes/common.py open_world, load_world). Each policy is checked
    against the maze as ``cml-maze solve`` checks it (an unknown object raises
    SymbolError, a ValueError, before any node starts)."""
    import yaml

    from cml_maze_ros.core.explore import check_knowledge, policy_goals
    from cml_maze_ros.nodes.common import load_world, open_world
    values = dict(file_params(params_file))
    for item in items:
        name, _, text = item.partition(':=')
        values[name.strip()] = yaml.safe_load(text)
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


def check_param_overrides(items: Sequence[str], params_file: str) -> list[str]:
    """Check ``-p NAME:=VALUE`` items before any node starts, as rcl and the nodes would
    take them: a valid name the params file knows, a non-empty YAML value of the type of
    the file's value. Returns the items to pass on: an integer given for a float parameter
    is written as a float (rclpy would refuse ``step_period:=0``). Raises ValueError with
    one line saying what is wrong."""
    import yaml
    known = {**_ROS_PARAMS, **file_params(params_file)}
    out = []
    for item in items:
        name, sep, text = item.partition(':=')
        if not sep or not _PARAM_NAME.fullmatch(name.strip()):
            raise ValueError(f'-p expects NAME:=VALUE, got {item!r}')
        name = name.strip()
        if name not in known:
            raise ValueError(f'-p {item!r}: unknown parameter {name!r}; the nodes take: '
                             + ', '.join(sorted(known)))
        if not text.strip():
            raise ValueError(f"-p {item!r}: empty value; for an empty string write "
                             f"{name}:=\"''\"")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ValueError(f'-p {item!r}: the value is not YAML: '
                             f'{str(err).splitlines()[0]}') from None
        want = known[name]
        if type(want) is float and type(value) is int:
            item = f'{name}:={float(value)!r}'
        elif want is not None and type(value) is not type(want):
            raise ValueError(f'-p {item!r}: {name} must be {_type_name(want)}, got '
                             f'{_type_name(value)} ({value!r})')
        out.append(item)
    return out


def _yaml_string(text: str) -> str:
    """A value for ``-p name:=value`` that ROS parses as this exact string."""
    return "'" + str(text).replace("'", "''") + "'"


def _add_view_topic_hooks(topic_hooks: dict, view, ros_io) -> None:
    """Feed layout, pose and move_result messages, decoded, to the view (after any user
    hook of the same topic)."""
    def chain(topic, decode, feed):
        user = topic_hooks.get(topic)

        def hook(msg):
            if user is not None:
                user(msg)
            try:
                value = decode(msg)
            except ValueError as err:           # MessageError: a malformed message
                default_log(f'view: ignoring malformed {topic}: {err}')
                return
            feed(value)
        topic_hooks[topic] = hook
    chain('layout', lambda m: ros_io.msg_to_json(m, 'layout'), view.on_layout)
    chain('pose', ros_io.msg_to_pose, view.on_pose)
    # pose is latched with depth 1, so a busy launcher keeps only the newest; every move's
    # answer (depth 10) draws the whole path.
    chain('move_result', ros_io.msg_to_move_result, lambda r: view.on_pose((r['row'], r['col'])))


if __name__ == '__main__':
    sys.exit(main())
