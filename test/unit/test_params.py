"""Parameter descriptors (ros/params.py): every parameter of config/params.yaml described,
its default inside its range, read-only unless its node applies a change at run time."""
from __future__ import annotations

import pytest

from cml_maze_ros.ros import params, ros_io

NODES = ('maze_sim', 'grid_planner', 'object_planner', 'executive')


def test_every_parameter_has_a_description_and_its_default_in_range():
    defaults = ros_io.default_params()
    text = params.descriptions()
    for name, default in defaults.items():
        desc = params.descriptor('grid_planner', name, default, text)
        assert desc.description, name
        for r in list(desc.integer_range) + list(desc.floating_point_range):
            assert r.from_value <= default <= r.to_value, name
    assert set(params.RANGES) <= set(defaults)


@pytest.mark.parametrize('node', NODES)
def test_only_what_a_node_applies_at_run_time_is_settable(node):
    defaults = ros_io.default_params()
    live = {n for n, d in defaults.items() if not params.descriptor(node, n, d).read_only}
    assert live == params.runtime(node)
    assert all((node, n) in params.APPLIERS for n in live)


def test_a_node_refuses_an_out_of_range_parameter_with_the_reason():
    import rclpy
    from rclpy.parameter import Parameter
    context = rclpy.Context()
    rclpy.init(context=context, args=['--ros-args', '-p', 'd:=10'])
    try:
        node = rclpy.create_node('object_planner', context=context)
        with pytest.raises(ValueError, match='parameter d: .*64'):
            params.declare_all(node, {'d': 1000})
        node.destroy_node()
        node = rclpy.create_node('grid_planner', context=context)
        params.declare_all(node, {'step_period': 0.0, 'seed': 0})
        result = node.set_parameters([Parameter('step_period', value=100.0)])[0]
        assert not result.successful and 'out of range' in result.reason
        result = node.set_parameters([Parameter('seed', value=3)])[0]
        assert not result.successful and 'read-only' in result.reason
        assert node.set_parameters([Parameter('step_period', value=0.5)])[0].successful
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
