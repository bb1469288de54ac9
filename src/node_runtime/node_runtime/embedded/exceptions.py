"""Exceptions with rclpy's names (``rclpy.exceptions``, ``rclpy.executors``)."""

from __future__ import annotations

from typing import Any

__all__ = [
    "ExternalShutdownException",
    "InvalidNamespaceException",
    "InvalidNodeNameException",
    "InvalidParameterTypeException",
    "InvalidParameterValueException",
    "InvalidServiceNameException",
    "InvalidTopicNameException",
    "NotInitializedException",
    "ParameterAlreadyDeclaredException",
    "ParameterImmutableException",
    "ParameterNotDeclaredException",
    "ParameterUninitializedException",
    "ROSInterruptException",
]


class NotInitializedException(Exception):
    """The context was not initialised (call ``init()`` first) or is already shut down."""

    def __init__(self, msg: str = "rclpy.init() has not been called") -> None:
        super().__init__(msg)


class ROSInterruptException(Exception):
    """The context was shut down while waiting."""


class ExternalShutdownException(Exception):
    """Raised from ``spin`` when the context was shut down from outside (SIGTERM, shutdown())."""


class _NameException(ValueError):
    kind = "name"

    def __init__(self, name: str, reason: str) -> None:
        self.name = name
        self.reason = reason
        super().__init__(f"Invalid {self.kind} {name!r}: {reason}")


class InvalidNodeNameException(_NameException):
    kind = "node name"


class InvalidNamespaceException(_NameException):
    kind = "namespace"


class InvalidTopicNameException(_NameException):
    kind = "topic name"


class InvalidServiceNameException(_NameException):
    kind = "service name"


class ParameterNotDeclaredException(Exception):
    """A parameter was used without being declared."""

    def __init__(self, parameters: Any) -> None:
        self.parameters = parameters
        super().__init__(f"Invalid access to undeclared parameter(s): {parameters}")


class ParameterAlreadyDeclaredException(Exception):
    """A parameter was declared twice."""

    def __init__(self, parameters: Any) -> None:
        self.parameters = parameters
        super().__init__(f"Parameter(s) already declared: {parameters}")


class InvalidParameterValueException(Exception):
    """A value was refused (descriptor constraint or an on-set callback); carries the reason."""

    def __init__(self, parameter: str, value: Any, reason: str) -> None:
        self.parameter = parameter
        self.value = value
        self.reason = reason
        super().__init__(f"Invalid parameter value ({value!r}) for parameter '{parameter}'. "
                         f"Reason: {reason}")


class InvalidParameterTypeException(TypeError):
    """A value of the wrong type for a statically typed parameter."""

    def __init__(self, parameter: Any, expected_type: Any) -> None:
        self.parameter = parameter
        self.expected_type = expected_type
        name = getattr(parameter, "name", parameter)
        got = getattr(parameter, "type_", None)
        super().__init__(f"Trying to set parameter '{name}' to a value of type {got}, "
                         f"expected {expected_type}")


class ParameterImmutableException(Exception):
    """A read-only parameter was set."""

    def __init__(self, parameter_name: str) -> None:
        self.parameter_name = parameter_name
        super().__init__(f"Attempted to modify read-only parameter '{parameter_name}'")


class ParameterUninitializedException(Exception):
    """A statically typed parameter declared without a value was read."""

    def __init__(self, parameter_name: str) -> None:
        self.parameter_name = parameter_name
        super().__init__(f"The parameter '{parameter_name}' is not initialized")
