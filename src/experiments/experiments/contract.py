"""The graph contract as the bags record it (``docs/experiments.md``, README).

Topic names carry a leading slash in a bag (the graph's relative names resolved in the
root namespace). Types are ROS 2 Jazzy's; their definitions and type hashes come from
the ``rosbags`` Jazzy type store when a bag is written.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

__all__ = ["JOINT_NAMES", "TOPICS", "TOPIC_TYPES", "change_steps"]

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


def change_steps(values: np.ndarray) -> list[int]:
    """The samples at which a held signal (``setpoint``, ``disturbance``) is published:
    ``t_0`` and every sample whose row differs from the previous one (``[]`` if none)."""
    if values.shape[0] == 0:
        return []
    changed = np.any(values[1:] != values[:-1], axis=1)
    return [0, *(np.flatnonzero(changed) + 1).tolist()]
