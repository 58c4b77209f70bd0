"""The standard ROS message types of the graph (RViz2, Foxglove, rosbag2 can show them).

Converts the world, the robot's path and the objects to ``nav_msgs/OccupancyGrid``,
``nav_msgs/Path``, ``visualization_msgs/MarkerArray`` and ``geometry_msgs/PoseStamped``,
and back (for tests and tools). Part of ros_io, which re-exports every name here.

The cell <-> (x, y) convention, the one used by every map-frame topic: frame ``map``, one
cell is ``resolution`` metres, x grows with the column (east), y grows upwards (north), so
the maze looks in RViz2 and Foxglove as its text reads (row 0 on top)::

    x = (col + 0.5) * resolution          y = (rows - row - 0.5) * resolution

and a cell centre maps back with ``xy_to_cell``. The OccupancyGrid's origin is (0, 0), its
cell (i, j) (i = y index, j = x index) is maze cell (rows - 1 - i, j): walls and closed
doors 100, everything else 0. (The older ``pose`` topic, a plain Point, keeps cell indices:
x = column, y = row.)
"""
from __future__ import annotations

import array
import math
from typing import Iterable, Mapping, Sequence

import numpy as np

MAP_FRAME = 'map'
OCCUPIED, FREE = 100, 0

# Marker colours (r, g, b, a)
_GOAL_RGBA = (1.0, 0.15, 0.15, 1.0)
_SUBGOAL_RGBA = (1.0, 0.6, 0.0, 1.0)
_OBJECT_RGBA = (0.2, 0.45, 1.0, 0.9)
_LANDMARK_RGBA = (0.6, 0.6, 0.6, 0.8)
_DOOR_RGBA = (0.55, 0.0, 0.0, 0.9)
_TEXT_RGBA = (1.0, 1.0, 1.0, 1.0)


class StdMessageError(ValueError):
    """A standard message does not describe a maze the way this package writes it."""


# --------------------------------------------------------------------------------------
# the convention
# --------------------------------------------------------------------------------------

def cell_to_xy(cell, rows: int, resolution: float = 1.0) -> tuple[float, float]:
    """Map-frame (x, y) in metres of the centre of ``cell`` = (row, col)."""
    row, col = cell
    return (col + 0.5) * resolution, (rows - row - 0.5) * resolution


def xy_to_cell(x: float, y: float, rows: int, resolution: float = 1.0) -> tuple[int, int]:
    """The cell (row, col) that contains the map-frame point (x, y)."""
    if not (math.isfinite(x) and math.isfinite(y)) or resolution <= 0:
        raise StdMessageError(f'not a map point: x={x}, y={y}, resolution={resolution}')
    return rows - 1 - int(math.floor(y / resolution)), int(math.floor(x / resolution))


def stamp_of(seconds: float):
    """builtin_interfaces/Time for a time in seconds (since the epoch)."""
    from builtin_interfaces.msg import Time
    sec = int(math.floor(seconds))
    return Time(sec=sec, nanosec=min(int(round((seconds - sec) * 1e9)), 999_999_999))


def _header(stamp):
    from std_msgs.msg import Header
    return Header(stamp=stamp, frame_id=MAP_FRAME)


def _pose(cell, rows, resolution, z: float = 0.0):
    from geometry_msgs.msg import Pose
    pose = Pose()
    pose.position.x, pose.position.y = cell_to_xy(cell, rows, resolution)
    pose.position.z = float(z)
    pose.orientation.w = 1.0
    return pose


# --------------------------------------------------------------------------------------
# occupancy
# --------------------------------------------------------------------------------------

def occupancy_to_msg(maze, stamp, resolution: float = 1.0):
    """The maze as a nav_msgs/OccupancyGrid: walls and closed doors 100, free 0."""
    from nav_msgs.msg import OccupancyGrid
    occupied = np.array(maze.walls, dtype=bool)
    for door in maze.closed_doors:
        occupied[maze.objects[door]] = True
    msg = OccupancyGrid(header=_header(stamp))
    msg.info.map_load_time = stamp
    msg.info.resolution = float(resolution)
    msg.info.width, msg.info.height = int(maze.cols), int(maze.rows)
    msg.info.origin.orientation.w = 1.0
    values = np.where(occupied[::-1], OCCUPIED, FREE).astype(np.int8)   # y up: last row first
    msg.data = array.array('b', values.ravel().tobytes())
    return msg


def msg_to_occupancy(msg) -> np.ndarray:
    """OccupancyGrid -> (rows, cols) bool array, True = occupied, row 0 on top."""
    rows, cols = int(msg.info.height), int(msg.info.width)
    data = np.array(msg.data, dtype=np.int8)
    if data.size != rows * cols:
        raise StdMessageError(f'occupancy has {data.size} cells for {rows} x {cols}')
    return (data.reshape(rows, cols) >= 50)[::-1].copy()


# --------------------------------------------------------------------------------------
# poses and paths
# --------------------------------------------------------------------------------------

def pose_stamped_to_msg(cell, rows: int, stamp, resolution: float = 1.0):
    """The robot at ``cell`` as a geometry_msgs/PoseStamped in the map frame."""
    from geometry_msgs.msg import PoseStamped
    return PoseStamped(header=_header(stamp), pose=_pose(cell, rows, resolution))


def msg_to_pose_cell(msg, rows: int, resolution: float = 1.0) -> tuple[int, int]:
    """PoseStamped (or Pose) -> the cell it stands in."""
    pose = getattr(msg, 'pose', msg)
    return xy_to_cell(pose.position.x, pose.position.y, rows, resolution)


def path_to_msg(cells: Sequence, rows: int, stamp, resolution: float = 1.0,
                stamps: Sequence | None = None):
    """Cells in order as a nav_msgs/Path; ``stamps`` (Time per cell) default to ``stamp``."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    msg = Path(header=_header(stamp))
    msg.poses = [PoseStamped(header=_header(stamp if stamps is None else stamps[i]),
                             pose=_pose(cell, rows, resolution))
                 for i, cell in enumerate(cells)]
    return msg


def msg_to_path(msg, rows: int, resolution: float = 1.0) -> list[tuple[int, int]]:
    """nav_msgs/Path -> its cells in order."""
    return [msg_to_pose_cell(p, rows, resolution) for p in msg.poses]


# --------------------------------------------------------------------------------------
# markers
# --------------------------------------------------------------------------------------

def _marker(ns, mid, kind, cell, rows, resolution, stamp, scale, rgba, z=0.0, text=''):
    from visualization_msgs.msg import Marker
    m = Marker(header=_header(stamp), ns=ns, id=int(mid), type=kind, action=Marker.ADD)
    m.pose = _pose(cell, rows, resolution, z * resolution)
    m.scale.x, m.scale.y, m.scale.z = (float(s) * resolution for s in scale)
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    m.text = text
    return m


def markers_to_msg(objects: Mapping[str, Sequence[int]], rows: int, stamp, *,
                   landmarks: Mapping[str, Sequence[int]] = (), doors: Iterable[str] = (),
                   closed_doors: Iterable[str] = (), goal: str | None = None,
                   subgoal: str | None = None, resolution: float = 1.0):
    """Every object and landmark as a marker with a text label (text = its name), in one
    namespace per kind (objects, doors, closed_doors, landmarks); the goal and the subgoal
    highlighted by a disc under them (namespaces goal, subgoal), so a viewer can toggle
    each. The first marker deletes the previous set."""
    from visualization_msgs.msg import Marker, MarkerArray
    out = MarkerArray()
    out.markers.append(Marker(header=_header(stamp), action=Marker.DELETEALL))
    closed, doors = set(closed_doors), set(doors)
    nodes = [(n, c, 'closed_doors' if n in closed else 'doors' if n in doors else 'objects')
             for n, c in objects.items()] + [(n, c, 'landmarks') for n, c in dict(landmarks).items()]
    for i, (name, cell, kind) in enumerate(nodes):
        shape, scale, rgba, z = {
            'objects': (Marker.CYLINDER, (0.6, 0.6, 0.4), _OBJECT_RGBA, 0.2),
            'doors': (Marker.CUBE, (0.5, 0.5, 0.15), _OBJECT_RGBA, 0.08),
            'closed_doors': (Marker.CUBE, (1.0, 1.0, 1.0), _DOOR_RGBA, 0.5),
            'landmarks': (Marker.SPHERE, (0.35, 0.35, 0.35), _LANDMARK_RGBA, 0.2)}[kind]
        out.markers.append(_marker(kind, i, shape, cell, rows, resolution, stamp, scale, rgba, z))
        out.markers.append(_marker('labels', i, Marker.TEXT_VIEW_FACING, cell, rows, resolution,
                                   stamp, (0.0, 0.0, 0.5), _TEXT_RGBA, z=1.0, text=name))
    cells = {n: c for n, c, _k in nodes}
    for ns, name, rgba in (('goal', goal, _GOAL_RGBA), ('subgoal', subgoal, _SUBGOAL_RGBA)):
        if name in cells:
            out.markers.append(_marker(ns, 0, Marker.CYLINDER, cells[name], rows, resolution,
                                       stamp, (0.95, 0.95, 0.05), rgba, z=0.03))
    return out


def msg_to_marker_labels(msg) -> dict[str, tuple[float, float]]:
    """MarkerArray -> {label text: (x, y)} of its text markers."""
    from visualization_msgs.msg import Marker
    return {m.text: (m.pose.position.x, m.pose.position.y) for m in msg.markers
            if m.type == Marker.TEXT_VIEW_FACING and m.action == Marker.ADD}


def marker_namespaces(msg) -> dict[str, list[tuple[float, float]]]:
    """MarkerArray -> {namespace: [(x, y), ...]} of its shapes (labels left out)."""
    from visualization_msgs.msg import Marker
    out: dict[str, list] = {}
    for m in msg.markers:
        if m.action == Marker.ADD and m.type != Marker.TEXT_VIEW_FACING:
            out.setdefault(m.ns, []).append((m.pose.position.x, m.pose.position.y))
    return out
