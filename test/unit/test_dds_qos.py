"""The move hop's per-subscriber QoS in topics.yaml and the nodes' Fast DDS profile."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from cml_maze_ros.ros import dds_profile
from cml_maze_ros.ros.topics import load_topics, parse_topics, qos_for


def _raw(**qos):
    return {'namespace': '/x', 'topics': [{
        'name': 't', 'type': 'std_msgs/msg/String', 'values': 'text', 'seq': 'none',
        'publisher': 'p', 'subscribers': ['s1', 's2'], 'meaning': 'm',
        'qos': {'durability': 'volatile', 'reliability': 'reliable', 'depth': 10, **qos}}]}


def test_best_effort_for_is_parsed_and_checked():
    table = parse_topics(_raw(best_effort_for=['s2']))
    assert table['t'].best_effort_for == ('s2',)
    with pytest.raises(ValueError, match='non-subscribers'):
        parse_topics(_raw(best_effort_for=['nobody']))


def test_the_move_hop_is_best_effort_for_its_two_ends_only():
    from rclpy.qos import ReliabilityPolicy
    table = load_topics()
    assert table['move'].best_effort_for == ('maze_sim',)
    assert table['move_result'].best_effort_for == ('grid_planner',)
    be, rel = ReliabilityPolicy.BEST_EFFORT, ReliabilityPolicy.RELIABLE
    assert qos_for('move_result', 'grid_planner').reliability == be
    assert qos_for('move', 'maze_sim').reliability == be
    # the writers and every other reader stay reliable: the executive sees every move
    assert qos_for('move_result').reliability == rel
    assert qos_for('move_result', 'executive').reliability == rel
    assert qos_for('grid_target', 'grid_planner').reliability == rel


def test_profile_is_applied_unless_set_or_opted_out(tmp_path):
    env = {}
    path = dds_profile.apply(env)
    assert env[dds_profile.ENV] == path and path.endswith('config/fastdds.xml')
    root = ET.parse(path).getroot()
    ns = {'d': 'http://www.eprosima.com'}
    period = root.find('.//d:data_writer/d:times/d:heartbeat_period', ns)
    assert period is not None and int(period.find('d:sec', ns).text) == 0
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'      # the project's default
    assert dds_profile.apply({dds_profile.ENV: '/mine.xml'}) == '/mine.xml'
    off = {'CML_DDS_PROFILE': 'none', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    assert dds_profile.apply(off) is None and dds_profile.ENV not in off
    assert off['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'           # a choice is kept
    legacy = {'ROS_LOCALHOST_ONLY': '1'}
    dds_profile.apply(legacy)
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE' not in legacy
    with pytest.raises(ValueError, match='no such file'):
        dds_profile.apply({'CML_DDS_PROFILE': str(tmp_path / 'missing.xml')})
