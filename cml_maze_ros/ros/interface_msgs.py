"""Conversions for the project's own interfaces (cml_maze_interfaces: the RunPolicy action,
the Status message) and the standard services (nav_msgs GetMap / GetPlan), beside ros_io's
topics: plain values in, messages out, and back. Map-frame poses follow ros_std."""
from __future__ import annotations

import json
import time

import numpy as np

from . import ros_std, topics


def full_name(name: str, namespace: str | None = None) -> str:
    """The absolute name of an action, service or typed topic of the graph (under
    ``namespace``, default topics.yaml's /cml_maze)."""
    ns = topics.namespace() if namespace is None else namespace
    return '/' + '/'.join(p for p in (ns.strip('/'), name) if p)


def run_policy_type():
    from cml_maze_interfaces.action import RunPolicy
    return RunPolicy


def status_type():
    from cml_maze_interfaces.msg import Status
    return Status


def goal_to_args(goal) -> tuple[str, np.ndarray]:
    """A RunPolicy goal -> (policy names text, policy_hv values)."""
    return str(goal.policy), np.asarray(goal.policy_hv, dtype=float)


def goal_to_msg(policy: str = '', policy_hv=()):
    hv = [int(v) for v in np.asarray(policy_hv, dtype=int).ravel()]
    return run_policy_type().Goal(policy=str(policy), policy_hv=hv)


def feedback_to_msg(fb: dict, rows: int, resolution: float = 1.0):
    msg = run_policy_type().Feedback(
        goal=str(fb['goal']), subgoal=str(fb['subgoal']),
        goals_completed=[str(g) for g in fb['goals_completed']],
        goals_total=int(fb['goals_total']), moves=int(fb['moves']), row=int(fb['row']),
        col=int(fb['col']), moves_remaining=int(fb['moves_remaining']), state=str(fb['state']))
    if fb['row'] >= 0:
        msg.pose = ros_std.pose_stamped_to_msg((fb['row'], fb['col']), rows,
                                               ros_std.stamp_of(time.time()), resolution)
    return msg


def result_to_msg(res: dict):
    return run_policy_type().Result(
        success=bool(res['success']), goals_reached=[str(g) for g in res['goals_reached']],
        moves=int(res['moves']), optimal_moves=int(res['optimal_moves']),
        reason=str(res['reason']))


def msg_to_result(msg) -> dict:
    return {'success': bool(msg.success), 'goals_reached': list(msg.goals_reached),
            'moves': int(msg.moves), 'optimal_moves': int(msg.optimal_moves),
            'reason': str(msg.reason)}


def msg_to_feedback(msg) -> dict:
    return {'goal': msg.goal, 'subgoal': msg.subgoal,
            'goals_completed': list(msg.goals_completed), 'goals_total': int(msg.goals_total),
            'moves': int(msg.moves), 'row': int(msg.row), 'col': int(msg.col),
            'moves_remaining': int(msg.moves_remaining), 'state': msg.state}


def status_to_typed_msg(state: str, seq: int, extra: dict):
    """The executive's status event as a cml_maze_interfaces/Status (its JSON in ``json``)."""
    obj = {'state': str(state), 'seq': int(seq), 'stamp': time.time(), **extra}
    goal, subgoal = extra.get('goal'), extra.get('subgoal')
    return status_type()(
        seq=int(seq) & 0xFFFFFFFF, state=str(state), run=str(extra.get('run') or ''),
        goal='' if goal is None else str(goal), subgoal='' if subgoal is None else str(subgoal),
        goals_completed=[str(g) for g in extra.get('goals_completed') or []],
        moves=int(extra.get('moves') or 0), row=int(extra.get('row', -1)),
        col=int(extra.get('col', -1)),
        message=str(extra.get('message') or extra.get('error') or ''),
        json=json.dumps(obj, default=str))


def map_response(maze, stamp, resolution: float, response):
    """GetMap's answer: the occupancy as map_server serves it (frame map)."""
    response.map = ros_std.occupancy_to_msg(maze, stamp, resolution)
    return response


def plan_request_cells(request, rows: int, resolution: float) -> tuple:
    """GetPlan's start and goal poses (frame map, or none) -> their cells; ValueError."""
    for name, pose in (('start', request.start), ('goal', request.goal)):
        frame = pose.header.frame_id
        if frame and frame != ros_std.MAP_FRAME:
            raise ValueError(f'{name} pose is in frame {frame!r}: only {ros_std.MAP_FRAME!r}')
    try:
        return (ros_std.msg_to_pose_cell(request.start, rows, resolution),
                ros_std.msg_to_pose_cell(request.goal, rows, resolution))
    except ros_std.StdMessageError as err:
        raise ValueError(str(err)) from None


def plan_response(cells, rows: int, stamp, resolution: float, response):
    response.plan = ros_std.path_to_msg(cells, rows, stamp, resolution)
    return response
