"""Node callbacks called directly, in the orders DDS may deliver them (real rclpy node
objects in this process, no spinning): the races a full run hits only now and then."""
from __future__ import annotations

import pytest

from cml_maze_ros.ros import ros_io
from cml_maze_ros.core.world import MOVES

pytestmark = pytest.mark.graph


@pytest.fixture
def nodes(ros_env):
    import rclpy
    from cml_maze_ros.ros.nodes.grid_planner import GridPlanner
    from cml_maze_ros.ros.nodes.maze_sim import MazeSim
    # The node classes take no context argument: build them in this process's default
    # context, isolated by the test's ROS_DOMAIN_ID.
    rclpy.init(args=['test', '--ros-args', '--log-level', 'error'])
    try:
        gp, ms = GridPlanner(), MazeSim()
        yield gp, ms
        gp.destroy_node()
        ms.destroy_node()
    finally:
        rclpy.try_shutdown()


def _answer(gp, ms):
    seq, move, _pred = gp.pending
    ms.on_move(ros_io.json_to_msg({'move': MOVES[move], 'seq': seq, 'target_seq': gp.target[0],
                                   'session': gp.session}, 'move'))
    return ros_io.json_to_msg(ms.last_result, 'move_result')


def test_a_new_target_before_the_last_moves_answer_starts_the_leg_where_that_move_lands(nodes):
    """The executive can see a move's answer, and send the next grid_target, before
    grid_planner sees the same answer. The new leg must start at the cell the move lands
    on, as in the in-process core (GridPlannerModule.start_leg at the robot cell); starting it at the cell
    before made the path tracker avoid that cell and the run detour."""
    gp, ms = nodes
    home, key, treasure = (ms.maze.objects[n] for n in 'hkt')
    gp.cell, gp.touch = home, ms.maze.touch(home)
    gp.immediate = False                               # one step at a time, by hand
    gp.layout_seq = ms.layout_seq                      # the layout is in (no heading here)
    ms.robot = home
    gp.on_target(ros_io.float_to_msg(gp.grid.state(key), gp.config.d, seq=1))
    gp.maybe_step(from_timer=True)
    before = gp.cell
    result = _answer(gp, ms)
    landed = (ros_io.msg_to_move_result(result)['row'], ros_io.msg_to_move_result(result)['col'])
    assert landed != before
    # the next target overtakes the answer ...
    gp.on_target(ros_io.float_to_msg(gp.grid.state(treasure), gp.config.d, seq=2))
    gp.on_result(result)                               # ... which arrives after it
    assert gp.cell == landed
    assert gp.cp.visited == {landed}
    assert before not in gp.cp.visited


def test_a_new_target_between_moves_starts_the_leg_at_the_robot(nodes):
    gp, ms = nodes
    home, key = ms.maze.objects['h'], ms.maze.objects['k']
    gp.cell, gp.touch = home, ms.maze.touch(home)
    gp.immediate = False
    gp.on_target(ros_io.float_to_msg(gp.grid.state(key), gp.config.d, seq=1))
    assert gp.cp.visited == {home}


def test_a_bad_executor_parameter_stops_the_node_with_a_clear_error(start_node):
    proc = start_node('-m cml_maze_ros.ros.nodes.grid_planner', '--ros-args', '-p', 'executor:=threads',
                      name='grid_planner_bad_executor')
    assert proc.proc.wait(timeout=30) == 2
    assert "executor must be one of events, single; got 'threads'" in proc.output


def test_step_path_measures_the_real_node_callbacks():
    """bench's Python-only step path drives GridPlanner and MazeSim objects by hand: it
    must keep up with what the nodes need before they step (it broke once when
    grid_planner began to wait for the layout)."""
    from cml_maze_ros import bench
    out = bench.inprocess_step_path(n=5)
    assert out['n'] == 5
    assert out['grid_step_us'] > 0 and out['maze_sim_us'] > 0 and out['grid_result_us'] > 0
    assert out['total_us'] == pytest.approx(out['grid_step_us'] + out['maze_sim_us']
                                            + out['grid_result_us'])



def test_a_heading_layout_gives_the_lookahead_its_blocked_cells_and_a_bad_one_is_refused(nodes):
    """A layout with a heading (a robot that turns: Minigrid) makes grid_planner imagine
    its route on over the layout's maze and ``blocked`` cells; a layout whose blocked
    cells are malformed is refused with a warning and the last good one stays."""
    gp, ms = nodes
    maze = ms.maze
    free = next((r, c) for r in range(maze.rows) for c in range(1, maze.cols)
                if maze.is_free(r, c) and maze.is_free(r, c - 1)
                and (r, c) not in maze.objects.values())
    layout = {'seq': 90, 'rows': maze.rows, 'cols': maze.cols, 'maze': maze.to_text(),
              'objects': maze.objects, 'doors': maze.doors, 'closed_doors': [],
              'robot': list(ms.robot), 'heading': 0, 'blocked': [list(free)]}
    gp.on_layout(ros_io.json_to_msg(layout, 'layout'))
    assert gp.imagined is not None and gp.imagined.blocked == {free}
    west = (free[0], free[1] - 1)
    assert maze.touch(west)[0] == 1 and gp.imagined.touch(west)[0] == 0   # E: blocked now
    good = gp.imagined
    gp.on_layout(ros_io.json_to_msg(dict(layout, seq=91, blocked=[[maze.rows + 5, 0]]),
                                    'layout'))
    assert gp.imagined is good


def test_a_move_result_ahead_of_its_layout_waits_for_that_layout(nodes):
    """maze_sim publishes a world edit's layout before the move_result that follows it,
    on two topics: the answer can reach grid_planner first (and when both are ready its
    move_result callback runs first). C_P chooses no move until it has that layout: the
    lookahead imagines the route on the layout's maze."""
    gp, ms = nodes
    home, key = ms.maze.objects['h'], ms.maze.objects['k']
    gp.cell, gp.touch = home, ms.maze.touch(home)
    gp.immediate = False                               # one step at a time, by hand
    gp.layout_seq = ms.layout_seq
    ms.robot = home
    gp.on_target(ros_io.float_to_msg(gp.grid.state(key), gp.config.d, seq=1))
    gp.maybe_step(from_timer=True)
    layout = ms.world.layout()                         # an edit: its layout goes out first
    ms.world.take()
    result = _answer(gp, ms)
    assert ros_io.msg_to_move_result(result)['layout_seq'] == layout['seq'] > gp.layout_seq
    gp.on_result(result)                               # ... but arrives second
    gp.maybe_step(from_timer=True)
    assert gp.pending is None                          # waits for the layout
    gp.on_layout(ros_io.json_to_msg(layout, 'layout'))
    gp.maybe_step(from_timer=True)
    assert gp.pending is not None                      # then moves on
