"""The contract's messages to and from arrays, with the checks that drop malformed ones.

Every message of one sample ``k`` carries its sim-time stamp ``t_k`` (``docs/graph.md``):
``JointState`` and ``DiagnosticArray`` in ``header.stamp``; ``Float64MultiArray``, which
has no header, as the label of its one layout dimension, ``"stamp_ns=<t_k in ns>"``
(:data:`STAMP_LABEL_PREFIX`). A generic subscriber sees an ordinary two-element array.

The ``read_*`` functions check what a receiver needs (finite values, two of them, the
joint names ``[pitch, yaw]`` in order) and raise :class:`MessageError` with the reason;
the receiving node counts, drops and reports it and holds its last good value. The
``make_*`` functions build the runtime's message classes (``node_runtime.msg``),
default-constructed and assigned field by field, as rclpy messages are.

A node that publishes one of these every sample keeps a ``Reused*`` object per topic:
called like the ``make_*`` function, it returns one message object, built on the first
call and then updated in place (only the fields that carry the sample). Publishing
serialises the message, or copies it for a subscriber in the same process, before
``publish`` returns (rclpy's and the embedded runtime's publishers alike), so the next
sample's update cannot reach a message already published; the returned message is only
for handing to ``publish``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from heli_contract.diagnostics import (
    HARDWARE_ID,
    StatusFields,
    encode_status,
    status_header,
    value_text,
)
from heli_contract.topics import JOINT_NAMES

__all__ = [
    "STAMP_LABEL_PREFIX",
    "ArraySample",
    "JointSample",
    "MessageError",
    "ReusedDiagnosticArray",
    "ReusedFloatArray",
    "ReusedJointState",
    "make_diagnostic_array",
    "make_float_array",
    "make_joint_state",
    "read_float_array",
    "read_joint_state",
    "stamp_label",
    "stamp_ns",
]

#: Label prefix of a ``Float64MultiArray``'s one dimension that carries the sample stamp.
STAMP_LABEL_PREFIX = "stamp_ns="

FloatArray = NDArray[np.float64]


class MessageError(ValueError):
    """A message that a receiver drops: the reason, naming the field."""


@dataclass(frozen=True)
class JointSample:
    """A checked ``JointState``: its stamp (ns of sim time) and two-vectors.

    ``velocity`` is ``None`` for a message that carries no velocities (a ``setpoint``).
    """

    stamp_ns: int
    position: FloatArray
    velocity: FloatArray | None


@dataclass(frozen=True)
class ArraySample:
    """A checked two-element ``Float64MultiArray``: its stamp (``None`` when it has no
    stamp label) and values."""

    stamp_ns: int | None
    values: FloatArray


def stamp_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_label(ns: int) -> str:
    """The layout label that stamps a ``Float64MultiArray`` with ``ns``."""
    return f"{STAMP_LABEL_PREFIX}{int(ns)}"


def _pair(field: str, values: Sequence[float]) -> FloatArray:
    if len(values) != 2:
        raise MessageError(f"{field}: expected 2 values, got {len(values)}")
    first, second = float(values[0]), float(values[1])
    if not (math.isfinite(first) and math.isfinite(second)):
        raise MessageError(f"{field}: values must be finite, got {[first, second]}")
    return np.array((first, second))


def read_joint_state(msg: Any, *, velocity: bool = True) -> JointSample:
    """Check a ``joint_states`` (``velocity=True``) or ``setpoint`` message.

    Raises:
        MessageError: names other than ``[pitch, yaw]`` in that order, not two finite
            positions (and velocities, when asked for), or a negative stamp.
    """
    names = tuple(msg.name)
    if names != JOINT_NAMES:
        raise MessageError(f"name: expected {list(JOINT_NAMES)}, got {list(names)}")
    position = _pair("position", msg.position)
    rates = _pair("velocity", msg.velocity) if velocity else None
    ns = stamp_ns(msg.header.stamp)
    if ns < 0:
        raise MessageError(f"header.stamp: must not be negative, got {ns} ns")
    return JointSample(ns, position, rates)


def read_float_array(msg: Any) -> ArraySample:
    """Check a ``motor_voltages`` or ``disturbance`` message.

    Raises:
        MessageError: not two finite values, or a stamp label that is no integer.
    """
    values = _pair("data", msg.data)
    dims = msg.layout.dim
    ns: int | None = None
    if len(dims) >= 1 and dims[0].label.startswith(STAMP_LABEL_PREFIX):
        text = dims[0].label[len(STAMP_LABEL_PREFIX):]
        try:
            ns = int(text)
        except ValueError:
            raise MessageError(f"layout.dim[0].label: stamp {text!r} is not an integer"
                               " number of nanoseconds") from None
        if ns < 0:
            raise MessageError(f"layout.dim[0].label: stamp must not be negative, got {ns}")
    return ArraySample(ns, values)


def _set_stamp(stamp: Any, ns: int) -> None:
    """A ``builtin_interfaces/Time`` set to ``ns``."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def make_joint_state(ns: int, position: Sequence[float],
                     velocity: Sequence[float] | None = None) -> Any:
    """A ``JointState`` stamped ``ns``, names ``[pitch, yaw]``."""
    from node_runtime.msg import JointState

    msg = JointState()
    msg.name = list(JOINT_NAMES)
    _set_stamp(msg.header.stamp, ns)
    msg.position = [float(position[0]), float(position[1])]
    if velocity is not None:
        msg.velocity = [float(velocity[0]), float(velocity[1])]
    return msg


def make_float_array(ns: int | None, values: Sequence[float]) -> Any:
    """A two-element ``Float64MultiArray`` stamped ``ns`` through its layout (an empty
    layout when ``ns`` is None)."""
    from node_runtime.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    if ns is not None:
        dim = MultiArrayDimension()
        dim.label = stamp_label(ns)
        dim.size = 2
        dim.stride = 2
        msg.layout.dim = [dim]
    msg.data = [float(values[0]), float(values[1])]
    return msg


def make_diagnostic_array(ns: int, statuses: Sequence[StatusFields]) -> Any:
    """A ``DiagnosticArray`` stamped ``ns`` with one ``DiagnosticStatus`` per entry of
    ``statuses`` (:func:`heli_contract.diagnostics.encode_status` makes them)."""
    from node_runtime.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    msg = DiagnosticArray()
    _set_stamp(msg.header.stamp, ns)
    out = []
    for fields in statuses:
        status = DiagnosticStatus()
        status.level = bytes([fields.level])  # a `byte` field: bytes of length 1, as in rclpy
        status.name = fields.name
        status.message = fields.message
        status.hardware_id = fields.hardware_id
        entries = []
        for key, value in fields.values:
            kv = KeyValue()
            kv.key, kv.value = key, value
            entries.append(kv)
        status.values = entries
        out.append(status)
    msg.status = out
    return msg


def _set_pair(values: Any, pair: Sequence[float]) -> None:
    """The two elements of a two-element ``float64[]`` field (an ``array.array``, in
    rclpy and the embedded runtime alike) set in place."""
    values[0] = float(pair[0])
    values[1] = float(pair[1])


class ReusedJointState:
    """:func:`make_joint_state` for a publisher of one sample after another: one
    ``JointState``, its stamp, positions and velocities updated in place."""

    def __init__(self) -> None:
        self._msg: Any = None

    def __call__(self, ns: int, position: Sequence[float],
                 velocity: Sequence[float] | None = None) -> Any:
        msg = self._msg
        if msg is None or (velocity is None) != (len(msg.velocity) == 0):
            msg = self._msg = make_joint_state(ns, position, velocity)
            return msg
        _set_stamp(msg.header.stamp, ns)
        _set_pair(msg.position, position)
        if velocity is not None:
            _set_pair(msg.velocity, velocity)
        return msg


class ReusedFloatArray:
    """:func:`make_float_array` for a publisher of one sample after another: one
    ``Float64MultiArray``, its stamp label and values updated in place."""

    def __init__(self) -> None:
        self._msg: Any = None

    def __call__(self, ns: int | None, values: Sequence[float]) -> Any:
        msg = self._msg
        if msg is None or (ns is None) != (len(msg.layout.dim) == 0):
            msg = self._msg = make_float_array(ns, values)
            return msg
        if ns is not None:
            msg.layout.dim[0].label = stamp_label(ns)
        _set_pair(msg.data, values)
        return msg


class ReusedDiagnosticArray:
    """:func:`make_diagnostic_array` of one status for a publisher of one sample after
    another: one ``DiagnosticArray``, rebuilt when the status's name, hardware id or keys
    (in order) change, else its stamp, level, message and values updated in place.

    Called with a status's fields (:func:`~heli_contract.diagnostics.encode_status`), or
    through :meth:`encode` with the step's diagnostics themselves, which formats only the
    values that changed since the last :meth:`encode`.
    """

    def __init__(self) -> None:
        self._msg: Any = None
        self._shape: tuple[str, str, int] = ("", "", -1)  # name, hardware id, key count
        self._keys: tuple[str, ...] | None = None  # of the last encode(), in order
        self._raw: list[object] = []  # its values

    def __call__(self, ns: int, fields: StatusFields) -> Any:
        self._keys = None
        msg = self._msg
        if (fields.name, fields.hardware_id, len(fields.values)) == self._shape:
            status = msg.status[0]
            for kv, (key, text) in zip(status.values, fields.values, strict=True):
                if kv.key != key:
                    break
                if kv.value != text:  # most values are the last sample's
                    kv.value = text
            else:
                _set_stamp(msg.header.stamp, ns)
                status.level = bytes([fields.level])
                status.message = fields.message
                return msg
        msg = self._msg = make_diagnostic_array(ns, [fields])
        self._shape = (fields.name, fields.hardware_id, len(fields.values))
        return msg

    def encode(self, ns: int, diagnostics: Mapping[str, object], node: str,
               warning: str = "") -> Any:
        """``self(ns, encode_status(diagnostics, node, warning))``: the same message.

        A value equal to the last call's value of the same key, of the same plain type
        (``str``, ``int``, ``bool``, a non-zero ``float``: ``0.0`` and ``-0.0`` are equal
        but read differently), keeps its text; any other is formatted again."""
        keys = tuple(diagnostics)
        raw = list(diagnostics.values())
        if keys != self._keys or (node, HARDWARE_ID) != self._shape[:2]:
            msg = self(ns, encode_status(diagnostics, node, warning))
            self._keys, self._raw = keys, raw
            return msg
        msg = self._msg
        status = msg.status[0]
        for kv, val, last in zip(status.values, raw, self._raw, strict=True):
            kind = type(val)
            if kind is type(last) and kind in _PLAIN and val == last and \
                    (kind is not float or val):
                continue
            kv.value = value_text(val)
        self._raw = raw
        level, message = status_header(diagnostics, warning)
        _set_stamp(msg.header.stamp, ns)
        status.level = bytes([level])
        status.message = message
        return msg


#: Value types whose equal values have equal texts (floats apart from 0.0 and -0.0).
_PLAIN = frozenset({str, int, bool, float})
