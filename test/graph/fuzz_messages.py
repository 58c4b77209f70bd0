"""Random and malformed messages for every topic of topics.yaml (test_fuzz).

``malformed(spec)`` makes a message of the topic's type that no node may act on: wrong
shapes and lengths, NaN/inf, values out of range, seqs never sent, cells off the maze,
JSON that is no object or has the wrong types, text that names nothing. It makes no
*valid* message: a well-formed move, pose, touch, policy or door name is an order any
process on the domain may give a graph without authentication (docs/security.md), so
it is in ``forged(spec, world)`` instead, the messages that only authentication stops
(valid content, no or a wrong signature, or a signed message replayed).
"""
from __future__ import annotations

import array
import json
import math

import numpy as np

from cml_maze_ros.ros import ros_io

JUNK = '0123456789!@#$%^&*()_+=[]{};:,.<>?/~| \t\n' + 'ßü漢字🙂'


def _junk_text(rng, n=None) -> str:
    n = int(rng.integers(0, 40)) if n is None else n
    return ''.join(JUNK[int(i)] for i in rng.integers(0, len(JUNK), n))


def _seq(rng) -> int:
    """A seq no node has sent: far in the future, or 0."""
    return int(rng.choice([0, int(rng.integers(10 ** 6, 2 ** 32))]))


def _multiarray(cls, labels, data, seq, lie=False, rng=None):
    from std_msgs.msg import MultiArrayDimension
    msg = cls()
    sizes = [len(data)] if len(labels) == 1 else [1, len(data)]
    if lie:                                              # the layout says another shape
        sizes = [int(s) + int(rng.integers(1, 5)) for s in sizes]
    msg.layout.dim = [MultiArrayDimension(label=str(lab), size=int(s), stride=int(s))
                      for lab, s in zip(labels, sizes)]
    msg.layout.data_offset = int(seq)
    msg.data = data
    return msg


def _int8(rng, spec, d):
    from std_msgs.msg import Int8MultiArray
    labels = [lab for lab, _ in spec.layout]
    kind = int(rng.integers(0, 5))
    n = {0: int(rng.integers(0, 3 * d)), 1: d + 1, 2: d - 1}.get(kind, d)
    if spec.name == 'touch':
        n = int(rng.choice([0, 3, 5, 40])) if kind < 3 else 4
    if spec.name == 'object_query':
        n *= 2
    if kind == 3:                                         # right length, not bipolar / binary
        vals = rng.integers(-128, 128, n)
        vals[0] = int(rng.choice([0, 2, 5, -128]))
    elif kind == 4:                                       # right length, all zeros
        vals = np.zeros(n, dtype=np.int64)
    else:
        vals = rng.choice([-1, 1], n)
    data = array.array('b', vals.astype(np.int8).tobytes())
    if kind == 0 and rng.random() < 0.5:
        labels = [_junk_text(rng, 3) for _ in labels]
    return _multiarray(Int8MultiArray, labels, data, _seq(rng), lie=rng.random() < 0.3, rng=rng)


def _float32(rng, spec, d):
    from std_msgs.msg import Float32MultiArray
    labels = [lab for lab, _ in spec.layout]
    kind = int(rng.integers(0, 4))
    n = {0: int(rng.integers(0, 3 * d)), 1: d + 3}.get(kind, d)
    vals = rng.normal(0, 30, n).astype(np.float32)
    if kind == 2 and n:
        vals[int(rng.integers(0, n))] = float(rng.choice([np.nan, np.inf, -np.inf]))
    # kind 3: the right length, finite, but no cell's state (a random p*)
    return _multiarray(Float32MultiArray, labels, array.array('f', vals.tobytes()),
                       _seq(rng), lie=rng.random() < 0.3, rng=rng)


def _bad_value(rng):
    return rng.choice(np.array([None, 'x', -1, 10 ** 12, 3.5, [], {}, [1, 2, 3], True,
                                'NaN', -(10 ** 9)], dtype=object))


def _json_text(rng, spec) -> str:
    kind = int(rng.integers(0, 6))
    if kind == 0:
        return _junk_text(rng)                            # not JSON
    if kind == 1:
        return json.dumps(rng.choice(np.array([[1, 2], 'str', 7, None], dtype=object)))
    obj = {k: _bad_value(rng) for k in spec.fields}
    if kind == 2:                                         # a required field missing
        obj.pop(next(iter(spec.fields)), None)
    elif kind == 3:                                       # NaN / Infinity literals
        obj[next(iter(spec.fields))] = float(rng.choice([math.nan, math.inf]))
        return json.dumps(obj, default=str)
    elif kind == 4 and {'row', 'col'} <= set(spec.fields):
        obj.update(row=int(rng.integers(-50, -1)), col=int(rng.integers(200, 999)))
    if 'seq' in obj and rng.random() < 0.5:
        obj['seq'] = _seq(rng)
    if spec.name == 'status':
        obj['state'] = rng.choice(np.array([None, 5, [], _junk_text(rng, 5)], dtype=object))
    if spec.name == 'move':
        obj['move'] = rng.choice(np.array(['X', 'EE', 7, [], 'e'], dtype=object))
    return json.dumps(obj, default=str)


def _point(rng):
    from geometry_msgs.msg import Point, PointStamped
    kind = int(rng.integers(0, 3))
    if kind == 0:
        vals = rng.choice([np.nan, np.inf, -np.inf], 2)
    elif kind == 1:
        vals = rng.normal(0, 5, 2) + 0.5                 # not integral
    else:
        vals = rng.integers(1000, 10 ** 6, 2) * rng.choice([-1, 1], 2)   # off the maze
    msg = PointStamped(point=Point(x=float(vals[0]), y=float(vals[1]), z=float(rng.normal())))
    msg.header.frame_id = _junk_text(rng, 4)
    return msg


def _standard(rng, spec):
    """A display type: its defaults, a junk frame and a few junk values."""
    msg = ros_io.import_msg_type(spec.type)()
    if hasattr(msg, 'header'):
        msg.header.frame_id = _junk_text(rng, 5)
    if spec.values == 'occupancy':
        msg.info.width, msg.info.height = int(rng.integers(0, 50)), int(rng.integers(0, 50))
        msg.data = [int(v) for v in rng.integers(-128, 128, int(rng.integers(0, 30)))]
    elif spec.values == 'path':
        from geometry_msgs.msg import PoseStamped
        msg.poses = [PoseStamped() for _ in range(int(rng.integers(0, 5)))]
        for pose in msg.poses:
            pose.pose.position.x = float(rng.choice([np.nan, 1e30, -7.5]))
    elif spec.values == 'pose_stamped':
        msg.pose.position.x = float(rng.choice([np.nan, np.inf, -3.25]))
    return msg


def malformed(spec, rng, d: int = 1000):
    """One random message of ``spec``'s type that no node may act on."""
    if spec.type == 'std_msgs/msg/Int8MultiArray':
        return _int8(rng, spec, d)
    if spec.type == 'std_msgs/msg/Float32MultiArray':
        return _float32(rng, spec, d)
    if spec.type == 'std_msgs/msg/String':
        from std_msgs.msg import String
        if spec.values == 'json':
            return String(data=_json_text(rng, spec))
        words = [_junk_text(rng, int(rng.integers(1, 6))) for _ in range(int(rng.integers(0, 4)))]
        if spec.name == 'move_object' and rng.random() < 0.5:
            words = ['zz', str(int(rng.integers(-99, -1))), str(int(rng.integers(999, 9999)))]
        return String(data=' '.join(words))
    if spec.type == 'geometry_msgs/msg/PointStamped':
        return _point(rng)
    return _standard(rng, spec)


def forged(spec, rng, world: dict):
    """A well-formed message of ``spec`` as a process without the key could send it: a
    valid move, pose, touch, target, subgoal, policy, door edit, layout or status
    (``world``: 'grid' the GridCML, 'symbols' the object symbols, 'doors', 'layout' the
    real layout dict, 'cells' free cells). None where ``malformed`` covers the topic."""
    from std_msgs.msg import String
    name = spec.name
    if name == 'move':
        return ros_io.json_to_msg({'move': str(rng.choice(list('ESNW'))),
                                   'seq': int(rng.integers(1, 60)), 'target_seq': 1,
                                   'session': 'forged'}, 'move')
    if name == 'move_result':
        r, c = world['cells'][int(rng.integers(0, len(world['cells'])))]
        return ros_io.json_to_msg({'seq': int(rng.integers(1, 60)), 'row': r, 'col': c,
                                   'touch': [1, 1, 1, 1], 'accepted': True, 'error': None,
                                   'moves': int(rng.integers(1, 60)), 'heading': None,
                                   'target_seq': 1}, 'move_result')
    if name == 'pose':
        r, c = world['cells'][int(rng.integers(0, len(world['cells'])))]
        return ros_io.pose_to_msg(r, c)
    if name == 'touch':
        return ros_io.touch_to_msg(rng.integers(0, 2, 4))
    if name == 'grid_target':
        r, c = world['cells'][int(rng.integers(0, len(world['cells'])))]
        return ros_io.float_to_msg(world['grid'].state((r, c)), seq=int(rng.integers(1, 60)),
                                   name='grid_target', allow_zero=True)
    if name in ('subgoal', 'object_query', 'policy', 'accepted_policy'):
        sym = world['symbols']
        i, j = rng.integers(0, len(sym), 2)
        if name == 'object_query':
            return ros_io.object_query_to_msg(sym[i], sym[j], seq=int(rng.integers(1, 60)))
        return ros_io.hv_to_int8_msg(sym[i], seq=int(rng.integers(1, 60)))
    if name == 'planner_error':
        return ros_io.json_to_msg({'seq': int(rng.integers(1, 60)), 'error': 'forged'})
    if name in ('close_door', 'open_door'):
        return String(data=str(rng.choice(world['doors'])))
    if name == 'policy_names':
        return String(data=str(rng.choice(['k t h', 't', 'h k'])))
    if name == 'move_object':
        r, c = world['cells'][int(rng.integers(0, len(world['cells'])))]
        return String(data=f'k {r} {c}')
    if name == 'layout':
        layout = dict(world['layout'])
        layout['seq'] = int(layout['seq']) + int(rng.integers(1, 9))
        layout['closed_doors'] = list(world['doors'][:1])
        return ros_io.json_to_msg(layout)
    if name == 'status':
        return ros_io.status_to_msg(str(rng.choice(['complete', 'failed'])), 99)
    return None
