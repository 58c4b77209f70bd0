"""The view radius changed while the robot explores: core.world_module.WorldModule's
set_view_radius (the next reading sees the new radius) and ros/params.py's run-time
view_radius on maze_sim (refused with the reason where it is not read)."""
from __future__ import annotations

import pytest

from cml_maze_ros.core.belief import Sensors
from cml_maze_ros.core.world import generate_paper_maze
from cml_maze_ros.core.world_module import WorldModule
from cml_maze_ros.ros import params


def reading(out):
    return next(o[1] for o in out if o[0] == 'observation')


def test_the_reading_after_a_change_sees_the_new_radius():
    maze = generate_paper_maze(3)
    w = WorldModule(maze, explore=True, view_radius=0)
    w.layout()
    assert reading(w.take()).seen == []
    assert w.set_view_radius(2) == 2
    free = next(m for m in 'ESNW' if maze.move(w.robot, m) != w.robot)
    w.move({'move': free, 'seq': 1, 'session': 's1'})
    obs = reading(w.take())
    assert obs.seen and obs.seen == Sensors(maze, 2).sense(obs.cell).seen
    assert max(abs(r - obs.cell[0]) + abs(c - obs.cell[1]) for (r, c), _f, _o in obs.seen) > 1
    for bad in (-1, 1.5, 'two'):
        with pytest.raises(ValueError, match='view radius must be'):
            w.set_view_radius(bad)
    assert w.view_radius == 2
    with pytest.raises(ValueError, match='knowledge explore only'):
        WorldModule(maze).set_view_radius(1)


class FakeWorld:
    def __init__(self):
        self.radii = []

    def set_view_radius(self, radius):
        self.radii.append(radius)


@pytest.mark.parametrize('explore', [True, False])
def test_maze_sim_takes_a_view_radius_only_while_exploring(explore):
    import rclpy
    from rclpy.parameter import Parameter
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('maze_sim', context=context)
        params.declare_all(node, {'view_radius': 0, 'seed': 0})
        node.explore, node.world = explore, FakeWorld()
        params.attach(node)
        result = node.set_parameters([Parameter('view_radius', value=3)])[0]
        assert result.successful == explore, result.reason
        assert node.world.radii == ([3] if explore else [])
        assert node.get_parameter('view_radius').value == (3 if explore else 0)
        if not explore:
            assert 'knowledge:=explore only' in result.reason
        result = node.set_parameters([Parameter('view_radius', value=51)])[0]
        assert not result.successful and 'out of range' in result.reason
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
