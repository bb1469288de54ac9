"""The graph contract as the bags record it (``docs/experiments.md``, README).

Topic names carry a leading slash in a bag (the graph's relative names resolved in the
root namespace). Types are ROS 2 Jazzy's; their definitions and type hashes come from
the ``rosbags`` Jazzy type store when a bag is written.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

__all__ = ["JOINT_NAMES", "TOPICS", "TOPIC_TYPES"]

#: ``JointState.name`` of ``joint_states`` and ``setpoint``.
JOINT_NAMES: tuple[str, str] = ("pitch", "yaw")

#: Topic name (in a bag) -> message type.
TOPIC_TYPES: Mapping[str, str] = MappingProxyType({
    "/joint_states": "sensor_msgs/msg/JointState",
    "/motor_voltages": "std_msgs/msg/Float64MultiArray",
    "/setpoint": "sensor_msgs/msg/JointState",
    "/disturbance": "std_msgs/msg/Float64MultiArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
})

#: The topics in the order they are written at each step.
TOPICS: tuple[str, ...] = tuple(TOPIC_TYPES)
