"""The launcher's command line and its checks before any node starts: the parser, the
``-p NAME:=VALUE`` checks against the params file, the Minigrid world, the maze and
knowledge options turned into ``-p`` items, and the exit codes (``launcher.main``)."""
from __future__ import annotations

import argparse
import os
import re
from typing import Sequence

from cml_maze_ros.core.kinds import KINDS, generate_maze, parse_size
from cml_maze_ros.core.world import MazeError

NODE_NAMES = ('maze_sim', 'grid_planner', 'object_planner', 'executive')
NODE_MODULE_PREFIX = 'cml_maze_ros.ros.nodes'

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_GAVE_UP = 3
EXIT_TIMEOUT = 124


class UsageError(Exception):
    """A usage error found before any node starts: ``launcher: <message>``, exit 2."""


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
    p.add_argument('--compose', action='store_true',
                   help='run the nodes in one process on one executor (respawned as a whole)')
    p.add_argument('--namespace', help='namespace of nodes and topics (default: from topics.yaml, /cml_maze)')
    p.add_argument('--exit-on-complete', action='store_true',
                   help='exit 0 on a "complete" status, 1 on a "failed" status')
    p.add_argument('--no-status', action='store_true', help='do not subscribe to the status topic')
    p.add_argument('--quiet-status', action='store_true', help='do not print status lines')
    p.add_argument('--timeout', type=float, default=None, help='stop after this many seconds (exit 124)')
    p.add_argument('--auth', metavar='KEYFILE',
                   help='authenticated topics: sign every message with the key in KEYFILE '
                        '(mode 0600, >= 32 bytes) and drop unsigned ones (docs/security.md)')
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


# --------------------------------------------------------------------------------------
# the checks of main, in its order (each raises UsageError)
# --------------------------------------------------------------------------------------

def checked_nodes(args) -> list[str]:
    """The nodes of ``--nodes``; an empty list is a usage error."""
    nodes = [n.strip() for n in args.nodes.split(',') if n.strip()]
    if not nodes:
        raise UsageError('--nodes is empty')
    return nodes


def checked_params_file(args) -> str:
    """Apply the DDS profile and find the params file (``--params-file`` or the package's)."""
    from cml_maze_ros.ros import dds_profile, ros_io
    try:
        dds_profile.apply()      # nodes and listener: LOCALHOST unless told, the Fast DDS profile
        params_file = args.params_file or str(ros_io.find_params_file())
    except (FileNotFoundError, ValueError) as err:
        raise UsageError(str(err)) from None
    if not os.path.isfile(params_file):
        raise UsageError(f'params file {params_file!r} does not exist')
    return params_file


def checked_params(args, params_file: str) -> tuple[list[str], str]:
    """The ``-p`` items for every node (the user's, checked, then those of --policy,
    --knowledge/--view-radius and the maze options) and the namespace."""
    from cml_maze_ros.ros import ros_io
    try:
        params = check_param_overrides(args.param, params_file)
    except ValueError as err:
        raise UsageError(str(err)) from None
    ns = args.namespace or ros_io.namespace()
    if args.policy:
        params.append(f'policy:={_yaml_string(args.policy[0])}')
    if args.no_status and (args.json or len(args.policy or ()) > 1):
        raise UsageError('--json and several --policy read the status topic: drop --no-status')
    try:
        params += _knowledge_params(args, params)
        check_world(params, params_file)
    except ValueError as err:
        raise UsageError(str(err)) from None
    params += _maze_params(args)
    params += _auth_params(args, params, params_file)
    return params, ns


def _auth_params(args, params: Sequence[str], params_file: str) -> list:
    """--auth KEYFILE (or -p auth_key_file:=KEYFILE): the key is checked here, before any
    node starts (mode 0600, >= 32 bytes); the launcher's own listener and publishers use
    it, and every node gets the file's path (never the key) as auth_key_file."""
    from cml_maze_ros.ros import auth
    path = args.auth or str(param_values(params, params_file).get('auth_key_file') or '')
    if not path:
        return []
    try:
        auth.use_key_file(path)
    except auth.AuthError as err:
        raise UsageError(str(err)) from None
    return [f'auth_key_file:={_yaml_string(os.path.abspath(path))}'] if args.auth else []


def _maze_params(args) -> list:
    """-p items for --maze FILE, or for --seed/--kind/--size/--density."""
    if args.maze is not None:
        if not os.path.isfile(args.maze):
            raise UsageError(f'maze file {args.maze!r} does not exist')
        return [f'maze_file:={_yaml_string(os.path.abspath(args.maze))}']
    if args.seed is not None or args.kind or args.size or args.density is not None:
        try:
            return _generated_maze_params(args)
        except MazeError as err:
            raise UsageError(str(err)) from None
    return []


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


# --------------------------------------------------------------------------------------
# the params file and -p items
# --------------------------------------------------------------------------------------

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


def param_values(items: Sequence[str], params_file: str) -> dict:
    """{name: value} of the params file with the ``-p`` ``items`` over it."""
    import yaml
    values = dict(file_params(params_file))
    for item in items:
        name, _, text = item.partition(':=')
        values[name.strip()] = yaml.safe_load(text)
    return values


def check_world(items: Sequence[str], params_file: str):
    """A Minigrid ``world`` (and its ``policy: mission``) opened as maze_sim will open it,
    before any node starts: an unknown env id or a mission no skill serves is one line
    (ValueError) here rather than a node dying twice."""
    values = param_values(items, params_file)
    if not str(values.get('world', '') or '').strip():
        return
    from cml_maze_ros.ros.nodes.common import open_world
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

