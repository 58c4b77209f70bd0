"""ROS message <-> numpy conversion.

The ONLY module that converts between ROS messages and numpy arrays. Nodes ask it for a
topic's full name, type and QoS (``make_publisher`` / ``make_subscription``, from the
topic table in ``topics``, re-exported here) and use the encoders/decoders below, which
validate what they send and receive and raise a clear ``ValueError`` (``MessageError`` or
the core's ``HypervectorError``) on a malformed message.

Arrays travel in ``std_msgs`` *MultiArray messages. The payload goes through numpy
buffers (``array.array.frombytes`` of the numpy buffer out, ``np.array(msg.data)`` over the
buffer protocol in). For d = 1000 the raw copy is ~2 us out and ~0.6 us in (a Python list
costs ~25 us each way); with validation hv_to_int8_msg takes ~8 us and int8_msg_to_hv ~5 us.
``layout.dim`` describes the shape (row-major, ``dim[0].stride`` = total size) and
``layout.data_offset`` carries the request sequence number, never padding (see the header
of topics.yaml).

The standard message types (OccupancyGrid, Path, MarkerArray, PoseStamped) and the
cell <-> map-frame (x, y) convention are in ros_std, re-exported here.

``python -m cml_maze_ros.ros.ros_io --markdown`` prints the topic table of docs/topics.md.
"""
from __future__ import annotations

import array
import functools
import json
import math
import sys
import time
from typing import Mapping, Sequence

import numpy as np

from cml_maze_ros.core.executive_module import SEQ_MAX, next_seq  # noqa: F401  (re-exported)
from cml_maze_ros.core.hdc import validate as _validate_hv
from cml_maze_ros.core.world_module import parse_move_object  # noqa: F401  (re-exported)
from cml_maze_ros.ros.topics import (  # noqa: F401  (re-exported: the nodes' one import)
    EXECUTORS, PACKAGE, PARAMS_RELPATH, TOPICS_RELPATH, TopicSpec, TopicTable, default_params,
    find_params_file, find_share_file, full_name, import_msg_type, load_topics, main,
    input_guard, make_droppable_subscription, make_executor, make_publisher, make_subscription,
    make_watched_publisher, markdown_table,
    msg_type_for, namespace,
    node_topic_name, parse_topics, qos_for, topic_spec)

from cml_maze_ros.ros.ros_std import (  # noqa: F401  (re-exported: standard message types)
    MAP_FRAME, StdMessageError, cell_to_xy, marker_namespaces, markers_to_msg, msg_to_marker_labels,
    msg_to_occupancy, msg_to_path, msg_to_pose_cell, occupancy_to_msg, path_to_msg,
    pose_stamped_to_msg, stamp_of, xy_to_cell)

MOVES = ('E', 'S', 'N', 'W')


class MessageError(ValueError):
    """A message (or a value to be sent) is malformed; the message says how."""


# --------------------------------------------------------------------------------------
# sequence numbers (next_seq: core.executive_module)
# --------------------------------------------------------------------------------------

def msg_seq(msg) -> int:
    """Sequence number of a MultiArray message (its layout.data_offset)."""
    return int(msg.layout.data_offset)


def _check_seq(seq) -> int:
    if isinstance(seq, bool) or not isinstance(seq, (int, np.integer)) or not 0 <= seq <= SEQ_MAX:
        raise MessageError(f'seq must be an integer in [0, {SEQ_MAX}], got {seq!r}')
    return int(seq)


# --------------------------------------------------------------------------------------
# arrays <-> MultiArray messages
# --------------------------------------------------------------------------------------

def _layout(msg, shape, labels, seq):
    from std_msgs.msg import MultiArrayDimension
    dims = []
    stride = math.prod(shape)
    for size, label in zip(shape, labels):
        dims.append(MultiArrayDimension(label=label, size=int(size), stride=stride))
        stride = stride // int(size) if size else 0
    msg.layout.dim = dims
    msg.layout.data_offset = _check_seq(seq)


def _labels_for(shape, labels):
    if labels is None:
        labels = ('d',) if len(shape) == 1 else tuple(f'dim{i}' for i in range(len(shape)))
    labels = (labels,) if isinstance(labels, str) else tuple(labels)
    if len(labels) != len(shape):
        raise MessageError(f'{len(labels)} layout labels {labels} for an array of shape {shape}')
    return labels


def array_to_int8_msg(x, labels: Sequence[str] | str | None = None, *, seq: int = 0,
                      name: str = 'array'):
    """Any integer-valued array (values in [-128, 127]) -> Int8MultiArray, layout = its shape."""
    from std_msgs.msg import Int8MultiArray
    arr = np.asarray(x)
    if arr.ndim == 0 or arr.size == 0:
        raise MessageError(f'{name} must be a non-empty array, got shape {arr.shape}')
    if arr.dtype != np.int8:
        if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool) or np.iscomplexobj(arr):
            raise MessageError(f'{name} must be real numbers, got dtype {arr.dtype}')
        if not np.isfinite(arr.astype(np.float64, copy=False)).all():
            raise MessageError(f'{name} contains NaN or infinite values')
        cast = arr.astype(np.int8)
        if not np.array_equal(cast, arr):
            raise MessageError(f'{name} has values that are not integers in [-128, 127]')
        arr = cast
    msg = Int8MultiArray()
    _layout(msg, arr.shape, _labels_for(arr.shape, labels), seq)
    data = array.array('b')
    data.frombytes(np.ascontiguousarray(arr).reshape(-1))
    msg.data = data
    return msg


def array_to_float_msg(x, labels: Sequence[str] | str | None = None, *, seq: int = 0,
                       name: str = 'array', allow_nonfinite: bool = False):
    """Any real array -> Float32MultiArray (float32), layout = its shape; rejects NaN/inf."""
    from std_msgs.msg import Float32MultiArray
    arr = np.asarray(x)
    if arr.ndim == 0 or arr.size == 0:
        raise MessageError(f'{name} must be a non-empty array, got shape {arr.shape}')
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool) or np.iscomplexobj(arr):
        raise MessageError(f'{name} must be real numbers, got dtype {arr.dtype}')
    if arr.dtype != np.float32:
        wide = arr.astype(np.float64, copy=False)
        finite = np.isfinite(wide)
        if not allow_nonfinite and not finite.all():
            raise MessageError(f'{name} contains NaN or infinite values')
        if np.any(np.abs(wide[finite]) > np.finfo(np.float32).max):
            raise MessageError(f'{name} has values beyond the float32 range')
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    if not allow_nonfinite and not np.isfinite(arr).all():
        raise MessageError(f'{name} contains NaN or infinite values')
    msg = Float32MultiArray()
    _layout(msg, arr.shape, _labels_for(arr.shape, labels), seq)
    data = array.array('f')
    data.frombytes(arr.reshape(-1).view(np.uint8))
    msg.data = data
    return msg


def _msg_array(msg, dtype, shape, labels, name):
    """Decode a MultiArray message into a fresh numpy array, checking layout and shape."""
    arr = np.array(msg.data, dtype=dtype)           # buffer protocol over array.array: a copy
    dims = list(msg.layout.dim)
    if dims:
        msg_shape = tuple(int(dim.size) for dim in dims)
        if math.prod(msg_shape) != arr.size:
            raise MessageError(f'{name}: layout says shape {msg_shape} '
                               f'({math.prod(msg_shape)} values) but data has {arr.size}')
        if labels is not None:
            got = tuple(dim.label for dim in dims)
            if got != tuple(labels):
                raise MessageError(f'{name}: layout labels {got}, expected {tuple(labels)}')
    else:
        msg_shape = (arr.size,)
    if shape is not None:
        shape = tuple(shape)
        if len(shape) != len(msg_shape) or any(
                want is not None and want != got for want, got in zip(shape, msg_shape)):
            raise MessageError(f'{name} has shape {msg_shape}, expected '
                               + str(tuple('any' if s is None else s for s in shape)))
    return arr.reshape(msg_shape)


def int8_msg_to_array(msg, shape: Sequence[int | None] | None = None,
                      labels: Sequence[str] | None = None, *, name: str = 'array') -> np.ndarray:
    """Int8MultiArray -> int8 array of its layout shape (checked against ``shape``/``labels``)."""
    return _msg_array(msg, np.int8, shape, labels, name)


def float_msg_to_array(msg, shape: Sequence[int | None] | None = None,
                       labels: Sequence[str] | None = None, *, name: str = 'array',
                       allow_nonfinite: bool = False) -> np.ndarray:
    """Float32MultiArray -> float32 array of its layout shape; rejects NaN/inf."""
    arr = _msg_array(msg, np.float32, shape, labels, name)
    if not allow_nonfinite and not np.isfinite(arr).all():
        raise MessageError(f'{name} contains NaN or infinite values')
    return arr


def validate_hv(x, d: int | None = None, *, bipolar: bool = True,
                name: str = 'hypervector') -> np.ndarray:
    """The core's validator (cml_maze_ros.core.hdc.validate): 1-D, length d, finite, not all
    zeros, and +-1 when ``bipolar``; raises HypervectorError (a ValueError)."""
    arr = np.asarray(x)
    if d is None:
        d = arr.shape[0] if arr.ndim == 1 else -1
    if bipolar and arr.dtype == np.int8 and arr.shape == (d,) and d > 0:
        # fast path for the common case (|-128| wraps to -128 in int8, so it fails too);
        # anything else goes through the core's validator for its error message
        mag = np.abs(arr)
        if mag.min() == 1 and mag.max() == 1:
            return arr
    return _validate_hv(arr, d, bipolar=bipolar, name=name)


def hv_to_int8_msg(x, d: int | None = None, *, seq: int = 0, bipolar: bool = True,
                   name: str = 'hypervector', label: str = 'd'):
    """Hypervector (length d, bipolar by default) -> Int8MultiArray, dim ['d', d],
    data_offset = seq. Raises ValueError on wrong length, NaN, all zeros, non-bipolar."""
    arr = validate_hv(x, d, bipolar=bipolar, name=name)
    return array_to_int8_msg(arr, (label,), seq=seq, name=name)


def int8_msg_to_hv(msg, d: int | None, *, bipolar: bool = True, name: str = 'hypervector',
                   label: str | None = 'd') -> np.ndarray:
    """Int8MultiArray -> int8 hypervector of length d (a copy); validated like hv_to_int8_msg.

    ``d`` None accepts any length; ``label`` None skips the layout label check.
    """
    arr = int8_msg_to_array(msg, (d,), None if label is None else (label,), name=name)
    return validate_hv(arr, arr.shape[0] if d is None else d, bipolar=bipolar, name=name)


def float_to_msg(x, d: int | None = None, *, seq: int = 0, name: str = 'vector',
                 label: str = 'd', allow_zero: bool = False):
    """Real vector (length d) -> Float32MultiArray, dim [label, d], data_offset = seq.
    Rejects wrong length, NaN/inf and (unless ``allow_zero``) all zeros."""
    arr = np.asarray(x)
    _check_real_vector(arr, d, name, allow_zero)
    return array_to_float_msg(arr, (label,), seq=seq, name=name)


def msg_to_float(msg, d: int | None = None, *, name: str = 'vector', label: str | None = 'd',
                 allow_zero: bool = False) -> np.ndarray:
    """Float32MultiArray -> float32 vector of length d (a copy), validated like float_to_msg."""
    arr = float_msg_to_array(msg, (d,), None if label is None else (label,), name=name)
    _check_real_vector(arr, d, name, allow_zero)
    return arr


def _check_real_vector(arr, d, name, allow_zero):
    if arr.ndim != 1:
        raise MessageError(f'{name} must be 1-D, got shape {arr.shape}')
    if d is not None and arr.shape[0] != d:
        raise MessageError(f'{name} has length {arr.shape[0]}, expected d={d}')
    if arr.size == 0:
        raise MessageError(f'{name} is empty')
    if not allow_zero and not np.any(arr):
        raise MessageError(f'{name} is all zeros')


_LATTICE_NORMS: dict = {}     # id(lattice) -> (lattice, its columns' squared norms)


def lattice_cell(states: np.ndarray, p, tol: float = 1e-3) -> int | None:
    """The column of ``states`` (a (d, cells) lattice, GridCML.P) that ``p`` is, within
    float32 rounding, or None when ``p`` is no cell's state (a grid_target that names no
    cell: forged or corrupted). One mat-vec over the lattice."""
    p = np.asarray(p, dtype=np.float64)
    if p.ndim != 1 or p.shape[0] != states.shape[0]:
        return None
    norms = _LATTICE_NORMS.get(id(states))
    if norms is None or norms[0] is not states:
        norms = _LATTICE_NORMS[id(states)] = (states, np.einsum('ij,ij->j', states, states))
    k = int(np.argmin(norms[1] - 2.0 * (p @ states)))
    if np.abs(states[:, k] - p).max() > tol * (1.0 + np.abs(states[:, k]).max()):
        return None
    return k


def hvs_to_int8_msg(rows, d: int | None = None, *, seq: int = 0, bipolar: bool = True,
                    labels: Sequence[str] = ('query', 'd'), name: str = 'hypervectors'):
    """An (n, d) stack of hypervectors -> one Int8MultiArray, dims [labels[0]: n, labels[1]: d]."""
    stack = np.asarray(rows)
    if stack.ndim != 2:
        raise MessageError(f'{name} must be an (n, d) stack, got shape {stack.shape}')
    d = stack.shape[1] if d is None else d
    for i, row in enumerate(stack):
        validate_hv(row, d, bipolar=bipolar, name=f'{name}[{i}]')
    return array_to_int8_msg(stack, labels, seq=seq, name=name)


def int8_msg_to_hvs(msg, n: int | None, d: int | None, *, bipolar: bool = True,
                    labels: Sequence[str] | None = ('query', 'd'),
                    name: str = 'hypervectors') -> np.ndarray:
    """Int8MultiArray with an (n, d) layout -> (n, d) int8 array, each row validated."""
    stack = int8_msg_to_array(msg, (n, d), labels, name=name)
    for i, row in enumerate(stack):
        validate_hv(row, stack.shape[1], bipolar=bipolar, name=f'{name}[{i}]')
    return stack


def object_query_to_msg(target, current, d: int | None = None, *, seq: int = 0):
    """object_query: (o*, o_t) -> Int8MultiArray, (2, d) layout ['query', 'd'], data_offset = seq."""
    t = validate_hv(target, d, name='object_query target o*')
    c = validate_hv(current, t.shape[0], name='object_query current o_t')
    return array_to_int8_msg(np.stack([t, c]), ('query', 'd'), seq=seq, name='object_query')


def msg_to_object_query(msg, d: int | None) -> tuple[np.ndarray, np.ndarray]:
    """object_query message -> (o*, o_t), both validated bipolar of length d."""
    stack = int8_msg_to_hvs(msg, 2, d, labels=('query', 'd'), name='object_query')
    return stack[0], stack[1]


def map_to_msg(vectors, d: int | None = None, *, seq: int = 0):
    """map: (k, d) bundles (or one (d,) bundle) -> Int8MultiArray, layout ['map', 'd'],
    data_offset = map revision."""
    arr = np.atleast_2d(np.asarray(vectors))
    for i, row in enumerate(arr):
        validate_hv(row, d if d is not None else arr.shape[1], name=f'map[{i}]')
    return array_to_int8_msg(arr, ('map', 'd'), seq=seq, name='map')


def msg_to_map(msg, d: int | None) -> np.ndarray:
    """map message -> (k, d) int8 array of bipolar bundles."""
    return int8_msg_to_hvs(msg, None, d, labels=('map', 'd'), name='map')


def touch_to_msg(touch):
    """Touch sensors [E, S, N, W] (1 = open, 0 = blocked) -> Int8MultiArray, dim ['direction', 4]."""
    arr = np.asarray(touch)
    _check_touch(arr)
    return array_to_int8_msg(arr, ('direction',), name='touch')


def msg_to_touch(msg) -> np.ndarray:
    """touch message -> int8 array [E, S, N, W] of 0/1."""
    arr = int8_msg_to_array(msg, (4,), ('direction',), name='touch')
    _check_touch(arr)
    return arr


def _check_touch(arr):
    """Four values, each 0 or 1 (an array, or the list a JSON message holds). This runs on
    every touch and move_result message: a list is checked in Python, which for four
    values costs a fraction of numpy's per-call set-up."""
    if isinstance(arr, list):
        if len(arr) == 4 and all(v is not True and v is not False and (v == 0 or v == 1)
                                 for v in arr):
            return
        arr = np.asarray(arr)
    if arr.shape != (4,):
        raise MessageError(f'touch must have 4 values [E, S, N, W], got shape {arr.shape}')
    if not ((arr == 0) | (arr == 1)).all():
        raise MessageError(f'touch values must be 0 or 1, got {arr.tolist()}')


# --------------------------------------------------------------------------------------
# strings, JSON, points
# --------------------------------------------------------------------------------------

def text_to_msg(text: str):
    from std_msgs.msg import String
    if not isinstance(text, str):
        raise MessageError(f'expected a str, got {type(text).__name__}')
    return String(data=text)


def msg_to_text(msg) -> str:
    return str(msg.data)


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (set, frozenset, tuple)):
        return list(obj)
    raise TypeError(f'{type(obj).__name__} is not JSON serialisable')


@functools.lru_cache(maxsize=64)
def _required_fields(topic: str) -> tuple[str, ...]:
    return tuple(topic_spec(topic).required_fields())


def _check_fields(obj, topic, direction):
    if topic is None:
        return
    missing = [k for k in _required_fields(topic) if k not in obj]
    if missing:
        raise MessageError(f'{topic} {direction} is missing field(s) {missing}: {obj!r}')


def json_to_msg(obj: Mapping, topic: str | None = None):
    """A dict -> String holding one JSON object (numpy scalars/arrays allowed); with
    ``topic`` the required fields of topics.yaml are checked."""
    if not isinstance(obj, Mapping):
        raise MessageError(f'expected a JSON object (dict), got {type(obj).__name__}')
    _check_fields(obj, topic, 'message')
    try:
        text = json.dumps(obj, default=_json_default, allow_nan=False, separators=(',', ':'))
    except (TypeError, ValueError) as err:
        raise MessageError(f'cannot encode {topic or "message"} as JSON: {err}') from None
    return text_to_msg(text)


def msg_to_json(msg, topic: str | None = None) -> dict:
    """String holding a JSON object -> dict; with ``topic`` checks the required fields."""
    try:
        obj = json.loads(msg.data)
    except ValueError as err:
        raise MessageError(f'{topic or "message"} is not JSON: {err}: {msg.data[:200]!r}') from None
    if not isinstance(obj, dict):
        raise MessageError(f'{topic or "message"} must be a JSON object, got {msg.data[:200]!r}')
    _check_fields(obj, topic, 'message')
    return obj


def move_to_msg(move: str, seq: int, target_seq: int | None = None):
    """move: {"move": "E", "seq": 12[, "target_seq": 3]}."""
    if move not in MOVES:
        raise MessageError(f'move must be one of {MOVES}, got {move!r}')
    obj = {'move': move, 'seq': _check_seq(seq)}
    if target_seq is not None:
        obj['target_seq'] = _check_seq(target_seq)
    return json_to_msg(obj, 'move')


def msg_to_move(msg) -> dict:
    """move message -> dict with 'move' (checked to be E/S/N/W, or null: no move, only
    the action at an arrival) and int 'seq'."""
    obj = msg_to_json(msg, 'move')
    if obj['move'] is not None and obj['move'] not in MOVES:
        raise MessageError(f"move must be one of {MOVES}, got {obj['move']!r}")
    obj['seq'] = _check_seq(obj['seq'])
    return obj


def move_result_to_msg(seq: int, row: int, col: int, touch, accepted: bool,
                       error: str | None = None):
    """move_result: {"seq", "row", "col", "touch": [E, S, N, W], "accepted", "error"}."""
    t = np.asarray(touch)
    _check_touch(t)
    return json_to_msg({'seq': _check_seq(seq), 'row': int(row), 'col': int(col),
                        'touch': t.astype(int).tolist(), 'accepted': bool(accepted),
                        'error': error}, 'move_result')


def msg_to_move_result(msg) -> dict:
    """move_result message -> dict; an optional ``seen`` becomes a (row, col) tuple, an
    optional ``layout_seq`` (the layout the answer follows) is checked to be a seq."""
    obj = msg_to_json(msg, 'move_result')
    _check_touch(obj['touch'] if isinstance(obj['touch'], list) else np.asarray(obj['touch']))
    if obj.get('seen') is not None:
        obj['seen'] = _cell(obj['seen'], 'move_result seen')
    if 'layout_seq' in obj:
        obj['layout_seq'] = _check_seq(obj['layout_seq'])
    return obj


def _cell(value, what: str) -> tuple[int, int]:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)):
        raise MessageError(f'{what} must be [row, col] integers, got {value!r}')
    return int(value[0]), int(value[1])


def leg_to_msg(seq: int, subgoal: str | None, goal: str | None, reached, cell=None):
    """leg: {"seq", "subgoal", "goal", "reached": [letters], "row", "col"} (a Minigrid
    world: what maze_sim needs to act at the arrival of grid_target ``seq``)."""
    obj = {'seq': _check_seq(seq), 'subgoal': subgoal, 'goal': goal,
           'reached': [str(n) for n in reached]}
    if cell is not None:
        obj['row'], obj['col'] = _cell(tuple(int(v) for v in cell), 'leg cell')
    return json_to_msg(obj, 'leg')


def msg_to_leg(msg) -> dict:
    """leg message -> dict (checked: seq, letters or null, a list of reached letters)."""
    obj = msg_to_json(msg, 'leg')
    obj['seq'] = _check_seq(obj['seq'])
    for key in ('subgoal', 'goal'):
        if obj[key] is not None and not isinstance(obj[key], str):
            raise MessageError(f'leg {key} must be a letter or null, got {obj[key]!r}')
    if not isinstance(obj['reached'], list) or not all(isinstance(n, str) for n in obj['reached']):
        raise MessageError(f'leg reached must be a list of letters, got {obj["reached"]!r}')
    if 'row' in obj or 'col' in obj:
        obj['row'], obj['col'] = _cell([obj.get('row'), obj.get('col')], 'leg cell')
    return obj


def status_to_msg(state: str, seq: int, **extra):
    """status: {"state", "seq", "stamp", ...extra}; stamp defaults to time.time()."""
    obj = {'state': str(state), 'seq': int(seq), 'stamp': float(extra.pop('stamp', time.time()))}
    obj.update(extra)
    return json_to_msg(obj, 'status')


def msg_to_status(msg) -> dict:
    return msg_to_json(msg, 'status')


def pose_to_msg(row: int, col: int):
    """pose: PointStamped(point x=col, y=row, z=0) in frame map, stamped now."""
    from geometry_msgs.msg import Point, PointStamped
    msg = PointStamped(point=Point(x=float(col), y=float(row), z=0.0))
    msg.header.frame_id = MAP_FRAME
    now = time.time_ns()
    msg.header.stamp.sec, msg.header.stamp.nanosec = now // 10 ** 9, now % 10 ** 9
    return msg


def msg_to_pose(msg) -> tuple[int, int]:
    """pose message (PointStamped, or a bare Point) -> (row, col) as ints; rejects
    non-integral or non-finite coordinates."""
    point = getattr(msg, 'point', msg)
    row, col = point.y, point.x
    if not (math.isfinite(row) and math.isfinite(col)) or row != int(row) or col != int(col):
        raise MessageError(f'pose must be integral (x=col, y=row), got x={col}, y={row}')
    return int(row), int(col)


def layout_world(layout: Mapping, shape: tuple[int, int] | None = None):
    """A layout dict -> (Maze with its closed doors, C_O's ObjectGraph): the graph the
    layout carries (``graph``: landmarks, edges, lengths), or the line-of-sight graph over
    the world's own ``edges`` (a Minigrid world). Raises ValueError naming what is wrong,
    and with ``shape`` (the grid every node was started with) a maze of another shape."""
    from cml_maze_ros.core.landmarks import ObjectGraph, line_of_sight_graph
    from cml_maze_ros.core.world import parse_maze
    if not isinstance(layout.get('maze'), str):
        raise MessageError(f'layout maze must be the maze text, got {layout.get("maze")!r:.80}')
    maze = parse_maze(layout['maze'].lower(), source='layout')
    if shape is not None and tuple(maze.shape) != tuple(shape):
        raise MessageError(f'layout maze is {maze.shape[0]}x{maze.shape[1]}, the grid '
                           f'{shape[0]}x{shape[1]}')
    for door in layout.get('closed_doors', []):
        maze.close_door(door)
    if isinstance(layout.get('graph'), Mapping):
        return maze, ObjectGraph.from_json(layout['graph'], maze.objects)
    if layout.get('edges') is not None:            # the world's own object graph (Minigrid)
        maze.edges = [(str(a), str(b)) for a, b in layout['edges']]
        if any(n not in maze.objects for e in maze.edges for n in e):
            raise MessageError(f'layout edges name unknown objects: {layout["edges"]}')
    return maze, line_of_sight_graph(maze)


def layout_graph(layout: Mapping, shape: tuple[int, int] | None = None):
    """A layout dict -> (C_O's ObjectGraph, its closed doors, its goal-only nodes: the
    layout's ``goal_only``, objects C_O plans to but never through): see layout_world."""
    maze, graph = layout_world(layout, shape)
    nodes = layout.get('goal_only') or []
    if not isinstance(nodes, list) or any(n not in maze.objects for n in nodes):
        raise MessageError(f'layout goal_only must name objects, got {nodes!r}')
    return graph, set(maze.closed_doors), {str(n) for n in nodes}


def layout_blocked(layout: Mapping, maze) -> set:
    """The layout's ``blocked`` cells (those the touch sensors read as closed besides
    walls and closed doors: objects in the way) as a set of (row, col) in ``maze``."""
    cells = layout.get('blocked') or []
    try:
        out = {(int(r), int(c)) for r, c in cells}
    except (TypeError, ValueError):
        raise MessageError(f'layout blocked must be [row, col] pairs, got {cells!r:.200}') from None
    if any(not maze.in_bounds(*c) for c in out):
        raise MessageError(f'layout blocked has a cell outside the {maze.rows}x{maze.cols} maze')
    return out


def observation_to_msg(obs, seq: int = 0, moves: int = 0):
    """observation: one reading of the sensors (core/belief.py Observation) as JSON:
    {"seq": move seq answered (0: none), "moves", "cell": [r, c], "touch": [E, S, N, W],
    "here": object or null, "seen": [[r, c, free (0/1), object or null], ...]}."""
    from cml_maze_ros.core.explore_log import observation_to_json
    _check_touch(np.asarray(obs.touch))
    return json_to_msg({'seq': int(seq), 'moves': int(moves), **observation_to_json(obs)},
                       'observation')


def msg_to_observation(msg):
    """observation message -> (core Observation, {"seq", "moves"}); MessageError if malformed."""
    from cml_maze_ros.core.explore_log import observation_from_json
    obj = msg_to_json(msg, 'observation')
    try:
        return observation_from_json(obj), {'seq': int(obj['seq']), 'moves': int(obj['moves'])}
    except (TypeError, ValueError, IndexError, KeyError) as err:
        raise MessageError(f'malformed observation: {err}: {msg.data[:200]!r}') from None


_DISCOVERY_KEYS = {'node': ('name', 'cell'), 'edge': ('a', 'b', 'moves', 'weight')}


def discovery_to_msg(event: Mapping):
    """discoveries: one event of the learned C_O (core/explore_log.py RecordingGraph) as JSON."""
    _check_discovery(event)
    return json_to_msg(event, 'discoveries')


def msg_to_discovery(msg) -> dict:
    """discoveries message -> the event dict; MessageError if malformed."""
    event = msg_to_json(msg, 'discoveries')
    _check_discovery(event)
    return event


def _check_discovery(event):
    kind = event.get('kind')
    if kind not in _DISCOVERY_KEYS:
        raise MessageError(f"discovery kind must be 'node' or 'edge', got {kind!r}")
    missing = [k for k in _DISCOVERY_KEYS[kind] if k not in event]
    if missing:
        raise MessageError(f'{kind} discovery is missing field(s) {missing}: {dict(event)!r}')
    if isinstance(event['seq'], bool) or not isinstance(event['seq'], int) or event['seq'] < 1:
        raise MessageError(f'discovery seq must be an integer >= 1, got {event["seq"]!r}')


def discovery_text(event: Mapping) -> str:
    """One line for `cml-maze echo discoveries`."""
    if event['kind'] == 'node':
        what = f'node {event["name"]} at {tuple(event["cell"])}'
        if event.get('replaces'):
            what += f' (was landmark {event["replaces"]})'
    else:
        what = f'edge {event["a"]} -- {event["b"]}: {event["moves"]} moves (length {event["weight"]:g})'
    return (f'discovery {event["seq"]}: {what}; learned C_O {event["nodes"]} nodes, '
            f'{event["edges"]} edges')


if __name__ == '__main__':
    sys.exit(main())
