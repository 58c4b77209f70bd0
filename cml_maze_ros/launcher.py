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

Exit codes of ``main``: 0 after a "complete" status (with --exit-on-complete), after a
stop by SIGINT/SIGTERM, or when every node exited by itself with code 0; 1 after a
"failed" status (with --exit-on-complete); 2 on a usage error; 3 when a node kept dying
and was given up; 124 when --timeout ran out.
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
        ns = ros_io.namespace() if namespace is None else namespace
        self.node = rclpy.create_node(node_name, namespace=ns, context=self.context)
        self.executor = ros_io.make_executor(executor, context=self.context)
        self.executor.add_node(self.node)
        ros_io.make_subscription(self.node, 'status', self._on_status, namespace=ns)
        for topic, callback in (topic_hooks or {}).items():
            ros_io.make_subscription(self.node, topic, callback, namespace=ns)

    def add_status_callback(self, callback: Callable[[dict], None]) -> None:
        self._status_callbacks.append(callback)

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
                 log: Callable[[str], None] | None = None, **supervisor_kwargs):
        self.log = log or default_log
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
        self._exit_code: int | None = None
        self._signals = 0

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
            if reason:
                self.log(reason)

    def _on_status(self, status: dict) -> None:
        for hook in self.status_hooks:
            try:
                hook(status)
            except Exception as err:  # noqa: BLE001 - a broken hook must not kill the launcher
                self.log(f'status hook {getattr(hook, "__name__", hook)!r} failed: {err!r}')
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
        finally:
            self.supervisor.stop()
            if listener is not None:
                listener.close()
            for sig, handler in old.items():
                signal.signal(sig, handler)
        return EXIT_OK if self._exit_code is None else self._exit_code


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
    p.add_argument('--policy', help='initial policy for the executive, e.g. "k t h" (= -p policy:=...)')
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
    if args.policy is not None:
        params.append(f'policy:={_yaml_string(args.policy)}')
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
    ros_args = [a for item in params for a in ('-p', item)]
    specs = [ChildSpec(name=n,
                       cmd=node_command(n, params_file, namespace=ns, ros_args=ros_args,
                                        module_prefix=args.node_module_prefix),
                       respawn=not args.no_respawn, respawn_delay=args.respawn_delay,
                       max_respawns=args.max_respawns)
             for n in nodes]
    view_mode = args.view
    if view_mode == 'auto':
        view_mode = 'live' if sys.stdout.isatty() else 'plain'
    if args.no_status:
        view_mode = 'none'
    status_hooks, topic_hooks = list(status_hooks), dict(topic_hooks or {})
    log, loop_hooks, view = default_log, [], None
    log_dir, output, print_statuses = args.log_dir, args.output, not args.quiet_status
    if view_mode != 'none':
        from cml_maze_ros.live_view import TerminalView
        view = TerminalView(live=view_mode == 'live')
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
                        output=output, log_dir=log_dir,
                        sigint_timeout=args.sigint_timeout, sigterm_timeout=args.sigterm_timeout)
    log(f'starting {", ".join(nodes)} with {params_file}')
    if view is not None:
        view.start()
    try:
        return launcher.run()
    finally:
        if view is not None:
            view.close()
            if view.live:
                default_log(f'node logs in {log_dir}')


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
