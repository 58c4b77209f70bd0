"""The launcher's main loop: ``Launcher`` runs the node processes (supervisor.py) with the
status listener and its hooks until an end condition, and ``node_command`` /
``node_specs`` say how each node is started (``launcher.main``)."""
from __future__ import annotations

import signal
import sys
import threading
import time
from typing import Callable, Iterable, Mapping, Sequence

from cml_maze_ros.ros.launcher_args import (EXIT_FAILED, EXIT_GAVE_UP, EXIT_OK, EXIT_TIMEOUT,
                                        NODE_MODULE_PREFIX)
from cml_maze_ros.ros.launcher_sequence import FINISH_WAIT, PolicySequence
from cml_maze_ros.ros.launcher_status import StatusListener, print_status
from cml_maze_ros.ros.supervisor import ChildSpec, ProcessSupervisor, default_log


def node_command(name: str, params_file: str, *, namespace: str | None = '/cml_maze',
                 ros_args: Sequence[str] = (), module_prefix: str = NODE_MODULE_PREFIX) -> list[str]:
    """``[python, -m, <prefix>.<name>, --ros-args, --params-file, P, -r, __ns:=NS, ...]``."""
    cmd = [sys.executable, '-m', f'{module_prefix}.{name}', '--ros-args',
           '--params-file', str(params_file)]
    if namespace:
        cmd += ['-r', f'__ns:={namespace}']
    return cmd + list(ros_args)


COMPOSED = 'graph'          # the child that runs the nodes with --compose


def node_specs(args, nodes: Sequence[str], params_file: str, params: Sequence[str],
               namespace: str | None) -> list[ChildSpec]:
    """One ChildSpec per node, with the ``-p`` ``params`` and the respawn options of ``args``;
    with ``args.compose`` one ChildSpec (``graph``) that runs them all in one process."""
    ros_args = [a for item in params for a in ('-p', item)]
    respawn = dict(respawn=not args.no_respawn, respawn_delay=args.respawn_delay,
                   max_respawns=args.max_respawns)
    if getattr(args, 'compose', False):
        cmd = node_command('composed', params_file, namespace=namespace, ros_args=ros_args,
                           module_prefix=args.node_module_prefix)
        cmd.insert(3, ','.join(nodes))               # python -m <prefix>.composed NODES ...
        return [ChildSpec(name=COMPOSED, cmd=cmd, members=tuple(nodes), **respawn)]
    return [ChildSpec(name=n, cmd=node_command(n, params_file, namespace=namespace,
                                               ros_args=ros_args,
                                               module_prefix=args.node_module_prefix),
                      **respawn)
            for n in nodes]


def executive_after(specs: Iterable[ChildSpec], when: Callable[[], bool] | None) -> None:
    """The executive starts once ``when`` returns true too (after any start_when it has)."""
    if when is None:
        return
    for spec in specs:
        if 'executive' in spec.runs:
            first = spec.start_when
            spec.start_when = (when if first is None else
                               lambda a=first, b=when: a() and b())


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

    def _ended(self, deadline: float | None) -> bool:
        """A node given up, every node exited, or the timeout: request the stop, say so."""
        if self.supervisor.gave_up:
            self.request_stop(EXIT_GAVE_UP, 'giving up: ' + ', '.join(self.supervisor.gave_up)
                              + ' kept dying')
            return True
        if self.supervisor.all_done:
            rcs = [self.supervisor.returncode(n) for n in self.supervisor.names]
            self.request_stop(EXIT_OK if all(rc == 0 for rc in rcs) else EXIT_FAILED,
                              'every node has exited')
            return True
        if deadline is not None and time.monotonic() >= deadline:
            self.request_stop(EXIT_TIMEOUT, f'timeout of {self.timeout} s: stopping')
            return True
        return False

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
                if self._ended(deadline):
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

