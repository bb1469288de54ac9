"""The node runtime seam: rclpy where ROS 2 is installed, an rmw_zenoh-compatible
embedded runtime over Zenoh where it is not.

Nodes import everything from here, written the rclpy way::

    from node_runtime import Node, QoSProfile, ParameterDescriptor, init, spin, shutdown
    from node_runtime.msg import JointState

Under ROS 2 Jazzy the names are rclpy's own classes and the generated messages; otherwise
the embedded runtime's (:mod:`node_runtime.embedded`), same names, signatures and
semantics for the subset nodes use. ``NODE_RUNTIME=auto|rclpy|embedded`` chooses
(:mod:`node_runtime.selection`); the choice is logged once, at ``init()``.

Written once against these names for both runtimes: :func:`run_node` / :func:`run_nodes`
(a node executable's ``main``: init, spin, clean shutdown, exit status, one-line start-up
errors, ``--help``; :mod:`node_runtime.execution`) and :class:`ParameterSpec` /
:func:`declare_parameter_table` (a node's parameters as a table its class holds, which
``--help`` lists; :mod:`node_runtime.parameter_table`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .selection import choose_runtime, log_choice_once

#: "rclpy" or "embedded": the runtime this process uses.
RUNTIME = choose_runtime()

if TYPE_CHECKING:  # checked against the embedded runtime, whose names are rclpy's
    from . import embedded_binding as _backend
elif RUNTIME == "rclpy":
    from . import rclpy_binding as _backend
else:
    from . import embedded_binding as _backend

Clock = _backend.Clock
ClockType = _backend.ClockType
DurabilityPolicy = _backend.DurabilityPolicy
Duration = _backend.Duration
ExternalShutdownException = _backend.ExternalShutdownException
Future = _backend.Future
HistoryPolicy = _backend.HistoryPolicy
InvalidParameterTypeException = _backend.InvalidParameterTypeException
InvalidParameterValueException = _backend.InvalidParameterValueException
LivelinessPolicy = _backend.LivelinessPolicy
LoggingSeverity = _backend.LoggingSeverity
Node = _backend.Node
Parameter = _backend.Parameter
ParameterAlreadyDeclaredException = _backend.ParameterAlreadyDeclaredException
ParameterImmutableException = _backend.ParameterImmutableException
ParameterNotDeclaredException = _backend.ParameterNotDeclaredException
ParameterUninitializedException = _backend.ParameterUninitializedException
QoSProfile = _backend.QoSProfile
ReliabilityPolicy = _backend.ReliabilityPolicy
SingleThreadedExecutor = _backend.SingleThreadedExecutor
Time = _backend.Time
get_global_executor = _backend.get_global_executor
get_logger = _backend.get_logger
get_message = _backend.get_message
get_service = _backend.get_service
ok = _backend.ok
qos_profile_parameter_events = _backend.qos_profile_parameter_events
qos_profile_parameters = _backend.qos_profile_parameters
qos_profile_sensor_data = _backend.qos_profile_sensor_data
qos_profile_services_default = _backend.qos_profile_services_default
qos_profile_system_default = _backend.qos_profile_system_default
shutdown = _backend.shutdown
spin = _backend.spin
spin_once = _backend.spin_once
spin_until_future_complete = _backend.spin_until_future_complete
try_shutdown = _backend.try_shutdown

_LAZY = ("FloatingPointRange", "IntegerRange", "ParameterDescriptor", "ParameterType",
         "ParameterValue", "SetParametersResult")

__all__ = [
    "RUNTIME", "Clock", "ClockType", "DurabilityPolicy", "Duration",
    "ExternalShutdownException", "FloatingPointRange", "Future", "HistoryPolicy",
    "IntegerRange", "InvalidParameterTypeException", "InvalidParameterValueException",
    "LivelinessPolicy", "LoggingSeverity", "Node", "Parameter",
    "ParameterAlreadyDeclaredException", "ParameterDescriptor", "ParameterImmutableException",
    "ParameterNotDeclaredException", "ParameterType", "ParameterUninitializedException",
    "ParameterValue", "QoSProfile", "ReliabilityPolicy", "SetParametersResult",
    "SingleThreadedExecutor", "Time", "get_global_executor", "get_logger", "get_message",
    "get_service", "init", "ok", "qos_profile_parameter_events", "qos_profile_parameters",
    "qos_profile_sensor_data", "qos_profile_services_default", "qos_profile_system_default",
    "shutdown", "spin", "spin_once", "spin_until_future_complete", "try_shutdown",
]


def init(*, args: list[str] | None = None, **kwargs: Any) -> Any:
    """``rclpy.init``; also logs, once per process, which runtime is in use."""
    log_choice_once(RUNTIME)
    return _backend.init(args=args, **kwargs)


# Written against the names above (they import this module), so imported after them.
from .execution import run_node, run_nodes  # noqa: E402
from .parameter_table import ParameterSpec, declare_parameter_table  # noqa: E402

__all__ += ["ParameterSpec", "declare_parameter_table", "run_node", "run_nodes"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(_backend, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
