"""`cml-maze run "k t h"`: run a policy through the executive's RunPolicy action and show
its progress over the goals; Ctrl-C cancels it (the robot stops where it is).

Exit codes: 0 every goal reached; 1 the goal failed, was canceled or preempted, or the
executive went away; 2 bad input (no names, a goal the executive refused: the reason is
printed) or no action server; 130 after Ctrl-C (the goal canceled).

A goal does not survive its server: when the executive is killed mid-goal, the respawned
one resumes the run from its state file (as it does for a policy from the topics) with no
goal attached. This client then follows the resumed run on ``status_msg`` to its end.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time

import numpy as np

from . import dds_profile, interface_msgs, ros_io
from .action_server import ACTION_NAME, STATUS_TOPIC

OUTCOMES = {4: 'succeeded', 5: 'canceled', 6: 'aborted'}


def parse_args(argv):
    p = argparse.ArgumentParser(prog='cml-maze run', description=__doc__.split('\n\n')[0])
    p.add_argument('names', nargs='*', help='goal objects in order, e.g. k t h (or one quoted string)')
    p.add_argument('--hv', help='a .npy file holding a bipolar policy hypervector instead')
    p.add_argument('--namespace', default=None, help='graph namespace (default /cml_maze)')
    p.add_argument('--wait', type=float, default=15.0,
                   help='seconds to wait for the action server (default 15)')
    p.add_argument('--timeout', type=float, default=0.0,
                   help='cancel the goal after this many seconds (default 0: no limit)')
    p.add_argument('--json', action='store_true', help='print the result as one JSON line')
    args = p.parse_args(argv)
    if bool(args.names) == bool(args.hv):
        p.error('give the goal names or --hv FILE.npy (one of them)')
    return args


class Progress:
    """One line per change of goal or subgoal (redrawn in place on a terminal)."""

    def __init__(self, stream=sys.stderr):
        self.stream, self.last, self.fed = stream, None, None
        self.tty = stream.isatty()

    def show(self, fb: dict):
        total = max(1, fb['goals_total'])
        done = len(fb['goals_completed'])
        bar = '#' * done + '-' * max(0, total - done)
        left = f"  ~{fb['moves_remaining']} moves left" if fb['moves_remaining'] >= 0 else ''
        line = (f"[{bar}] {done}/{fb['goals_total']} goals  moves {fb['moves']}  "
                f"goal {fb['goal'] or '-'}  subgoal {fb['subgoal'] or '-'}{left}")
        key = (done, fb['goal'], fb['subgoal'])
        self.fed = fb
        if self.tty:
            self.stream.write('\r' + line.ljust(79)[:200])
            self.stream.flush()
        elif key != self.last:
            print(line, file=self.stream)
        self.last = key

    def end(self, result: dict | None = None):
        """The last line: the result's goals and moves over the goals of the feedback."""
        if result is not None and self.fed is not None:
            self.show(dict(self.fed, goals_completed=result['goals_reached'], goal='',
                           subgoal='', moves=result['moves'],
                           moves_remaining=0 if result['success'] else -1))
        if self.tty and self.last is not None:
            self.stream.write('\n')


class RunClient:
    """The action client with the status it watches for a refusal's reason or a
    respawned executive."""

    def __init__(self, node, namespace=None):
        from rclpy.action import ActionClient
        self.node = node
        self.action = ActionClient(node, interface_msgs.run_policy_type(),
                                   interface_msgs.full_name(ACTION_NAME, namespace))
        self.statuses: list = []
        node.create_subscription(interface_msgs.status_type(),
                                 interface_msgs.full_name(STATUS_TOPIC, namespace),
                                 self.statuses.append, ros_io.qos_for('status'))

    def spin_until(self, done, timeout=None, stop=None):
        import rclpy
        deadline = None if timeout is None else time.monotonic() + timeout
        while not done():
            if stop is not None and stop():
                return False
            if deadline is not None and time.monotonic() >= deadline:
                return False
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return True

    def refusal(self, since: int) -> str:
        """The reason the executive gave for refusing a goal (status input_rejected)."""
        self.spin_until(lambda: any(s.state == 'input_rejected' for s in self.statuses[since:]),
                        timeout=2.0)
        for status in self.statuses[since:]:
            if status.state == 'input_rejected':
                return status.message
        return 'the executive refused the goal'


def follow_resumed(client: RunClient, start_moves: int, since: int) -> dict:
    """The executive went away mid-goal: follow the resumed run on status_msg to its end."""
    print('run: the executive restarted mid-goal; the goal is lost with it, the resumed run '
          'goes on: following it on status', file=sys.stderr)
    ends = ('complete', 'failed', 'canceled')
    client.spin_until(lambda: any(s.state in ends for s in client.statuses[since:]))
    last = next(s for s in client.statuses[since:] if s.state in ends)
    return {'success': last.state == 'complete', 'goals_reached': list(last.goals_completed),
            'moves': int(last.moves) - start_moves, 'optimal_moves': -1,
            'reason': '' if last.state == 'complete' else (last.message or last.state),
            'outcome': 'resumed ' + last.state}


def run_goal(client: RunClient, goal, args, interrupted) -> tuple[int, dict | None]:
    progress = Progress()
    since = len(client.statuses)
    sent = client.action.send_goal_async(
        goal, feedback_callback=lambda m: progress.show(interface_msgs.msg_to_feedback(m.feedback)))
    client.spin_until(sent.done)
    handle = sent.result()
    if not handle.accepted:
        print(f'cml-maze run: error: goal refused: {client.refusal(since)}', file=sys.stderr)
        return 2, None
    result = handle.get_result_async()
    started = time.monotonic()
    gone = None
    canceled = False
    while not result.done():
        client.spin_until(result.done, timeout=0.2)
        expired = args.timeout > 0 and time.monotonic() - started > args.timeout
        if (interrupted or expired) and not canceled:
            canceled = True
            handle.cancel_goal_async()
        if any(s.state == 'resumed' for s in client.statuses[since:]):
            gone = gone or time.monotonic()
        if gone is not None and not result.done():
            progress.end()
            accepted = [s for s in client.statuses[since:] if s.state == 'policy_accepted']
            start = int(accepted[0].moves) if accepted else 0
            out = follow_resumed(client, start, len(client.statuses))
            return (0 if out['success'] else 1), out
    wrapped = result.result()
    out = interface_msgs.msg_to_result(wrapped.result)
    out['outcome'] = OUTCOMES.get(wrapped.status, str(wrapped.status))
    progress.end(out)
    if interrupted:
        return 130, out
    return (0 if out['success'] else 1), out


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if args.hv:
            goal = interface_msgs.goal_to_msg('', np.load(args.hv).ravel())
        else:
            goal = interface_msgs.goal_to_msg(' '.join(args.names))
    except (OSError, ValueError) as err:
        print(f'cml-maze run: error: {err}', file=sys.stderr)
        return 2
    import rclpy
    dds_profile.apply()
    rclpy.init(args=None)
    node = rclpy.create_node('cml_maze_run')
    interrupted: list = []
    signal.signal(signal.SIGINT, lambda *_: interrupted.append(1))
    try:
        client = RunClient(node, args.namespace)
        name = interface_msgs.full_name(ACTION_NAME, args.namespace)
        if not client.action.wait_for_server(timeout_sec=args.wait):
            print(f'cml-maze run: error: no RunPolicy action server at {name} '
                  f'(is the graph running?)', file=sys.stderr)
            return 2
        code, out = run_goal(client, goal, args, interrupted)
        if out is not None:
            if args.json:
                print(json.dumps(out))
            else:
                print(f"{out['outcome']}: goals reached {' '.join(out['goals_reached']) or '-'}, "
                      f"{out['moves']} moves (optimal {out['optimal_moves']})"
                      + (f"; {out['reason']}" if out['reason'] else ''))
        return code
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
