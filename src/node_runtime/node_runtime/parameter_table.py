"""A node's parameters as a table its class holds, declared from it when the node starts.

A node class that lists its parameters in ``PARAMETERS`` (a tuple of
:class:`ParameterSpec`) declares them with :func:`declare_parameter_table`, and the
executable's ``--help`` (:mod:`.usage`) lists them without starting the node or any
middleware. The descriptors are the runtime's own ``ParameterDescriptor`` messages, so the
same table serves rclpy and the embedded runtime (in the spirit of
generate_parameter_library, without code generation)::

    class Talker(rt.Node):
        NODE_NAME = "talker"
        PARAMETERS = (ParameterSpec("period", 0.5, "publishing period, s",
                                    range=(0.001, 10.0)),)

        def __init__(self):
            super().__init__(self.NODE_NAME)
            values = declare_parameter_table(self, self.PARAMETERS)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

__all__ = ["ParameterSpec", "declare_parameter_table", "format_value", "type_name"]


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter: name, default value, description and constraints.

    ``range`` is ``(from, to)`` or ``(from, to, step)``, inclusive; it becomes an
    ``integer_range`` for an int default and a ``floating_point_range`` for a float one.
    """

    name: str
    default: Any
    description: str = ""
    range: tuple[float, float] | tuple[float, float, float] | None = None
    read_only: bool = False

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("ParameterSpec.name must be a non-empty string")
        if self.range is not None:
            if len(self.range) not in (2, 3):
                raise ValueError(f"ParameterSpec {self.name!r}: range must be (from, to) or "
                                 f"(from, to, step), got {self.range!r}")
            if type_name(self.default) not in ("integer", "double"):
                raise ValueError(f"ParameterSpec {self.name!r}: a range needs an integer or "
                                 f"double default, got {self.default!r}")

    def descriptor(self) -> Any:
        """The ``rcl_interfaces/msg/ParameterDescriptor`` of this parameter."""
        import node_runtime as rt

        def message(name: str) -> Any:
            return rt.get_message(f"rcl_interfaces/msg/{name}")

        descriptor = message("ParameterDescriptor")(description=self.description,
                                                    read_only=self.read_only)
        if self.range is not None:
            lo, hi, *rest = self.range
            step = rest[0] if rest else 0
            if type_name(self.default) == "integer":
                descriptor.integer_range = [message("IntegerRange")(
                    from_value=int(lo), to_value=int(hi), step=int(step))]
            else:
                descriptor.floating_point_range = [message("FloatingPointRange")(
                    from_value=float(lo), to_value=float(hi), step=float(step))]
        return descriptor


def declare_parameter_table(node: Any, table: Sequence[ParameterSpec]) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node`` (overrides from the command line
    apply, as for ``declare_parameter``); returns name -> value."""
    declared = node.declare_parameters(
        "", [(spec.name, spec.default, spec.descriptor()) for spec in table])
    return {p.name: p.value for p in declared}


_SCALARS = ((bool, "bool"), (int, "integer"), (float, "double"), (str, "string"),
            (bytes, "byte"))


def type_name(value: Any) -> str:
    """The ROS 2 parameter type of a Python value, as ``ros2 param describe`` names it
    (``double``, ``integer_array``, ...); ``not set`` for None. A ``Parameter.Type`` (a
    typed parameter without a default) gives its own name."""
    if value is None:
        return "not set"
    if isinstance(value, Enum):
        return value.name.lower()
    for cls, name in _SCALARS:
        if isinstance(value, cls) and name != "byte":
            return name
    if isinstance(value, (list, tuple)):
        for cls, name in _SCALARS:
            if value and all(isinstance(v, cls) and (cls is not int or not isinstance(v, bool))
                             for v in value):
                return f"{name}_array"
        return "array"
    raise TypeError(f"{value!r} is not a parameter value")


def format_value(value: Any) -> str:
    """A value as it is written after ``-p name:=`` (YAML): ``1.0``, ``true``, ``[1, 2]``;
    ``(none)`` for a typed parameter without a default."""
    if value is None or isinstance(value, Enum):
        return "(none)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value if value and value.strip() == value and " " not in value else repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return repr(value)
