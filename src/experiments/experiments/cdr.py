"""Bulk decoding of fixed-layout CDR messages with numpy.

Deserialising a long bag message by message (``rosbags``' deserialiser) is too slow for
an hour at 100 Hz (1.4 M messages; ``docs/experiments.md``, "Speed"). The messages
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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FixedLayout",
    "decode_fixed",
    "encode_diagnostic_array",
    "encode_diagnostic_arrays",
    "encode_fixed",
    "layout_clock",
    "layout_float64_multiarray",
    "layout_joint_state",
]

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
    names: tuple[str, ...] = ()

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

    def count(self, element_bytes: int) -> int:
        """A sequence count, refused when ``count * element_bytes`` runs past the data."""
        self.align(4)
        at = self.pos
        value = self.u32()
        if value * element_bytes > len(self.data) - self.pos:
            raise ValueError(f"invalid sequence length {value} at offset {at}: only"
                             f" {len(self.data) - self.pos} bytes follow")
        return value

    def string(self) -> str:
        length = self.count(1)
        start = self.pos
        self.pos += length
        return bytes(self.data[start:start + max(0, length - 1)]).decode("utf-8")

    def float64_seq(self) -> tuple[int, int]:
        count = self.count(8)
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
    names = tuple(w.string() for _ in range(w.count(4)))
    arrays = {"position": w.float64_seq(), "velocity": w.float64_seq(),
              "effort": w.float64_seq()}
    if w.pos != len(data):
        raise ValueError(f"JointState: walked {w.pos} of {len(data)} bytes")
    return FixedLayout(len(data), stamp, arrays, names)


def layout_float64_multiarray(data: bytes) -> FixedLayout:
    """Layout of a serialised ``std_msgs/msg/Float64MultiArray``."""
    w = _Walker(data)
    for _ in range(w.count(12)):  # layout.dim[]: label, size, stride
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


# --------------------------------------------------------------------------- encoding
#
# Writing a bag message by message through ``rosbags``' serialiser costs about 150 µs a
# step for the five messages of a step (most of it the diagnostics' KeyValue objects),
# more than the closed-loop step itself. The encoders below write the same bytes
# faster: the fixed-layout topics from a template that ``rosbags`` serialised, the
# diagnostics with a small string-only CDR writer. ``test/integration/experiments``
# checks both byte for byte against ``rosbags``' serialiser, and the bag writer can be
# told to use ``rosbags`` for everything (``write_run_bag(..., serializer="rosbags")``).


def encode_fixed(template: bytes, layout: FixedLayout, stamp_ns: np.ndarray | None,
                 arrays: dict[str, np.ndarray]) -> np.ndarray:
    """``n`` messages of ``template``'s layout with their stamps and float64 fields set.

    Args:
        template: One message serialised by ``rosbags`` with the wanted non-numeric
            content (names, frame id) and array lengths.
        layout: ``template``'s layout (:func:`layout_joint_state` etc.).
        stamp_ns: ``(n,)`` int64 stamps, or ``None`` for a type without a stamp.
        arrays: ``{field: (n, count)}`` values for each float64 field of ``layout``.

    Returns:
        ``(n, L)`` uint8 matrix, one serialised message per row.
    """
    n = next(iter(arrays.values())).shape[0] if arrays else int(np.asarray(stamp_ns).shape[0])
    rows = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
    if layout.stamp is not None:
        if stamp_ns is None:
            raise ValueError("stamp_ns: this layout has a stamp")
        stamp = np.asarray(stamp_ns, dtype=np.int64)
        s = layout.stamp
        rows[:, s:s + 4] = (stamp // 1_000_000_000).astype("<i4").view(np.uint8).reshape(n, 4)
        rows[:, s + 4:s + 8] = (stamp % 1_000_000_000).astype("<u4").view(np.uint8).reshape(n, 4)
    for name, (off, count) in layout.arrays.items():
        values = np.asarray(arrays.get(name, np.zeros((n, count))), dtype="<f8")
        if values.shape != (n, count):
            raise ValueError(f"{name}: expected shape ({n}, {count}), got {values.shape}")
        rows[:, off:off + 8 * count] = np.ascontiguousarray(values).view(np.uint8).reshape(n, -1)
    return rows


def layout_clock(data: bytes) -> FixedLayout:
    """Layout of a serialised ``rosgraph_msgs/msg/Clock`` (a bare stamp)."""
    if bytes(data[:4]) not in _LE_HEADERS or len(data) != 12:
        raise ValueError("Clock: expected 12 bytes of little-endian CDR")
    return FixedLayout(12, 4, {})


_PADS = (b"", b"\x00", b"\x00\x00", b"\x00\x00\x00")
_U32 = struct.Struct("<I")


def _cdr_string(text: str) -> bytes:
    """A CDR string without its alignment: uint32 length with the NUL, bytes, NUL."""
    raw = text.encode("utf-8")
    return _U32.pack(len(raw) + 1) + raw + b"\x00"


def encode_diagnostic_array(stamp_ns: int, level: int, name: str, message: str,
                            hardware_id: str, values: list[tuple[str, str]],
                            frame_id: str = "", *,
                            cache: dict[str, bytes] | None = None) -> bytes:
    """A ``diagnostic_msgs/msg/DiagnosticArray`` holding one ``DiagnosticStatus``.

    Same bytes as ``rosbags``' serialiser (little-endian CDR): header stamp and frame
    id, one status with ``level`` (uint8), ``name``, ``message``, ``hardware_id`` and the
    ``values`` as ``KeyValue`` string pairs. Every string is 4-aligned relative to the
    byte after the encapsulation header; nothing else needs alignment. ``cache`` keeps
    the encoded strings between calls (pass the same dict for many messages).
    """
    cache = cache if cache is not None else {}
    parts = [b"\x00\x01\x00\x00",
             struct.pack("<iI", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)]
    enc = _cdr_string(frame_id)  # at 12: 4-aligned already
    parts.append(enc)
    pos = 12 + len(enc)  # absolute; alignment is relative to 4, which is itself 4-aligned
    pad = -pos & 3
    parts.append(_PADS[pad] + _U32.pack(1) + struct.pack("<B", level))  # status[] length, level
    pos += pad + 5
    for text in (name, message, hardware_id):
        enc = _cdr_string(text)
        pad = -pos & 3
        parts.append(_PADS[pad])
        parts.append(enc)
        pos += pad + len(enc)
    pad = -pos & 3
    parts.append(_PADS[pad] + _U32.pack(len(values)))
    pos += pad + 4
    for key, value in values:
        key_enc = cache.get(key)
        if key_enc is None:
            key_enc = cache[key] = _cdr_string(key)
        pad = -pos & 3
        parts.append(_PADS[pad])
        parts.append(key_enc)
        pos += pad + len(key_enc)
        raw = value.encode("utf-8")
        pad = -pos & 3
        parts.append(_PADS[pad] + _U32.pack(len(raw) + 1) + raw + b"\x00")
        pos += pad + len(raw) + 5
    return b"".join(parts)


def encode_diagnostic_arrays(stamps_ns: Sequence[int], levels: Sequence[int], name: str,
                             messages: Sequence[str], hardware_id: str, keys: Sequence[str],
                             columns: Sequence[Sequence[str]],
                             frame_id: str = "") -> list[bytes]:
    """Many :func:`encode_diagnostic_array` messages at once, with numpy.

    Every message has the same ``keys``; ``columns[j][i]`` is key ``j``'s value in message
    ``i``. The positions of every field follow from the string lengths (each string is
    4-aligned relative to the payload after the encapsulation header), computed key by
    key for all messages together; the bytes are then scattered into one buffer. Same
    bytes as :func:`encode_diagnostic_array`, an order of magnitude faster.
    """
    m = len(stamps_ns)
    if m == 0:
        return []
    if len(columns) != len(keys) or any(len(c) != m for c in columns):
        raise ValueError("columns: expected one column of len(stamps_ns) values per key")

    def pad(pos: np.ndarray) -> np.ndarray:
        return (-pos) & 3

    def encoded(texts: Sequence[str]) -> tuple[list[bytes], np.ndarray]:
        raw = [t.encode("utf-8") for t in texts]
        return raw, np.fromiter((len(r) for r in raw), dtype=np.int64, count=len(raw))

    stamps = np.asarray(stamps_ns, dtype=np.int64)
    fixed_head = _cdr_string(frame_id)  # at 12, so 4-aligned
    pos = np.full(m, 12 + len(fixed_head), dtype=np.int64)
    pos = pos + pad(pos)
    at_count = pos.copy()
    pos = pos + 5  # uint32 status count, uint8 level
    # name, message, hardware_id
    strings: list[tuple[np.ndarray, list[bytes], np.ndarray]] = []
    for texts in ([name] * m, list(messages), [hardware_id] * m):
        raw, lens = encoded(texts)
        pos = pos + pad(pos)
        strings.append((pos.copy(), raw, lens))
        pos = pos + 4 + lens + 1
    pos = pos + pad(pos)
    at_values = pos.copy()
    pos = pos + 4
    key_at, val_at, val_raw, val_lens = [], [], [], []
    for key, column in zip(keys, columns, strict=True):
        enc = _cdr_string(key)
        pos = pos + pad(pos)
        key_at.append((pos.copy(), enc))
        pos = pos + len(enc)
        raw, lens = encoded(column)
        pos = pos + pad(pos)
        val_at.append(pos.copy())
        val_raw.append(raw)
        val_lens.append(lens)
        pos = pos + 4 + lens + 1
    sizes = pos
    base = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    buf = np.zeros(int(sizes.sum()), dtype=np.uint8)

    def put_fixed(where: np.ndarray, data: bytes) -> None:
        row = np.frombuffer(data, dtype=np.uint8)
        buf[(base + where)[:, None] + np.arange(row.size)] = row

    def put_u32(where: np.ndarray, values: np.ndarray) -> None:
        raw4 = values.astype("<u4").view(np.uint8).reshape(-1, 4)
        buf[(base + where)[:, None] + np.arange(4)] = raw4

    def put_strings(where: np.ndarray, raw: list[bytes], lens: np.ndarray) -> None:
        put_u32(where, lens + 1)
        total = int(lens.sum())
        if total:
            starts = base + where + 4
            ends = np.cumsum(lens)
            idx = np.repeat(starts - (ends - lens), lens) + np.arange(total)
            buf[idx] = np.frombuffer(b"".join(raw), dtype=np.uint8)

    put_fixed(np.zeros(m, dtype=np.int64), b"\x00\x01\x00\x00")
    put_u32(np.full(m, 4, dtype=np.int64), stamps // 1_000_000_000)
    put_u32(np.full(m, 8, dtype=np.int64), stamps % 1_000_000_000)
    put_fixed(np.full(m, 12, dtype=np.int64), fixed_head)
    put_u32(at_count, np.ones(m, dtype=np.int64))
    buf[base + at_count + 4] = np.asarray(levels, dtype=np.uint8)
    for where, raw, lens in strings:
        put_strings(where, raw, lens)
    put_u32(at_values, np.full(m, len(keys), dtype=np.int64))
    for (where, enc), v_at, raw, lens in zip(key_at, val_at, val_raw, val_lens, strict=True):
        put_fixed(where, enc)
        put_strings(v_at, raw, lens)
    view = buf.data
    return [view[b:b + n].tobytes() for b, n in zip(base.tolist(), sizes.tolist(), strict=True)]
