"""uarm_msgs_py: the one place that defines the graph's public interfaces.

- :mod:`uarm_msgs_py.names`: topic names, message types, QoS kinds and the meaning of
  every field and unit (``TOPICS``; ``topic_table_markdown()`` for the README).
- :mod:`uarm_msgs_py.status`: the sequencer's status JSON (``StatusEvent``,
  ``build_status``, ``parse_status``) and the client ids of exactly-once delivery
  (``tag_command``, ``is_tagged``).
- :mod:`uarm_msgs_py.mode`: the controller's mode JSON and the vocabularies of
  controllers, strategies and trajectory profiles.
- :mod:`uarm_msgs_py.trajectory_goal`: the trajectory node's goal and goal-status JSON.
- :mod:`uarm_msgs_py.controller_msgs`: the controller node's goal, goal-status and gains JSON.
- :mod:`uarm_msgs_py.plant_msgs`: the simulated plant's reset request and answer JSON.
- :mod:`uarm_msgs_py.qos`: the rclpy QoS profiles (imports rclpy).
- :mod:`uarm_msgs_py.convert`: numpy <-> message converters (imports the ROS messages).

``names``, ``status``, ``mode``, ``trajectory_goal``, ``controller_msgs`` and ``errors`` are pure
Python, so the core may use them; importing this package imports no ROS module until a QoS
profile or a converter is asked for. (The lockstep protocol's messages are in
:mod:`uarm_ros.lockstep`.)
Messages come from common_interfaces only (no rosidl build here).
"""

from __future__ import annotations

import importlib
from typing import Any

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import CONTROLLERS, PROFILES, STRATEGIES, Mode, parse_mode
from uarm_msgs_py.names import (
    ACTUATOR_ACTUATION,
    ACTUATOR_STATUS,
    CLOCK,
    CONTROLLER_ACTUATION,
    CONTROLLER_GAINS,
    CONTROLLER_GOAL,
    CONTROLLER_STATUS,
    COUPLING,
    DIAGNOSTICS,
    ENCODER_COUNTS,
    JOINT_STATES,
    LOCKSTEP_DONE,
    LOCKSTEP_EPOCH,
    LOCKSTEP_JOIN,
    LOCKSTEP_TICK,
    MARKERS,
    MODE,
    MODE_REQUEST,
    PLANT_RESET,
    PLANT_STATUS,
    REFERENCE,
    ROBOT_DESCRIPTION,
    SEQUENCER_COMMAND,
    SEQUENCER_STATUS,
    TIP_POSE,
    TOPICS,
    TRAJECTORY_GOAL,
    TRAJECTORY_STATUS,
    TRUE_STATE,
    TopicSpec,
    joint_name,
    joint_names,
    topic,
    topic_table_markdown,
)
from uarm_msgs_py.plant_msgs import ResetRequest, ResetStatus, parse_reset_request, parse_reset_status
from uarm_msgs_py.status import (
    TERMINAL_STATES,
    State,
    StatusEvent,
    build_status,
    is_tagged,
    parse_status,
    tag_command,
)
from uarm_msgs_py.trajectory_goal import GOAL_STATES, Goal, GoalStatus, parse_goal, parse_goal_status

_LAZY = {
    "qos": ("STATE_QOS", "STATE_LOG_QOS", "COMMAND_QOS", "STATUS_QOS", "LATCHED_QOS",
            "CLOCK_QOS", "LOCKSTEP_QOS", "LOCKSTEP_STATE_QOS", "LOCKSTEP_INPUT_QOS",
            "qos_for"),
    "convert": ("JointStateArrays", "CountsArrays", "ActuationArrays", "ReferenceArrays",
                "CouplingValue", "joint_state_to_msg", "msg_to_joint_state", "counts_to_msg",
                "msg_to_counts", "actuation_to_msg", "msg_to_actuation", "reference_to_msg",
                "msg_to_reference", "controlled_names", "names_to_joints", "coupling_to_msg",
                "msg_to_coupling", "command_to_msg", "status_to_msg", "msg_to_status",
                "mode_to_msg", "msg_to_mode", "goal_to_msg", "msg_to_goal",
                "goal_status_to_msg", "msg_to_goal_status", "description_to_msg", "clock_to_msg",
                "stamp_from_seconds", "stamp_from_ns", "stamp_to_seconds", "stamp_to_ns"),
}
_WHERE = {name: module for module, names in _LAZY.items() for name in names}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'uarm_msgs_py' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"uarm_msgs_py.{module}"), name)
    globals()[name] = value
    return value


__all__ = [
    "ACTUATOR_ACTUATION", "ACTUATOR_STATUS", "DIAGNOSTICS", "GOAL_STATES", "Goal", "GoalStatus",
    "LOCKSTEP_DONE", "LOCKSTEP_EPOCH", "LOCKSTEP_JOIN", "LOCKSTEP_TICK", "TRAJECTORY_GOAL",
    "TRAJECTORY_STATUS",
    "parse_goal", "parse_goal_status", "CLOCK", "CONTROLLERS", "CONTROLLER_ACTUATION",
    "CONTROLLER_GAINS", "CONTROLLER_GOAL", "CONTROLLER_STATUS", "COUPLING",
    "ENCODER_COUNTS", "JOINT_STATES", "MARKERS", "MODE", "MODE_REQUEST", "MessageError", "Mode",
    "PLANT_RESET", "PLANT_STATUS", "PROFILES", "REFERENCE", "ROBOT_DESCRIPTION",
    "ResetRequest", "ResetStatus", "SEQUENCER_COMMAND", "SEQUENCER_STATUS", "is_tagged",
    "parse_reset_request", "parse_reset_status", "tag_command",
    "STRATEGIES", "TERMINAL_STATES", "TIP_POSE", "TOPICS", "TRUE_STATE", "State", "StatusEvent",
    "TopicSpec", "build_status", "joint_name", "joint_names", "parse_mode", "parse_status",
    "topic", "topic_table_markdown", *_WHERE,
]
