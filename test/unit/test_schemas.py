"""ros2msg definitions (ros/schemas.py) of the executive's interfaces: the Status message,
and the RunPolicy action's FeedbackMessage, which has no .msg of its own; a message
serialized by rclpy decodes with them (mcap-ros2-support, schemas.decoder_factory)."""
from __future__ import annotations

import pytest

from cml_maze_ros.ros import schemas


def decode(type_name, msg):
    from mcap.records import Schema
    from rclpy.serialization import serialize_message
    schema = Schema(id=1, name=type_name, encoding='ros2msg',
                    data=schemas.msgdef_text(type_name).encode())
    return schemas.decoder_factory().decoder_for('cdr', schema)(serialize_message(msg))


def test_the_action_feedback_message_is_the_goal_id_and_the_feedback_section():
    from cml_maze_interfaces.action import RunPolicy
    name = 'cml_maze_interfaces/action/RunPolicy_FeedbackMessage'
    text = schemas.msgdef_text(name)
    deps = [ln[5:] for ln in text.splitlines() if ln.startswith('MSG: ')]
    assert text.startswith('unique_identifier_msgs/UUID goal_id\n')
    assert deps[:3] == ['unique_identifier_msgs/msg/UUID',
                        'cml_maze_interfaces/action/RunPolicy_Feedback',
                        'geometry_msgs/msg/PoseStamped'] and len(deps) == len(set(deps))
    msg = RunPolicy.Impl.FeedbackMessage()
    msg.goal_id.uuid = list(range(16))
    msg.feedback.goal, msg.feedback.moves, msg.feedback.row = 'k', 7, 3
    msg.feedback.goals_completed = ['h', 'k']
    msg.feedback.pose.header.frame_id = 'map'
    got = decode(name, msg)
    assert bytes(got.goal_id.uuid) == bytes(range(16))
    assert (got.feedback.goal, got.feedback.moves, got.feedback.row) == ('k', 7, 3)
    assert list(got.feedback.goals_completed) == ['h', 'k']
    assert got.feedback.pose.header.frame_id == 'map'
    goal = schemas.msgdef_text('cml_maze_interfaces/action/RunPolicy_Goal')
    assert goal.splitlines()[-2:] == ['string policy', 'int8[] policy_hv']


def test_the_typed_status_and_the_goal_status_decode():
    from action_msgs.msg import GoalStatus, GoalStatusArray
    from cml_maze_interfaces.msg import Status
    got = decode('cml_maze_interfaces/msg/Status', Status(seq=3, state='complete', moves=56,
                                                          goals_completed=['k', 't']))
    assert (got.seq, got.state, got.moves, list(got.goals_completed)) == \
        (3, 'complete', 56, ['k', 't'])
    arr = decode('action_msgs/msg/GoalStatusArray', GoalStatusArray(
        status_list=[GoalStatus(status=GoalStatus.STATUS_SUCCEEDED)]))
    assert [s.status for s in arr.status_list] == [4]


@pytest.mark.parametrize('name, says', [
    ('cml_maze_interfaces/action/RunPolicy_SendGoal', 'no definition'),
    ('cml_maze_interfaces/action/NoSuch_Feedback', 'no definition'),
    ('no_such_pkg/msg/Thing', 'no definition'),
    ('Status', 'not a type name')])
def test_an_unknown_type_says_so(name, says):
    with pytest.raises(schemas.SchemaError, match=says):
        schemas.definition(name)
