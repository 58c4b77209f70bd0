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

  Each node is started as ``[sys.executable, '-m', 'cml_maze_ros.ros.nodes.<name>',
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

The code is split by concern: launcher_args.py (the command line, the checks before any
node starts, the exit codes), launcher_status.py (StatusListener, the status lines, the
view's wiring), launcher_sequence.py (PolicySequence, the --json results) and
launcher_run.py (Launcher, the main loop); this module is ``main`` and re-exports their
names.
"""
from __future__ import annotations

import json
import os
import sys
import threading
from typing import Callable, Iterable, Mapping, Sequence

from cml_maze_ros.core.kinds import KINDS, generate_maze, parse_size  # noqa: F401
from cml_maze_ros.core.world import MazeError  # noqa: F401
from cml_maze_ros.ros.launcher_args import (  # noqa: F401  (re-exported)
    _PARAM_NAME, _ROS_PARAMS, EXIT_FAILED, EXIT_GAVE_UP, EXIT_OK, EXIT_TIMEOUT, EXIT_USAGE,
    NODE_MODULE_PREFIX, NODE_NAMES, UsageError, _generated_maze_params, _knowledge_params,
    _type_name, _yaml_string, build_parser, check_param_overrides, check_world,
    checked_nodes, checked_params, checked_params_file, file_params, param_values)
from cml_maze_ros.ros.launcher_run import (  # noqa: F401  (re-exported)
    Launcher, _chain_hooks, executive_after, node_command, node_specs)
from cml_maze_ros.ros.launcher_sequence import (  # noqa: F401  (re-exported)
    _RANK_LAYOUT, _RANK_MOVE, _RANK_PATH, _RANK_STATUS, FINISH_WAIT, PolicyRun, PolicySequence,
    policy_sequence, sequence_for_args)
from cml_maze_ros.ros.launcher_status import (  # noqa: F401  (re-exported)
    StatusListener, ViewSetup, _add_view_topic_hooks, format_status, print_status, setup_view)
from cml_maze_ros.ros import lifecycle
from cml_maze_ros.ros.supervisor import ChildSpec, ProcessSupervisor, default_log  # noqa: F401


def main(argv: Sequence[str] | None = None, *,
         status_hooks: Iterable[Callable[[dict], None]] = (),
         topic_hooks: Mapping[str, Callable] | None = None,
         executive_when: Callable[[], bool] | None = None) -> int:
    """The ``launcher`` executable. ``status_hooks`` / ``topic_hooks``: see ``Launcher``;
    ``executive_when``: the executive (which makes the first move) starts once it returns
    true, or after ChildSpec.start_timeout (a recorder that has discovered the others)."""
    args = build_parser().parse_args(argv)
    try:
        nodes = checked_nodes(args)
        params_file = checked_params_file(args)
        params, ns = checked_params(args, params_file)
        sequence = sequence_for_args(args, params, params_file)
    except UsageError as err:
        print(f'launcher: {err}', file=sys.stderr)
        return EXIT_USAGE
    specs = node_specs(args, nodes, params_file, params, ns)
    managed = lifecycle.start_unconfigured(specs)
    # --json: stdout holds the JSON lines alone; the view and the status lines use stderr
    screen = sys.stderr if args.json else sys.stdout
    out = setup_view(args, screen, specs, nodes, status_hooks, topic_hooks)
    executive_after(specs, executive_when)
    launcher = Launcher(specs, listen=not args.no_status, namespace=ns,
                        exit_on_complete=args.exit_on_complete,
                        print_statuses=out.print_statuses, timeout=args.timeout,
                        status_hooks=out.status_hooks, topic_hooks=out.topic_hooks,
                        loop_hooks=out.loop_hooks, log=out.log,
                        output=args.output, log_dir=out.log_dir, sequence=sequence,
                        sigint_timeout=args.sigint_timeout, sigterm_timeout=args.sigterm_timeout)
    # managed nodes: started unconfigured, configured all, then activated in order, a
    # respawned one brought back to active (as nav2_lifecycle_manager)
    manager = lifecycle.LauncherManager(managed, launcher.supervisor.member_pids, ns,
                                        log=out.log)
    launcher.loop_hooks.append(manager)
    out.log(f'starting {", ".join(nodes)}{" in one process" if args.compose else ""} '
            f'with {params_file}')
    try:
        return _run(launcher, out, sequence if args.json else None)
    finally:
        manager.close()


def _run(launcher: Launcher, out: ViewSetup, json_sequence: PolicySequence | None) -> int:
    """Run the launcher with its view; with --json (``json_sequence``), stdout is stderr
    meanwhile and gets the sequence's JSON lines at the end."""
    view = out.view
    json_fd = _stdout_to_stderr() if json_sequence is not None else None
    try:
        if view is not None:
            view.start()
        try:
            return launcher.run()
        finally:
            if view is not None:
                view.close()
                if view.live:
                    default_log(f'node logs in {out.log_dir}')
    finally:
        if json_fd is not None:
            _restore_stdout(json_fd)
            for line in json_sequence.results(launcher.stop_reason):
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


if __name__ == '__main__':
    sys.exit(main())
