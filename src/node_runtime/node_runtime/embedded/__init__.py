"""The embedded runtime: rclpy's API for nodes, on Zenoh with rmw_zenoh's wire protocol.

Module map, by concern (entities one module each, as in rclpy):

* messages: :mod:`.messages` (message and service classes), :mod:`.fields` (field
  defaults and checks), :mod:`.serialization` and :mod:`.cdr` (CDR); the type store itself
  is :mod:`node_runtime.typestore`;
* wire format: :mod:`.keyexpr`, :mod:`.liveliness`, :mod:`.attachment`, :mod:`.qos`;
* middleware: :mod:`.session` (Zenoh configuration), :mod:`.context` (session, graph
  cache, signals);
* entities: :mod:`.node`, :mod:`.endpoint` (what endpoints share), :mod:`.publisher`,
  :mod:`.subscription`, :mod:`.service`, :mod:`.client`, :mod:`.timer`;
* intra-process delivery: :mod:`.intra_process` (a context's publishers and subscriptions
  by key expression), :mod:`.message_copy` (deep copies per type);
* running them: :mod:`.executor`, :mod:`.task` (futures);
* parameters: :mod:`.parameters` (values, descriptor checks, files),
  :mod:`.parameter_service`;
* the rest: :mod:`.clock`, :mod:`.args`, :mod:`.names`, :mod:`.logger`,
  :mod:`.exceptions`.
"""

from __future__ import annotations

from typing import Any

from .clock import Clock, ClockType, Duration, ROSClock, Time
from .context import Context, default_context
from .exceptions import (
    ExternalShutdownException,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    NotInitializedException,
    ParameterAlreadyDeclaredException,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
)
from .executor import SingleThreadedExecutor
from .logger import LoggingSeverity, RcutilsLogger, get_logger
from .node import Node
from .parameters import Parameter
from .qos import (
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
from .task import Future
from .timer import Timer

__all__ = [
    "Clock", "ClockType", "Context", "DurabilityPolicy", "Duration",
    "ExternalShutdownException", "Future", "HistoryPolicy", "InvalidParameterTypeException",
    "InvalidParameterValueException", "LivelinessPolicy", "LoggingSeverity", "Node",
    "NotInitializedException", "Parameter", "ParameterAlreadyDeclaredException",
    "ParameterImmutableException", "ParameterNotDeclaredException",
    "ParameterUninitializedException", "QoSProfile", "ROSClock", "RcutilsLogger",
    "ReliabilityPolicy", "SingleThreadedExecutor", "Time", "Timer", "get_global_executor",
    "get_logger", "init", "ok", "qos_profile_parameter_events", "qos_profile_parameters",
    "qos_profile_sensor_data", "qos_profile_services_default", "qos_profile_system_default",
    "shutdown", "spin", "spin_once", "spin_until_future_complete", "try_shutdown",
]

_global_executor: SingleThreadedExecutor | None = None


class _InitContextManager:
    """What ``init()`` returns: usable as ``with init(): ...`` (shuts down on exit)."""

    def __init__(self, context: Context) -> None:
        self._context = context

    def __enter__(self) -> Context:
        return self._context

    def __exit__(self, *exc: Any) -> None:
        self._context.try_shutdown()


def init(*, args: list[str] | None = None, context: Context | None = None,
         domain_id: int | None = None, signal_handler_options: Any = None) -> Any:
    """Open the Zenoh session of this process (``rclpy.init``)."""
    ctx = context or default_context
    ctx.init(args, domain_id=domain_id,
             install_signal_handlers=signal_handler_options is not False)
    return _InitContextManager(ctx)


def ok(*, context: Context | None = None) -> bool:
    return (context or default_context).ok()


def shutdown(*, context: Context | None = None, uninstall_handlers: bool | None = None) -> None:
    (context or default_context).shutdown()


def try_shutdown(*, context: Context | None = None,
                 uninstall_handlers: bool | None = None) -> None:
    (context or default_context).try_shutdown()


def get_global_executor() -> SingleThreadedExecutor:
    global _global_executor
    if _global_executor is None:
        _global_executor = SingleThreadedExecutor()
    return _global_executor


def _executor_for(node: Node | None,
                  executor: SingleThreadedExecutor | None) -> SingleThreadedExecutor:
    ex = executor or get_global_executor()
    if node is not None:
        ex.add_node(node)
    return ex


def spin(node: Node | None = None, executor: SingleThreadedExecutor | None = None) -> None:
    """Run callbacks until shutdown (``rclpy.spin``)."""
    ex = _executor_for(node, executor)
    try:
        ex.spin()
    finally:
        if node is not None:
            ex.remove_node(node)


def spin_once(node: Node | None = None, *, executor: SingleThreadedExecutor | None = None,
              timeout_sec: float | None = None) -> None:
    ex = _executor_for(node, executor)
    try:
        ex.spin_once(timeout_sec=timeout_sec)
    finally:
        if node is not None:
            ex.remove_node(node)


def spin_until_future_complete(node: Node | None, future: Future,
                               executor: SingleThreadedExecutor | None = None,
                               timeout_sec: float | None = None) -> None:
    ex = _executor_for(node, executor)
    try:
        ex.spin_until_future_complete(future, timeout_sec)
    finally:
        if node is not None:
            ex.remove_node(node)
