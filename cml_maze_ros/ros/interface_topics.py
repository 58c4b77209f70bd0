"""The graph's topics beyond topics.yaml: those of the executive's own interfaces
(cml_maze_interfaces), which ``cml-maze record`` / ``play`` and ``cml-maze foxglove`` carry
beside the table's.

* ``status_msg``: cml_maze_interfaces/msg/Status, the typed status (QoS of ``status``);
* ``run_policy/_action/feedback``: the RunPolicy action's feedback
  (cml_maze_interfaces/action/RunPolicy_FeedbackMessage: the goal's UUID and the
  feedback), with the QoS rclpy's action server publishes it with;
* ``run_policy/_action/status``: the status of every goal (action_msgs/msg/GoalStatusArray,
  latched), likewise.

Each is an :class:`InterfaceTopic` with the attributes of a topics.yaml TopicSpec that the
recorder, player and bridge read (name, type, durability, reliability, depth). Without the
interface package (scripts/setup_env.sh builds it) there are none.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

RUN_POLICY = 'cml_maze_interfaces/action/RunPolicy'


@dataclass(frozen=True)
class InterfaceTopic:
    name: str               # relative, resolved under the namespace as the table's topics
    type: str
    durability: str         # transient_local | volatile
    reliability: str        # reliable | best_effort
    depth: int
    meaning: str

    def qos(self):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.depth,
            reliability=(ReliabilityPolicy.RELIABLE if self.reliability == 'reliable'
                         else ReliabilityPolicy.BEST_EFFORT),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if self.durability == 'transient_local'
                        else DurabilityPolicy.VOLATILE))


def _from_qos(name: str, type_name: str, qos, meaning: str) -> InterfaceTopic:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    return InterfaceTopic(
        name, type_name,
        'transient_local' if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL else 'volatile',
        'reliable' if qos.reliability == ReliabilityPolicy.RELIABLE else 'best_effort',
        int(qos.depth), meaning)


def interface_topics() -> tuple[InterfaceTopic, ...]:
    """The topics of the executive's interfaces; () when cml_maze_interfaces does not import."""
    import inspect
    from rclpy.action import ActionServer
    from . import ros_io
    from .action_server import ACTION_NAME, STATUS_TOPIC
    try:
        msg_class(f'{RUN_POLICY}_FeedbackMessage')
    except ImportError:
        return ()
    server = inspect.signature(ActionServer.__init__).parameters   # the server's QoS
    return (
        _from_qos(STATUS_TOPIC, 'cml_maze_interfaces/msg/Status', ros_io.qos_for('status'),
                  "the executive's status, typed (one message per event)"),
        _from_qos(f'{ACTION_NAME}/_action/feedback', f'{RUN_POLICY}_FeedbackMessage',
                  server['feedback_pub_qos_profile'].default,
                  "RunPolicy feedback: the goal's UUID and its progress"),
        _from_qos(f'{ACTION_NAME}/_action/status', 'action_msgs/msg/GoalStatusArray',
                  server['status_pub_qos_profile'].default,
                  'RunPolicy goals: the status of each (accepted, executing, succeeded, ...)'),
    )


def msg_class(type_name: str):
    """The message class of 'pkg/msg/Type', or of an action's generated 'pkg/action/Name_Goal'
    (_Result, _Feedback, _FeedbackMessage); ImportError when it does not import."""
    pkg, kind, name = type_name.split('/')
    if kind != 'action':
        cls = getattr(importlib.import_module(f'{pkg}.{kind}'), name, None)
        if cls is None:
            raise ImportError(f'no message class {type_name}')
        return cls
    action, _, part = name.rpartition('_')
    cls = getattr(importlib.import_module(f'{pkg}.action'), action, None)
    if cls is None or part not in ('Goal', 'Result', 'Feedback', 'FeedbackMessage'):
        raise ImportError(f'no message class {type_name}')
    return cls.Impl.FeedbackMessage if part == 'FeedbackMessage' else getattr(cls, part)
