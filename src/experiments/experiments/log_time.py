"""The sample stamp of a serialised message, read from its CDR bytes: a recorded
message's log time (``docs/graph.md``, "Sample stamps").

``JointState`` and ``DiagnosticArray`` carry it in ``header.stamp``, ``Clock`` is one,
``Float64MultiArray`` carries it as the label of its one layout dimension
(``stamp_ns=<ns>``, :data:`heli_nodes.messages.STAMP_LABEL_PREFIX`). Reading it from the
bytes costs no deserialisation; a message without a stamp gives ``None`` (the recorder
then logs it at the latest ``clock``).
"""

from __future__ import annotations

import struct

from heli_nodes.messages import STAMP_LABEL_PREFIX

__all__ = ["STAMPED_TYPES", "sample_stamp_ns"]

#: Types whose serialised form starts with a ``builtin_interfaces/Time`` (a header's
#: stamp, or the clock itself).
_TIME_FIRST = frozenset({"sensor_msgs/msg/JointState", "diagnostic_msgs/msg/DiagnosticArray",
                         "rosgraph_msgs/msg/Clock"})
_LABELLED = "std_msgs/msg/Float64MultiArray"
#: Every type :func:`sample_stamp_ns` reads a stamp from.
STAMPED_TYPES = _TIME_FIRST | {_LABELLED}
_PREFIX = STAMP_LABEL_PREFIX.encode()


def sample_stamp_ns(msgtype: str, data: bytes | memoryview) -> int | None:
    """The sim-time stamp, ns, of a CDR-serialised message of ``msgtype``; ``None`` for a
    type without one, a ``Float64MultiArray`` without the stamp label, or bytes that do
    not hold one (too short, a negative stamp, a label that is no integer)."""
    if len(data) < 12 or msgtype not in STAMPED_TYPES:
        return None
    order = "<" if data[1] & 1 else ">"  # CDR_LE / PL_CDR_LE have the low bit set
    if msgtype in _TIME_FIRST:
        sec, nanosec = struct.unpack_from(order + "iI", data, 4)
        ns = sec * 1_000_000_000 + nanosec
        return ns if ns >= 0 and nanosec < 1_000_000_000 else None
    (dims,) = struct.unpack_from(order + "I", data, 4)
    if dims < 1:
        return None
    (length,) = struct.unpack_from(order + "I", data, 8)
    label = bytes(data[12:12 + max(0, length - 1)])
    if len(label) != length - 1 or not label.startswith(_PREFIX):
        return None
    digits = label[len(_PREFIX):]
    return int(digits) if digits.isdigit() else None
