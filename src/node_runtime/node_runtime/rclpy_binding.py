"""The seam's rclpy side: rclpy's own classes and the generated messages, re-exported.

Nothing here wraps or changes rclpy; only imports. (It can only run where ROS 2 Jazzy is
installed, so it is kept obviously correct by being nothing but names.)
"""

from __future__ import annotations

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    ParameterValue,
    SetParametersResult,
)
from rclpy import (
    get_global_executor,
    init,
    ok,
    shutdown,
    spin,
    spin_once,
    spin_until_future_complete,
    try_shutdown,
)
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterAlreadyDeclaredException,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import LoggingSeverity, get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
    qos_profile_parameters,
    qos_profile_sensor_data,
    qos_profile_services_default,
    qos_profile_system_default,
)
from rclpy.task import Future
from rclpy.time import Time
from rosidl_runtime_py.utilities import get_message, get_service

__all__ = [
    "Clock", "ClockType", "DurabilityPolicy", "Duration", "ExternalShutdownException",
    "FloatingPointRange", "Future", "HistoryPolicy", "IntegerRange",
    "InvalidParameterTypeException", "InvalidParameterValueException", "LivelinessPolicy",
    "LoggingSeverity", "Node", "Parameter", "ParameterAlreadyDeclaredException",
    "ParameterDescriptor", "ParameterImmutableException", "ParameterNotDeclaredException",
    "ParameterType", "ParameterUninitializedException", "ParameterValue", "QoSProfile",
    "ReliabilityPolicy", "SetParametersResult", "SingleThreadedExecutor", "Time",
    "get_global_executor", "get_logger", "get_message", "get_service", "init", "ok",
    "qos_profile_parameter_events", "qos_profile_parameters", "qos_profile_sensor_data",
    "qos_profile_services_default", "qos_profile_system_default", "shutdown", "spin",
    "spin_once", "spin_until_future_complete", "try_shutdown",
]
