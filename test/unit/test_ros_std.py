"""The standard message types and the cell <-> map-frame convention (no graph)."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from cml_maze_ros.ros import ros_io
from cml_maze_ros.core.kinds import generate_maze
from cml_maze_ros.core.world import generate_paper_maze
from cml_maze_ros.ros.recording import msgdef_text

STAMP = ros_io.stamp_of(1.7e9 + 0.125)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 60), st.integers(1, 60), st.data(),
       st.sampled_from([0.05, 0.5, 1.0, 2.0]))
def test_cell_and_map_point_round_trip(rows, cols, data, res):
    cell = (data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1)))
    x, y = ros_io.cell_to_xy(cell, rows, res)
    assert 0 < x < cols * res and 0 < y < rows * res
    assert ros_io.xy_to_cell(x, y, rows, res) == cell
    # row 0 is on top (largest y), column 0 on the left (smallest x)
    assert ros_io.cell_to_xy((0, 0), rows, res)[1] >= y


def test_occupancy_is_the_maze_with_closed_doors_occupied():
    maze = generate_paper_maze(7)
    door = maze.doors[0]
    maze.close_door(door)
    msg = ros_io.occupancy_to_msg(maze, STAMP, 0.5)
    assert (msg.info.width, msg.info.height, msg.info.resolution) == (maze.cols, maze.rows, 0.5)
    assert msg.header.frame_id == 'map' and set(np.unique(np.array(msg.data))) <= {0, 100}
    occupied = ros_io.msg_to_occupancy(msg)
    expected = maze.walls.copy()
    expected[maze.objects[door]] = True
    assert (occupied == expected).all()
    # the grid's first row is the maze's bottom row (y up)
    assert list(np.array(msg.data[:maze.cols]) == 100) == list(maze.walls[-1])


def test_path_and_pose_round_trip_on_a_walk():
    maze = generate_maze('labyrinth', 11, 21, 2)
    cells = [maze.objects['h']]
    for _ in range(30):
        nxt = [n for n in maze.neighbours(cells[-1]) if n not in cells]
        if not nxt:
            break
        cells.append(nxt[0])
    msg = ros_io.path_to_msg(cells, maze.rows, STAMP, 2.0,
                             stamps=[ros_io.stamp_of(1.7e9 + i) for i in range(len(cells))])
    assert ros_io.msg_to_path(msg, maze.rows, 2.0) == cells
    assert [p.header.stamp.sec for p in msg.poses] == [int(1.7e9) + i for i in range(len(cells))]
    pose = ros_io.pose_stamped_to_msg(cells[-1], maze.rows, STAMP)
    assert ros_io.msg_to_pose_cell(pose, maze.rows) == cells[-1] and pose.header.stamp == STAMP


def test_markers_label_every_node_and_highlight_goal_subgoal_and_closed_doors():
    maze = generate_paper_maze(2)
    landmarks = {'lm3_4': (3, 4)}
    closed, sub = maze.doors[0], maze.doors[1]
    msg = ros_io.markers_to_msg(maze.objects, maze.rows, STAMP, landmarks=landmarks,
                                doors=maze.doors, closed_doors=[closed], goal='k', subgoal=sub)
    assert msg.markers[0].action == 3                       # DELETEALL first
    labels = ros_io.msg_to_marker_labels(msg)               # text = the name
    assert set(labels) == set(maze.objects) | set(landmarks)
    for name, xy in labels.items():
        assert ros_io.xy_to_cell(*xy, maze.rows) == maze.objects.get(name, landmarks.get(name))
    ns = ros_io.marker_namespaces(msg)
    at = {k: [ros_io.xy_to_cell(x, y, maze.rows) for x, y in v] for k, v in ns.items()}
    assert at['goal'] == [maze.objects['k']] and at['subgoal'] == [maze.objects[sub]]
    assert at['closed_doors'] == [maze.objects[closed]]
    assert at['landmarks'] == [(3, 4)] and len(at['doors']) == len(maze.doors) - 1
    assert len(at['objects']) == len(maze.objects) - len(maze.doors)


def test_schemas_carry_every_dependency_once():
    text = msgdef_text('visualization_msgs/msg/MarkerArray')
    deps = [ln[5:] for ln in text.splitlines() if ln.startswith('MSG: ')]
    assert len(deps) == len(set(deps))
    for needed in ('visualization_msgs/msg/Marker', 'std_msgs/msg/Header',
                   'builtin_interfaces/msg/Time', 'geometry_msgs/msg/Pose'):
        assert needed in deps
    assert not text.startswith('MSG:') and '=' * 80 in text
