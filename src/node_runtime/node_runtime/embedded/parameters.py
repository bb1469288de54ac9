"""Parameters with rclpy's semantics: ``Parameter`` (``rclpy.parameter``), descriptor
checks (type, read-only, integer/floating-point ranges) and parameter files.

Reasons returned for refused values name the parameter and the constraint; nothing here
mutates state: :func:`check_descriptor` is a pure function the node calls before it
applies anything.
"""

from __future__ import annotations

import array
import math
import re
from enum import Enum
from pathlib import Path
from typing import Any

import yaml

from heli_contract.bounded_yaml import load_yaml, read_yaml_file

from .messages import Message, get_message

__all__ = [
    "Parameter",
    "ParameterFileError",
    "check_descriptor",
    "load_parameter_file",
    "match_node_key",
    "value_from_yaml",
]


def _msg(name: str) -> type[Message]:
    return get_message(f"rcl_interfaces/msg/{name}")


class Parameter:
    """A named, typed parameter value (``rclpy.parameter.Parameter``)."""

    class Type(Enum):
        NOT_SET = 0
        BOOL = 1
        INTEGER = 2
        DOUBLE = 3
        STRING = 4
        BYTE_ARRAY = 5
        BOOL_ARRAY = 6
        INTEGER_ARRAY = 7
        DOUBLE_ARRAY = 8
        STRING_ARRAY = 9

        @classmethod
        def from_parameter_value(cls, value: Any) -> Parameter.Type:
            """Infer the type of a Python value, as rclpy does."""
            if value is None:
                return cls.NOT_SET
            if isinstance(value, bool):
                return cls.BOOL
            if isinstance(value, int):
                return cls.INTEGER
            if isinstance(value, float):
                return cls.DOUBLE
            if isinstance(value, str):
                return cls.STRING
            if isinstance(value, (list, tuple, array.array)):
                if all(isinstance(v, bytes) for v in value):
                    return cls.BYTE_ARRAY
                if all(isinstance(v, bool) for v in value):
                    return cls.BOOL_ARRAY
                if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
                    return cls.INTEGER_ARRAY
                if all(isinstance(v, float) for v in value):
                    return cls.DOUBLE_ARRAY
                if all(isinstance(v, str) for v in value):
                    return cls.STRING_ARRAY
                raise TypeError(f"The given value is not a list of one of the allowed "
                                f"types: {value!r}")
            raise TypeError(f"The given value is not one of the allowed types: {value!r}")

        def check(self, value: Any) -> bool:
            T = Parameter.Type
            seq = isinstance(value, (list, tuple, array.array))
            return {
                T.NOT_SET: value is None,
                T.BOOL: isinstance(value, bool),
                T.INTEGER: isinstance(value, int) and not isinstance(value, bool),
                T.DOUBLE: isinstance(value, float),
                T.STRING: isinstance(value, str),
                T.BYTE_ARRAY: seq and all(isinstance(v, bytes) for v in value),
                T.BOOL_ARRAY: seq and all(isinstance(v, bool) for v in value),
                T.INTEGER_ARRAY: seq and all(isinstance(v, int) and not isinstance(v, bool)
                                             for v in value),
                T.DOUBLE_ARRAY: seq and all(isinstance(v, float) for v in value),
                T.STRING_ARRAY: seq and all(isinstance(v, str) for v in value),
            }[self]

        def __str__(self) -> str:
            return f"Type.{self.name}"

    def __init__(self, name: str, type_: Parameter.Type | None = None,
                 value: Any = None) -> None:
        if type_ is None:
            type_ = Parameter.Type.from_parameter_value(value)
        if not isinstance(type_, Parameter.Type):
            raise TypeError("type must be an instance of Parameter.Type")
        if not type_.check(value):
            raise ValueError(f"Type {type_} and value {value!r} are incompatible "
                             f"(parameter '{name}')")
        if isinstance(value, (tuple, array.array)):
            value = list(value)
        self._name = name
        self._type_ = type_
        self._value = value

    @property
    def name(self) -> str:
        return self._name

    @property
    def type_(self) -> Parameter.Type:
        return self._type_

    @property
    def value(self) -> Any:
        return self._value

    def get_descriptor(self) -> Message:
        return _msg("ParameterDescriptor")(name=self._name, type=self._type_.value)

    def get_parameter_value(self) -> Message:
        """rcl_interfaces/msg/ParameterValue of this parameter."""
        T = Parameter.Type
        pv = _msg("ParameterValue")(type=self._type_.value)
        v = self._value
        if self._type_ is T.BOOL:
            pv.bool_value = v
        elif self._type_ is T.INTEGER:
            pv.integer_value = v
        elif self._type_ is T.DOUBLE:
            pv.double_value = v
        elif self._type_ is T.STRING:
            pv.string_value = v
        elif self._type_ is T.BYTE_ARRAY:
            pv.byte_array_value = list(v)
        elif self._type_ is T.BOOL_ARRAY:
            pv.bool_array_value = list(v)
        elif self._type_ is T.INTEGER_ARRAY:
            pv.integer_array_value = list(v)
        elif self._type_ is T.DOUBLE_ARRAY:
            pv.double_array_value = list(v)
        elif self._type_ is T.STRING_ARRAY:
            pv.string_array_value = list(v)
        return pv

    def to_parameter_msg(self) -> Message:
        return _msg("Parameter")(name=self._name, value=self.get_parameter_value())

    @classmethod
    def from_parameter_msg(cls, msg: Message) -> Parameter:
        return cls(msg.name, Parameter.Type(msg.value.type),
                   parameter_value_to_python(msg.value))

    def __repr__(self) -> str:
        return f"Parameter(name={self._name!r}, type_={self._type_}, value={self._value!r})"

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Parameter) and self._name == other._name
                and self._type_ == other._type_ and self._value == other._value)

    __hash__ = None  # type: ignore[assignment]


def parameter_value_to_python(pv: Message) -> Any:
    """Python value of an rcl_interfaces/msg/ParameterValue (lists for arrays)."""
    T = Parameter.Type
    try:
        t = T(pv.type)
    except ValueError:
        raise ValueError(f"unknown parameter type {pv.type}") from None
    return {
        T.NOT_SET: lambda: None,
        T.BOOL: lambda: pv.bool_value,
        T.INTEGER: lambda: pv.integer_value,
        T.DOUBLE: lambda: pv.double_value,
        T.STRING: lambda: pv.string_value,
        T.BYTE_ARRAY: lambda: list(pv.byte_array_value),
        T.BOOL_ARRAY: lambda: list(pv.bool_array_value),
        T.INTEGER_ARRAY: lambda: list(pv.integer_array_value),
        T.DOUBLE_ARRAY: lambda: list(pv.double_array_value),
        T.STRING_ARRAY: lambda: list(pv.string_array_value),
    }[t]()


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def check_descriptor(parameter: Parameter, descriptor: Message, *,
                     declaring: bool = False) -> str | None:
    """Why ``parameter`` violates ``descriptor``, or None when it is acceptable.

    Checks (rclpy order): read-only (except while declaring), the static type unless
    ``dynamic_typing``, then ``integer_range`` / ``floating_point_range`` (bounds
    inclusive; a non-zero ``step`` requires ``from + k*step``).
    """
    name = parameter.name
    if descriptor.read_only and not declaring:
        return f"Trying to set a read-only parameter: {name}."
    T = Parameter.Type
    if not descriptor.dynamic_typing and descriptor.type != T.NOT_SET.value:
        expected = T(descriptor.type)
        uninitialized = declaring and parameter.type_ is T.NOT_SET
        if parameter.type_ is not expected and not uninitialized:
            return (f"Wrong parameter type for '{name}': expected {expected}, "
                    f"got {parameter.type_}")
    value = parameter.value
    if parameter.type_ is T.INTEGER and len(descriptor.integer_range):
        r = descriptor.integer_range[0]
        lo, hi = min(r.from_value, r.to_value), max(r.from_value, r.to_value)
        if not lo <= value <= hi:
            return (f"Parameter '{name}' out of range: {value} is not in "
                    f"[{lo}, {hi}]")
        if r.step and value != hi and (value - lo) % r.step:
            return (f"Parameter '{name}' value {value} is not on the step grid "
                    f"{lo} + k*{r.step}")
    if parameter.type_ is T.DOUBLE and len(descriptor.floating_point_range):
        r = descriptor.floating_point_range[0]
        lo, hi = min(r.from_value, r.to_value), max(r.from_value, r.to_value)
        if math.isnan(value):
            return f"Parameter '{name}' value is NaN, not in [{lo}, {hi}]"
        if not (_close(value, lo) or _close(value, hi) or lo <= value <= hi):
            return (f"Parameter '{name}' out of range: {value} is not in "
                    f"[{lo}, {hi}]")
        if r.step and not (_close(value, lo) or _close(value, hi)):
            k = round((value - lo) / r.step)
            if not _close(lo + k * r.step, value):
                return (f"Parameter '{name}' value {value} is not on the step grid "
                        f"{lo} + k*{r.step}")
    return None


def value_from_yaml(text: str) -> Any:
    """A parameter value from its command-line/CLI text, typed as rcl's YAML parser does.

    ``1`` -> int, ``1.0``/``1e-3`` -> float, ``true`` -> bool, ``[1, 2]`` -> int list,
    anything else (including dates and mappings) -> the string itself.
    """
    try:
        value = load_yaml(text)
    except yaml.YAMLError:
        return text
    return _normalize_yaml_value(value, text)


def _normalize_yaml_value(value: Any, text: str | None = None) -> Any:
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list):
        items = [_normalize_yaml_value(v) for v in value]
        if items and all(isinstance(v, float) or (isinstance(v, int) and
                                                  not isinstance(v, bool)) for v in items) \
                and any(isinstance(v, float) for v in items):
            return [float(v) for v in items]  # YAML [1, 2.5] is a double array
        return items
    if value is None and text is not None:
        return text
    return text if text is not None else str(value)


def _one_line(exc: BaseException) -> str:
    """A YAML error's text on one line (PyYAML's spans several)."""
    return " ".join(str(exc).split())


class ParameterFileError(ValueError):
    """A parameter file that cannot be used; the message names the file and the problem."""


def match_node_key(key: str, node_fqn: str) -> bool:
    """Does a parameter-file node key select this node (rcl's rules)?

    A key is a fully qualified node name (a missing leading ``/`` is added, so ``talker``
    means ``/talker``); in it ``*`` matches within one name token and a ``**`` token
    matches any number of tokens: ``/**`` selects every node, ``/**/talker`` every node
    named ``talker`` in any namespace.
    """
    key = key.strip()
    if not key.startswith("/"):
        key = "/" + key
    regex = ""
    for token in key[1:].split("/"):
        if token == "**":
            regex += "(?:/[^/]+)*"
        else:
            regex += "/" + re.escape(token).replace(r"\*", "[^/]*")
    return re.fullmatch(regex, node_fqn) is not None


def _flatten(prefix: str, mapping: dict[Any, Any], out: dict[str, Any],
             source: str) -> None:
    for k, v in mapping.items():
        name = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            _flatten(name, v, out, source)
        else:
            if v is None:
                raise ParameterFileError(f"{source}: parameter '{name}' has no value")
            if isinstance(v, list) and any(x is None or isinstance(x, (dict, list))
                                           for x in v):
                raise ParameterFileError(f"{source}: parameter '{name}' must be a scalar or "
                                         f"a list of scalars, got {v!r}")
            value = _normalize_yaml_value(v)
            if isinstance(value, list) and len({type(x) for x in value}) > 1:
                raise ParameterFileError(f"{source}: parameter '{name}' mixes types in a "
                                         f"list: {v!r}")
            out[name] = value


def load_parameter_file(path: str | Path) -> list[tuple[str, dict[str, Any]]]:
    """Parse a ROS 2 parameter file into (node key, {parameter: value}) in file order.

    The layout is ``<node key>: {ros__parameters: {...}}``; nested mappings flatten to
    dotted names. A missing file, bad YAML, a missing ``ros__parameters`` or a value that
    is no parameter value (empty, a list of mixed types, of lists or of mappings) raises
    ParameterFileError naming the file (and the parameter).
    """
    path = Path(path)
    try:
        doc = load_yaml(read_yaml_file(path))
    except OSError as exc:
        raise ParameterFileError(f"cannot read parameter file {path}: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ParameterFileError(f"parameter file {path} is not UTF-8 text: {exc}") from None
    except yaml.YAMLError as exc:
        raise ParameterFileError(f"parameter file {path} is not valid YAML: "
                                 f"{_one_line(exc)}") from None
    if doc is None:
        return []
    if not isinstance(doc, dict):
        raise ParameterFileError(f"parameter file {path}: top level must be a mapping of "
                                 "node names")
    entries: list[tuple[str, dict[str, Any]]] = []

    def walk(prefix: str, mapping: dict) -> None:
        for key, body in mapping.items():
            key = str(key)
            name = f"{prefix}/{key.strip('/')}" if prefix else key
            if not isinstance(body, dict):
                raise ParameterFileError(f"parameter file {path}: entry {name!r} has no "
                                         "'ros__parameters' mapping")
            if "ros__parameters" not in body:
                walk(name, body)  # a namespace level: <ns>: {<node>: {ros__parameters}}
                continue
            params = body["ros__parameters"] or {}
            if not isinstance(params, dict):
                raise ParameterFileError(f"parameter file {path}: {name!r}.ros__parameters "
                                         "must be a mapping")
            flat: dict[str, Any] = {}
            _flatten("", params, flat, str(path))
            entries.append((name, flat))

    walk("", doc)
    return entries
