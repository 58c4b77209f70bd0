"""Command-line tools for a running graph (the `ros2` CLI is not on PyPI):
`cml-maze policy k t h`, `cml-maze policy --hv FILE.npy`, `cml-maze close-door d`,
`cml-maze open-door d`, `cml-maze move-object k 3 4`, `cml-maze echo TOPIC`.

`echo` decodes each hypervector to its nearest known symbol with its similarity, which
`ros2 topic echo` cannot do.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from .ros import dds_profile, ros_io
from .core import hdc
from .core.grid import shared_grid
from .core.hierarchy import AgentConfig, build_symbols
from .core.world import object_long_name


def _node(name):
    import rclpy
    dds_profile.apply()                 # LOCALHOST unless told otherwise, the nodes' profile
    rclpy.init(args=None)
    return rclpy.create_node(name)


def _publish(topic: str, msg, namespace=None, wait: float = 1.0) -> int:
    """Publish one message once a subscriber is matched (or after ``wait`` seconds)."""
    import rclpy
    node = _node('cml_maze_cli')
    try:
        pub = ros_io.make_publisher(node, topic, namespace)
        deadline = time.monotonic() + wait
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        pub.publish(msg)
        end = time.monotonic() + 0.3              # let reliable delivery finish
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
            print(f'warning: nobody subscribes to {ros_io.full_name(topic, namespace)}',
                  file=sys.stderr)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _common(parser):
    parser.add_argument('--namespace', default=None, help='graph namespace (default /cml_maze)')
    parser.add_argument('--wait', type=float, default=2.0, help='seconds to wait for a subscriber')
    _auth_option(parser)


def _auth_option(parser):
    parser.add_argument('--auth', metavar='KEYFILE',
                        help="the graph's key file (launch --auth): sign what is published, "
                             'verify what is read (docs/security.md)')


def _parse(parser, argv):
    """``parser.parse_args`` and the --auth key (a bad key file: one line, exit 2)."""
    args = parser.parse_args(argv)
    if getattr(args, 'auth', None):
        from .ros import auth
        try:
            auth.use_key_file(args.auth)
        except auth.AuthError as err:
            parser.exit(2, f'{parser.prog}: {err}\n')
    return args


def policy_main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='cml-maze policy', description='publish a new policy')
    p.add_argument('names', nargs='*', help='goal objects in order, e.g. k t h')
    p.add_argument('--hv', help='a .npy file holding a bipolar policy hypervector')
    _common(p)
    args = _parse(p, argv)
    if args.hv:
        hv = np.load(args.hv)
        return _publish('policy', ros_io.hv_to_int8_msg(hv, None, name='policy'),
                        args.namespace, args.wait)
    if not args.names:
        p.error('give object names or --hv FILE.npy')
    return _publish('policy_names', ros_io.text_to_msg(' '.join(args.names)), args.namespace,
                    args.wait)


def _text_tool(topic, prog, nargs):
    def run(argv=None) -> int:
        p = argparse.ArgumentParser(prog=prog)
        p.add_argument('words', nargs=nargs)
        _common(p)
        args = _parse(p, argv)
        return _publish(topic, ros_io.text_to_msg(' '.join(args.words)), args.namespace,
                        args.wait)
    return run


close_door_main = _text_tool('close_door', 'cml-maze close-door', 1)
open_door_main = _text_tool('open_door', 'cml-maze open-door', 1)
move_object_main = _text_tool('move_object', 'cml-maze move-object', 3)


class _Decoder:
    """Codebooks to decode hypervectors: the nodes of C_O (objects and landmarks, taken
    from the latched layout; the letters a-z until one arrives) and grid states (P)."""

    def __init__(self, params):
        self.config = AgentConfig(d=int(params['d']), seed=int(params['seed']),
                                  theta=float(params['theta']), encoding=str(params['encoding']))
        self.shape = (int(params['rows']), int(params['cols']))
        self.set_names([chr(c) for c in range(ord('a'), ord('z') + 1)])

    def set_names(self, names):
        self.names = list(names)
        self.symbols = build_symbols(self.names, self.config)

    def on_layout(self, msg):
        try:
            layout = ros_io.msg_to_json(msg, 'layout')
            _, graph = ros_io.layout_world(layout)
        except ValueError as err:
            print(f'warning: layout not understood: {err}', file=sys.stderr)
            return
        self.shape = (int(layout['rows']), int(layout['cols']))
        self.set_names(graph.names)

    def __call__(self, topic, arr) -> str:
        d = self.config.d
        if arr.ndim == 1 and arr.shape[0] == d and topic in ('grid_target', 'grid_state'):
            grid = shared_grid(*self.shape, d, self.config.seed)
            dist = np.linalg.norm(grid.P - arr[:, None], axis=0)
            cell = int(np.argmin(dist))
            return f'cell ({cell // grid.cols}, {cell % grid.cols}) (distance {dist[cell]:.2f})'
        rows = arr.reshape(-1, d) if arr.size % d == 0 else None
        if rows is None:
            return f'{arr.size} values: {np.array2string(arr[:8], precision=2)}...'
        parts = []
        for row in rows:
            sims = hdc.similarities(row, self.symbols)
            best = int(np.argmax(sims))
            label = object_long_name(self.names[best]) if sims[best] >= self.config.theta else 'nothing'
            parts.append(f'≈ {label} ({sims[best]:.2f})')
        return ', '.join(parts)


def echo_main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='cml-maze echo', description='echo a topic, decoded')
    p.add_argument('topic', help='topic name, e.g. subgoal, accepted_policy, status, pose')
    p.add_argument('--count', type=int, default=0, help='stop after N messages (0: forever)')
    p.add_argument('--timeout', type=float, default=0.0, help='stop after N seconds (0: never)')
    p.add_argument('--namespace', default=None)
    p.add_argument('--params-file', default=None)
    _auth_option(p)
    args = _parse(p, argv)
    name = args.topic.rsplit('/', 1)[-1]
    if name not in ros_io.load_topics():
        print(f'unknown topic {args.topic!r}: known are {", ".join(ros_io.load_topics().names())}',
              file=sys.stderr)
        return 2
    spec = ros_io.topic_spec(name)
    decode = _Decoder(ros_io.default_params(args.params_file)) if spec.is_array else None
    import rclpy
    node = _node('cml_maze_echo')
    if decode is not None and name != 'layout':
        ros_io.make_subscription(node, 'layout', decode.on_layout, args.namespace)
    seen = [0]

    def on_msg(msg):
        seen[0] += 1
        if spec.is_array:
            arr = np.asarray(msg.data, dtype=float)
            print(f'{name} [seq {ros_io.msg_seq(msg)}]: {decode(name, arr)}', flush=True)
        elif name == 'discoveries':
            try:
                print(f'{name}: {ros_io.discovery_text(ros_io.msg_to_discovery(msg))}', flush=True)
            except ValueError as err:
                print(f'{name}: malformed ({err}): {msg.data}', flush=True)
        elif spec.type.endswith('Point') or spec.type.endswith('PointStamped'):
            row, col = ros_io.msg_to_pose(msg)
            print(f'{name}: row {row}, col {col}', flush=True)
        else:
            print(f'{name}: {msg.data}', flush=True)

    ros_io.make_subscription(node, name, on_msg, args.namespace)
    start = time.monotonic()
    try:
        while rclpy.ok() and (not args.count or seen[0] < args.count) and \
                (not args.timeout or time.monotonic() - start < args.timeout):
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
