"""The seam's embedded side: the same names as :mod:`.rclpy_binding`, from
:mod:`node_runtime.embedded`."""

from __future__ import annotations

from typing import Any

from .embedded import (
    Clock,
    ClockType,
    DurabilityPolicy,
    Duration,
    ExternalShutdownException,
    Future,
    HistoryPolicy,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    LivelinessPolicy,
    LoggingSeverity,
    Node,
    Parameter,
    ParameterAlreadyDeclaredException,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
    QoSProfile,
    ReliabilityPolicy,
    SingleThreadedExecutor,
    Time,
    get_global_executor,
    get_logger,
    init,
    ok,
    qos_profile_parameter_events,
    qos_profile_parameters,
    qos_profile_sensor_data,
    qos_profile_services_default,
    qos_profile_system_default,
    shutdown,
    spin,
    spin_once,
    spin_until_future_complete,
    try_shutdown,
)
from .embedded.messages import get_message, get_service

__all__ = [  # plus the rcl_interfaces messages of _RCL_MESSAGES, built lazily
    "Clock", "ClockType", "DurabilityPolicy", "Duration", "ExternalShutdownException",
    "Future", "HistoryPolicy",
    "InvalidParameterTypeException", "InvalidParameterValueException", "LivelinessPolicy",
    "LoggingSeverity", "Node", "Parameter", "ParameterAlreadyDeclaredException",
    "ParameterImmutableException", "ParameterNotDeclaredException",
    "ParameterUninitializedException", "QoSProfile",
    "ReliabilityPolicy", "SingleThreadedExecutor", "Time",
    "get_global_executor", "get_logger", "get_message", "get_service", "init", "ok",
    "qos_profile_parameter_events", "qos_profile_parameters", "qos_profile_sensor_data",
    "qos_profile_services_default", "qos_profile_system_default", "shutdown", "spin",
    "spin_once", "spin_until_future_complete", "try_shutdown",
]

_RCL_MESSAGES = ("FloatingPointRange", "IntegerRange", "ParameterDescriptor",
                 "ParameterType", "ParameterValue", "SetParametersResult")


def __getattr__(name: str) -> Any:
    # rcl_interfaces message classes are built on first use (the type store loads lazily).
    if name in _RCL_MESSAGES:
        return get_message(f"rcl_interfaces/msg/{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
