"""What the launcher hears and shows: ``StatusListener`` (an rclpy node on ``status`` and
other topics of topics.yaml, feeding hooks), the status lines, and the ASCII view
(``--view``, live_view.py) wired to the listener's topics (``launcher.main``)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Callable, Mapping

from cml_maze_ros.ros.supervisor import default_log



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

        from cml_maze_ros.ros import ros_io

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
# the view (--view) and what it takes over (--quiet-status, --log-dir)
# --------------------------------------------------------------------------------------

@dataclass
class ViewSetup:
    """The launcher's output as ``--view`` makes it: the view (None for none), the hooks
    that feed it, and what a live view takes over (status lines, node output, log)."""
    view: object = None
    status_hooks: list = field(default_factory=list)
    topic_hooks: dict = field(default_factory=dict)
    loop_hooks: list = field(default_factory=list)
    log: Callable[[str], None] = default_log
    log_dir: str | None = None
    print_statuses: bool = True


def setup_view(args, screen, specs, nodes, status_hooks=(), topic_hooks=None) -> ViewSetup:
    """The view of ``args.view`` on ``screen`` (stdout, or stderr with --json), with the
    user's ``status_hooks`` / ``topic_hooks`` and the view's own; the executive of
    ``specs`` then waits for the view's layout."""
    from cml_maze_ros.ros import ros_io
    view_mode = args.view
    if view_mode == 'auto':
        view_mode = 'live' if screen.isatty() else 'plain'
    if args.no_status:
        view_mode = 'none'
    out = ViewSetup(status_hooks=list(status_hooks), topic_hooks=dict(topic_hooks or {}),
                    log_dir=args.log_dir, print_statuses=not args.quiet_status)
    if view_mode == 'none':
        return out
    from cml_maze_ros.ros.live_view import TerminalView
    view = out.view = TerminalView(live=view_mode == 'live', stream=screen)
    out.status_hooks.append(view.on_status)
    _add_view_topic_hooks(out.topic_hooks, view, ros_io)
    if view.live:
        _take_the_screen(out, view)
    # The executive starts once the view has the layout: DDS discovery between this
    # process and maze_sim can lag seconds behind the others, and a fast run would be
    # over before the view had a maze to draw the path on.
    for spec in specs:
        if spec.name == 'executive' and 'maze_sim' in nodes:
            spec.start_when = lambda v=view: v.view.grid is not None
    return out


def _take_the_screen(out: ViewSetup, view) -> None:
    """The screen belongs to a live view: node output goes to log files and status
    lines / launcher messages to the view's event list."""
    out.print_statuses = False
    if out.log_dir is None:
        import tempfile
        out.log_dir = tempfile.mkdtemp(prefix='cml_maze_logs_')
    out.loop_hooks.append(view.tick)

    def log(line, _view=view):
        _view.view.events.append(f'[launcher] {line}')
        _view.tick(force=True)
    out.log = log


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

