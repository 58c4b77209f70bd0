"""`cml-maze param get|set|list NODE [NAME [VALUE]]`: a running node's parameters over the
standard parameter services (as `ros2 param` does), with their descriptors.

`get` prints the value, type, range, whether it is read-only and what it means; `set`
changes it where the node takes it at run time (`cml-maze param set grid_planner
step_period 0.1`), and is refused with rclpy's reason for a read-only parameter, a wrong
type or a value out of range (exit 2). VALUE is read as YAML (1, 0.5, true, 'text').
"""
from __future__ import annotations

import argparse
import sys

import yaml

from .tool_node import NODES, run_tool

TYPES = {1: 'bool', 2: 'integer', 3: 'double', 4: 'string'}


def parse_args(argv):
    p = argparse.ArgumentParser(prog='cml-maze param', description=__doc__.split('\n\n')[0])
    p.add_argument('action', choices=('get', 'set', 'list'))
    p.add_argument('node', help=f"a node of the graph: {', '.join(NODES)}")
    p.add_argument('name', nargs='?')
    p.add_argument('value', nargs='?')
    p.add_argument('--namespace', default=None, help='graph namespace (default /cml_maze)')
    p.add_argument('--wait', type=float, default=10.0, help='seconds to wait for the node')
    args = p.parse_args(argv)
    if args.action != 'list' and not args.name:
        p.error(f'param {args.action} needs NAME')
    if args.action == 'set' and args.value is None:
        p.error('param set needs NAME VALUE')
    return args


def value_of(msg):
    """rcl_interfaces ParameterValue -> its Python value."""
    from rclpy.parameter import parameter_value_to_python
    return parameter_value_to_python(msg)


def describe(desc, value) -> str:
    parts = [TYPES.get(desc.type, f'type {desc.type}')]
    for r in list(desc.integer_range) + list(desc.floating_point_range):
        parts.append(f'range [{r.from_value}, {r.to_value}]')
    parts.append('read-only' if desc.read_only else 'settable at run time')
    text = f'{desc.name} = {value!r}  ({", ".join(parts)})'
    return text + (f'\n    {desc.description}' if desc.description else '')


def coerce(text: str, desc):
    """VALUE as the parameter's type (an integer for a double is taken as one)."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    if desc.type == 3 and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if desc.type == 4 and not isinstance(value, str):
        value = text
    return value


class ParamTool:
    def __init__(self, node, target: str):
        from rclpy.parameter_client import AsyncParameterClient
        self.node, self.target = node, target
        self.client = AsyncParameterClient(node, target)

    def call(self, future, what: str):
        import rclpy
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        if not future.done():
            raise TimeoutError(f'{self.target} did not answer {what}')
        return future.result()

    def descriptors(self, names):
        return self.call(self.client.describe_parameters(names), 'describe_parameters').descriptors

    def values(self, names):
        return [value_of(v) for v in self.call(self.client.get_parameters(names),
                                               'get_parameters').values]


def run(tool: ParamTool, args) -> int:
    if args.action == 'list':
        names = sorted(tool.call(tool.client.list_parameters([], 1), 'list_parameters').result.names)
        names = [n for n in names if n != 'use_sim_time']
        for desc, value in zip(tool.descriptors(names), tool.values(names)):
            print(describe(desc, value))
        return 0
    descs = tool.descriptors([args.name])       # none for a name the node lacks
    desc = descs[0] if descs else None
    if desc is None or desc.type == 0:
        print(f'cml-maze param: error: {tool.target} has no parameter {args.name!r}', file=sys.stderr)
        return 2
    if args.action == 'get':
        print(describe(desc, tool.values([args.name])[0]))
        return 0
    from rclpy.parameter import Parameter
    value = coerce(args.value, desc)
    try:
        param = Parameter(args.name, value=value)
    except TypeError as err:
        print(f'cml-maze param: error: {args.name}: {err}', file=sys.stderr)
        return 2
    result = tool.call(tool.client.set_parameters([param]), 'set_parameters').results[0]
    if not result.successful:
        print(f'cml-maze param: refused: {args.name} = {value!r}: {result.reason}', file=sys.stderr)
        return 2
    print(describe(desc, tool.values([args.name])[0]))
    return 0


def main(argv=None) -> int:
    args = parse_args(argv)
    return run_tool('param', args.node, args.namespace,
                    lambda node, target: _param(node, target, args))


def _param(node, target: str, args) -> int:
    tool = ParamTool(node, target)
    if not tool.client.wait_for_services(timeout_sec=args.wait):
        print(f'cml-maze param: error: no node {target} (is the graph running?)', file=sys.stderr)
        return 2
    return run(tool, args)
