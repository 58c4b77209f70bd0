"""What every node shares: parameters from config/params.yaml, the core config, the maze
source, crash-safe state files, and the spin/shutdown boilerplate."""
from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import time

from ...core.hierarchy import AgentConfig
from ...core.kinds import generate_maze, parse_size
from ...core.world import load_maze
from .. import auth, dds_profile, lifecycle, params, ros_io


LISTENER_GRACE = 0.5   # s after a status subscriber appears before the first move


def after_listeners(node, status_pub, params: dict, then):
    """Call ``then()`` once ``wait_for_listeners`` subscribers watch ``status_pub`` (the
    launcher's view, ``cml-maze echo``, a recorder), or after ``wait_for_listener``
    seconds: DDS discovery takes a few seconds here, and a fast run would otherwise be
    over before the view sees it."""
    deadline = time.monotonic() + float(params.get('wait_for_listener', 0.0))
    wanted = max(1, int(params.get('wait_for_listeners', 1)))
    seen = []

    def check():
        now = time.monotonic()
        if status_pub.get_subscription_count() >= wanted and not seen:
            seen.append(now)
        # Our writer matching the listener's reader is half of it: the reader matches
        # our writer on its own schedule (0.1 s and more apart here) and drops what
        # comes before, so a fast run could be past status's history by then.
        if now < deadline and not (seen and now - seen[0] >= LISTENER_GRACE):
            return
        timer.cancel()
        then()
    timer = node.create_timer(0.05, check)


def declare_parameters(node) -> dict:
    """Declare every parameter of config/params.yaml on ``node`` (values from --params-file
    or -p override the defaults) and return name -> value."""
    values, sim = declare_world(node)
    if sim is not None:
        sim.close()
    return values


def declare_world(node):
    """declare_parameters for the node that owns the world (maze_sim): also returns the
    Minigrid world it was resolved with, still open (None for a maze world), so that the
    env is built once at start-up."""
    values = params.declare_all(node, ros_io.default_params())   # with their descriptors
    auth.attach_from_params(node, values)     # auth_key_file: sign and verify (auth.py)
    return values, open_world(values)


def minigrid_sim(params: dict):
    """The MinigridSim of ``world: minigrid:<ENV_ID>`` (reset with ``world_seed``), or None
    for an ordinary maze world. Raises ValueError (MinigridError) on a bad world."""
    world = str(params.get('world', '') or '').strip()
    if not world:
        return None
    from ...worlds.minigrid_sim import MinigridSim, minigrid_env_id
    config = agent_config(params) if 'd' in params else None
    return MinigridSim(minigrid_env_id(world), int(params.get('world_seed', 0)), config)


def open_world(values: dict):
    """The Minigrid world of ``values`` (minigrid_sim), still open, or None. With one,
    ``values`` is resolved in place: ``rows``/``cols`` become the env's grid (the grid CML's
    size in every node) and ``policy: mission`` the goal sequence derived from its mission
    (minigrid_adapter.derive_policy), as layout letters. Without one, the shape of
    ``maze_file`` or else a ``maze_size`` 'RxC' becomes ``rows``/``cols`` the same way
    (MazeError, a ValueError, if malformed)."""
    sim = minigrid_sim(values)
    if sim is not None:
        values['rows'], values['cols'] = (int(n) for n in sim.maze.shape)
        if str(values.get('policy', '')).strip().lower() == 'mission':
            values['policy'] = ' '.join(sim.policy_letters(agent_config(values)))
    elif values.get('maze_file'):             # the file's own size, whatever rows/cols say
        values['rows'], values['cols'] = load_maze(values['maze_file']).shape
    elif str(values.get('maze_size', '') or '').strip():
        values['rows'], values['cols'] = parse_size(values['maze_size'])
    return sim


def agent_config(params: dict) -> AgentConfig:
    """The core's AgentConfig from node parameters (raises a clear ValueError if bad)."""
    return AgentConfig(d=int(params['d']), seed=int(params['seed']),
                       theta=float(params['theta']), encoding=str(params['encoding']))


def load_world(params: dict):
    """The maze from ``maze_file`` if set, else one generated from ``maze_kind`` ('' = the
    paper-class maze), ``maze_seed``, ``rows`` x ``cols`` (open_world has put a
    ``maze_size`` there) and ``maze_density`` (a Minigrid ``world`` is open_world's)."""
    if params.get('maze_file'):
        return load_maze(params['maze_file'])
    kind = str(params.get('maze_kind', '') or '').strip() or 'paper'
    return generate_maze(kind, int(params['rows']), int(params['cols']),
                         int(params['maze_seed']), params.get('maze_density'))


class StateFile:
    """A node's crash-safe JSON state: written atomically (tmp + rename) after each change,
    read back on start so a respawned node resumes the run. Disabled when ``state_dir`` is ''.
    """

    def __init__(self, state_dir: str, node_name: str):
        self.path = os.path.join(state_dir, f'{node_name}.json') if state_dir else None

    def load(self) -> dict | None:
        if not self.path or not os.path.exists(self.path):
            return None
        try:
            with open(self.path, encoding='utf-8') as fh:
                return json.load(fh)
        except (OSError, ValueError):
            return None

    def save(self, state: dict):
        if not self.path:
            return
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(self.path), suffix='.tmp')
        with os.fdopen(fd, 'w', encoding='utf-8') as fh:
            json.dump(state, fh)
        os.replace(tmp, self.path)


class AppendLog:
    """A node's append-only record beside its StateFile (one JSON value per line), for
    state that grows every step (maze_sim's walked path): O(1) per step where rewriting
    the state file would be O(steps). Disabled when ``state_dir`` is ''."""

    def __init__(self, state_dir: str, name: str):
        self.path = os.path.join(state_dir, f'{name}.jsonl') if state_dir else None

    def read(self) -> list:
        if not self.path or not os.path.exists(self.path):
            return []
        out = []
        with open(self.path, encoding='utf-8') as fh:
            for line in fh:
                try:
                    out.append(json.loads(line))
                except ValueError:            # a line cut short by a crash: the end
                    break
        return out

    def rewrite(self, values) -> None:
        if not self.path:
            return
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        with open(self.path, 'w', encoding='utf-8') as fh:
            fh.writelines(json.dumps(v) + '\n' for v in values)

    def append(self, value) -> None:
        if self.path:
            with open(self.path, 'a', encoding='utf-8') as fh:
                fh.write(json.dumps(value) + '\n')


FLUSH_TIMEOUT = 0.5     # s: at a stop, the most a node waits for its last messages' acks


def flush(node, timeout: float = FLUSH_TIMEOUT) -> None:
    """Wait (``timeout`` in all) until every reliable message the node published has been
    acknowledged by its readers: stopped right after a run's last status, a node that
    destroyed its writers at once could take that status with it before a subscriber
    (a test's listener, a Foxglove bridge, a recorder) had it."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + timeout
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0:
            return
        try:
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:                     # a publisher destroyed meanwhile: nothing to wait for
            continue


def spin(node_class, args=None):
    """rclpy init, spin until Ctrl-C / SIGTERM / shutdown, then clean up.

    The executor is the node's ``executor`` parameter (ros_io.make_executor)."""
    return spin_nodes([node_class], args)


def spin_nodes(node_classes, args=None):
    """``spin`` for several nodes in this one process, on one executor (the first node's
    ``executor`` parameter): ``launch --compose``. The process ends when every node is
    shut down (lifecycle), or at Ctrl-C / SIGTERM."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    try:
        dds_profile.apply()                   # config/fastdds.xml, before the participant
    except ValueError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    rclpy.init(args=args if args is not None else sys.argv)
    nodes, executor = [], None
    try:
        try:
            for node_class in node_classes:
                nodes.append(lifecycle.make(node_class))   # a managed node (ros/lifecycle.py)
                params.attach(nodes[-1])      # the parameters it takes at run time
            executor = ros_io.make_executor(getattr(nodes[0], 'params', {}).get('executor', 'events'))
        except ValueError as err:             # a bad parameter: say which, exit non-zero
            (nodes[-1].get_logger().fatal if nodes else print)(str(err))
            return 2
        for node in nodes:
            executor.add_node(node)
        _spin_until_stopped(rclpy, executor, nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _spin_until_stopped(rclpy, executor, nodes):
    # Ctrl-C / SIGINT ends the loop between callbacks. Python's KeyboardInterrupt would
    # be raised inside whatever callback is running (half-way through a state save,
    # say), and the C++ executor logs that as a fatal callback error.
    stop = []
    signal.signal(signal.SIGINT, lambda signum, frame: stop.append(signum))
    # spin_once in a loop, not spin(): rclpy 9.1's EventsExecutor.spin() busy-waits at
    # 100 % CPU; spin_once sleeps in the middleware until there is work (or 0.25 s, so
    # a signal is seen soon).
    while rclpy.ok() and not stop and not all(getattr(n, 'finalized', False) for n in nodes):
        executor.spin_once(timeout_sec=0.25)
    if not (stop and rclpy.ok()):
        return
    waiting = [n for n in nodes if hasattr(n, 'before_shutdown')]
    for node in waiting:
        node.before_shutdown()                # e.g. maze_sim's last path, held back by a timer
    if waiting:
        deadline = time.monotonic() + 0.2
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    for node in nodes:
        flush(node)
