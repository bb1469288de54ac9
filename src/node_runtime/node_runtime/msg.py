"""Message classes by their short names, one import path on both runtimes::

    from node_runtime.msg import JointState, Float64MultiArray, DiagnosticArray

Under ROS 2 these are the generated classes (``sensor_msgs.msg.JointState`` ...); on the
embedded runtime, the rclpy-like classes of :mod:`node_runtime.embedded.messages`. Any
other type: ``node_runtime.get_message("pkg/msg/Name")``.
"""

from __future__ import annotations

from typing import Any

from . import get_message

#: Short name -> full type name of the messages the project uses.
TYPES = {
    "JointState": "sensor_msgs/msg/JointState",
    "Float64MultiArray": "std_msgs/msg/Float64MultiArray",
    "MultiArrayLayout": "std_msgs/msg/MultiArrayLayout",
    "MultiArrayDimension": "std_msgs/msg/MultiArrayDimension",
    "DiagnosticArray": "diagnostic_msgs/msg/DiagnosticArray",
    "DiagnosticStatus": "diagnostic_msgs/msg/DiagnosticStatus",
    "KeyValue": "diagnostic_msgs/msg/KeyValue",
    "Clock": "rosgraph_msgs/msg/Clock",
    "Header": "std_msgs/msg/Header",
    "String": "std_msgs/msg/String",
    "Float64": "std_msgs/msg/Float64",
    "Bool": "std_msgs/msg/Bool",
    "Empty": "std_msgs/msg/Empty",
    "Time": "builtin_interfaces/msg/Time",
    "Duration": "builtin_interfaces/msg/Duration",
    "ParameterEvent": "rcl_interfaces/msg/ParameterEvent",
    "Log": "rcl_interfaces/msg/Log",
}

__all__ = sorted(TYPES)  # resolved lazily by __getattr__


def __getattr__(name: str) -> Any:
    if name in TYPES:
        cls = get_message(TYPES[name])
        globals()[name] = cls
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
