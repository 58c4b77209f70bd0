"""`cml-maze lifecycle NODE [get_state|configure|activate|deactivate|cleanup|shutdown]`: a
running node's lifecycle state, or one transition, over its standard lifecycle services
(``<node>/get_state``, ``<node>/change_state``), as `ros2 lifecycle` does.

A transition the node's current state does not allow is refused (exit 2) and the node is
left as it was; `get_state` (the default) prints the state and the transitions it allows.
"""
from __future__ import annotations

import argparse
import sys

from .lifecycle import TRANSITIONS
from .tool_node import NODES, run_tool


def parse_args(argv):
    p = argparse.ArgumentParser(prog='cml-maze lifecycle', description=__doc__.split('\n\n')[0])
    p.add_argument('node', help=f"a node of the graph: {', '.join(NODES)}")
    p.add_argument('action', nargs='?', default='get_state', choices=('get_state',) + TRANSITIONS)
    p.add_argument('--namespace', default=None, help='graph namespace (default /cml_maze)')
    p.add_argument('--wait', type=float, default=10.0, help='seconds to wait for the node')
    return p.parse_args(argv)


def call(node, client, request, what, tries: int = 4):
    """The service's answer; asked again when it is lost (a client that has just matched
    a service may send before the answer's way back is matched too)."""
    import rclpy
    for _ in range(tries):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=2.5)
        if future.done() and future.result() is not None:
            return future.result()
        client.remove_pending_request(future)
    raise TimeoutError(f'no answer to {what}')


def main(argv=None) -> int:
    args = parse_args(argv)
    return run_tool('lifecycle', args.node, args.namespace,
                    lambda node, target: _lifecycle(node, target, args))


def _lifecycle(node, target: str, args) -> int:
    """get_state, or the one transition asked for, of the managed node ``target``."""
    from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
    get = node.create_client(GetState, f'{target}/get_state')
    if not get.wait_for_service(timeout_sec=args.wait):
        print(f'cml-maze lifecycle: error: no managed node {target} (is the graph running?)',
              file=sys.stderr)
        return 2
    avail = node.create_client(GetAvailableTransitions, f'{target}/get_available_transitions')
    avail.wait_for_service(timeout_sec=args.wait)
    state = call(node, get, GetState.Request(), 'get_state').current_state.label
    allowed = [t.transition for t in call(node, avail, GetAvailableTransitions.Request(),
                                           'get_available_transitions').available_transitions]
    if args.action == 'get_state':
        print(f"{args.node}: {state} (allows: {', '.join(t.label for t in allowed) or '-'})")
        return 0
    chosen = next((t for t in allowed if t.label == args.action), None)
    if chosen is None:
        print(f"cml-maze lifecycle: refused: {args.node} is {state}: {args.action} is not "
              f"allowed from there (allowed: {', '.join(t.label for t in allowed) or '-'})",
              file=sys.stderr)
        return 2
    change = node.create_client(ChangeState, f'{target}/change_state')
    change.wait_for_service(timeout_sec=args.wait)
    request = ChangeState.Request()
    request.transition.id = chosen.id
    try:
        success = call(node, change, request, 'change_state', tries=1).success
    except TimeoutError:                      # the answer lost: the state tells
        success = None
    after = call(node, get, GetState.Request(), 'get_state').current_state.label
    if success is None:
        success = after != state
    state = after
    if not success:
        print(f'cml-maze lifecycle: {args.node}: {args.action} failed; now {state}',
              file=sys.stderr)
        return 1
    print(f'{args.node}: {state}')
    return 0
