"""The rclpy side of a `cml-maze <tool> NODE ...` client of a running graph (lifecycle,
param): the node name checked, rclpy up with the project's DDS profile, a node of its own,
and the graph node's full name; one line and an exit code for what goes wrong."""
from __future__ import annotations

import sys

from . import dds_profile, topics

NODES = ('maze_sim', 'grid_planner', 'object_planner', 'executive')


def run_tool(tool: str, node_name: str, namespace: str | None, body) -> int:
    """``body(node, target)`` for the graph node ``node_name`` (``target``: its full name
    under ``namespace``, default the topics' namespace), its exit code. An unknown node is
    one line and exit 2, a TimeoutError from ``body`` one line and exit 1; rclpy is shut
    down after."""
    if node_name not in NODES:
        print(f"cml-maze {tool}: error: unknown node {node_name!r}: one of {', '.join(NODES)}",
              file=sys.stderr)
        return 2
    import rclpy
    dds_profile.apply()
    rclpy.init(args=None)
    node = rclpy.create_node(f'cml_maze_{tool}')
    ns = topics.namespace() if namespace is None else namespace
    target = '/' + '/'.join(p for p in (ns.strip('/'), node_name) if p)
    try:
        return body(node, target)
    except TimeoutError as err:
        print(f'cml-maze {tool}: error: {target}: {err}', file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
