"""Bulk decoding of fixed-layout CDR messages with numpy.

Deserialising a long bag message by message (``rosbags``' deserialiser, about 10 µs a
message in Python) is too slow for an hour at 100 Hz (1.4 M messages). The messages
the analysis needs from ``joint_states``, ``setpoint``, ``motor_voltages`` and
``disturbance`` share one byte layout within a topic (same joint names, same array
lengths), so they decode as one ``(n, L)`` byte matrix:

1. walk the first message by the CDR rules (little-endian XCDR1, alignment relative to
   the byte after the 4-byte encapsulation header) to find where its stamp and its
   float64 arrays are;
2. check that every message has the same length and the same bytes outside those
   numeric fields (names, counts, padding): then every message has that layout;
3. read the numeric fields as column views.

Where step 2 fails (a bag whose layout changes), :func:`decode_fixed` returns ``None``
and the caller deserialises message by message with ``rosbags``. Tests check the bulk
result against ``rosbags``' deserialiser.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

__all__ = ["FixedLayout", "decode_fixed", "layout_float64_multiarray", "layout_joint_state"]

_LE_HEADERS = (b"\x00\x01\x00\x00", b"\x00\x01\x00\x01")  # CDR_LE (plain, with options)


@dataclass(frozen=True)
class FixedLayout:
    """Where the numeric fields of one message sit, in bytes from the buffer's start.

    Attributes:
        length: Total message length, bytes.
        stamp: Offset of ``header.stamp`` (int32 sec, uint32 nanosec), or ``None``.
        arrays: ``{field: (offset, count)}`` of each float64 sequence.
    """

    length: int
    stamp: int | None
    arrays: dict[str, tuple[int, int]]

    def numeric_mask(self) -> np.ndarray:
        """Boolean mask of the bytes holding numbers (they may differ between messages)."""
        mask = np.zeros(self.length, dtype=bool)
        if self.stamp is not None:
            mask[self.stamp:self.stamp + 8] = True
        for off, count in self.arrays.values():
            mask[off:off + 8 * count] = True
        return mask


class _Walker:
    """Sequential CDR reader over one message, tracking offsets."""

    def __init__(self, data: bytes):
        if bytes(data[:4]) not in _LE_HEADERS:
            raise ValueError("not little-endian CDR")
        self.data = data
        self.pos = 4

    def align(self, n: int) -> None:
        rel = self.pos - 4
        self.pos += (-rel) % n

    def u32(self) -> int:
        self.align(4)
        (value,) = struct.unpack_from("<I", self.data, self.pos)
        self.pos += 4
        return value

    def string(self) -> None:
        length = self.u32()
        self.pos += length

    def float64_seq(self) -> tuple[int, int]:
        count = self.u32()
        if count:
            self.align(8)
        off = self.pos
        self.pos += 8 * count
        return off, count

    def stamp(self) -> int:
        self.align(4)
        off = self.pos
        self.pos += 8
        return off


def layout_joint_state(data: bytes) -> FixedLayout:
    """Layout of a serialised ``sensor_msgs/msg/JointState``."""
    w = _Walker(data)
    stamp = w.stamp()
    w.string()  # header.frame_id
    for _ in range(w.u32()):  # name[]
        w.string()
    arrays = {"position": w.float64_seq(), "velocity": w.float64_seq(),
              "effort": w.float64_seq()}
    if w.pos != len(data):
        raise ValueError(f"JointState: walked {w.pos} of {len(data)} bytes")
    return FixedLayout(len(data), stamp, arrays)


def layout_float64_multiarray(data: bytes) -> FixedLayout:
    """Layout of a serialised ``std_msgs/msg/Float64MultiArray``."""
    w = _Walker(data)
    for _ in range(w.u32()):  # layout.dim[]: label, size, stride
        w.string()
        w.u32()
        w.u32()
    w.u32()  # layout.data_offset
    arrays = {"data": w.float64_seq()}
    if w.pos != len(data):
        raise ValueError(f"Float64MultiArray: walked {w.pos} of {len(data)} bytes")
    return FixedLayout(len(data), None, arrays)


def decode_fixed(rows: np.ndarray, layout: FixedLayout) -> dict[str, np.ndarray] | None:
    """Decode ``n`` messages of one layout held as a ``(n, L)`` uint8 matrix.

    Returns ``{"stamp_ns": (n,) int64 (if the type has a header), field: (n, count)
    float64, ...}``, or ``None`` if some message's non-numeric bytes differ from the
    first one's (the messages do not share the layout).
    """
    if rows.ndim != 2 or rows.shape[1] != layout.length:
        return None
    fixed = ~layout.numeric_mask()
    if rows.shape[0] and not np.array_equal(rows[:, fixed], np.broadcast_to(
            rows[0, fixed], (rows.shape[0], int(fixed.sum())))):
        return None
    out: dict[str, np.ndarray] = {}
    if layout.stamp is not None:
        s = layout.stamp
        sec = np.ascontiguousarray(rows[:, s:s + 4]).view("<i4")[:, 0].astype(np.int64)
        nsec = np.ascontiguousarray(rows[:, s + 4:s + 8]).view("<u4")[:, 0].astype(np.int64)
        out["stamp_ns"] = sec * 1_000_000_000 + nsec
    for name, (off, count) in layout.arrays.items():
        block = np.ascontiguousarray(rows[:, off:off + 8 * count])
        out[name] = block.view("<f8").reshape(rows.shape[0], count).astype(np.float64)
    return out
