"""The graph's nodes in one process (``cml-maze launch --compose``): each node is the same
managed node as in its own process (its parameters, state file, lifecycle services and
topics), all four on one executor. Messages between them still go over DDS (in one
participant, which Fast DDS delivers within the process).

    python -m cml_maze_ros.ros.nodes.composed maze_sim,grid_planner,object_planner,executive \\
        --ros-args --params-file config/params.yaml -r __ns:=/cml_maze

The process restarts as a whole: a respawn brings all of them back from their state files,
as a SIGKILL of every node at once would."""
from __future__ import annotations

import importlib
import sys

from .common import spin_nodes

NODE_CLASSES = {'maze_sim': 'MazeSim', 'grid_planner': 'GridPlanner',
                'object_planner': 'ObjectPlannerNode', 'executive': 'ExecutiveNode'}


def node_classes(names: str) -> list:
    """The node classes of ``names`` (comma-separated node names). ValueError names an
    unknown node."""
    out = []
    for name in (n.strip() for n in names.split(',') if n.strip()):
        if name not in NODE_CLASSES:
            raise ValueError(f'unknown node {name!r}: expected some of {", ".join(NODE_CLASSES)}')
        module = importlib.import_module(f'{__package__}.{name}')
        out.append(getattr(module, NODE_CLASSES[name]))
    if not out:
        raise ValueError('no node to run: name some of ' + ', '.join(NODE_CLASSES))
    return out


def main(argv=None):
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1].startswith('-'):
        print('usage: composed NODE[,NODE...] [--ros-args ...]', file=sys.stderr)
        return 2
    try:
        classes = node_classes(argv[1])
    except ValueError as err:
        print(f'composed: error: {err}', file=sys.stderr)
        return 2
    return spin_nodes(classes, [argv[0]] + argv[2:])


if __name__ == '__main__':
    raise SystemExit(main())
