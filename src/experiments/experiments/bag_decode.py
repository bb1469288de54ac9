"""Decoding raw payloads (:class:`~experiments.bag_raw.RawTopic`) into arrays.

Fixed-layout topics (``JointState``, ``Float64MultiArray``) are decoded in bulk when
every message of the topic has one length (:mod:`experiments.cdr`); the diagnostics
values the analysis needs are found and parsed in the ``DiagnosticArray`` bytes with
numpy (:func:`scan_diagnostics`). A topic that does not fit, and ``exact=True``, is
deserialised message by message with ``rosbags``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from experiments.bag_common import BagError, typestore
from experiments.bag_raw import RawTopic
from experiments.cdr import decode_fixed, layout_float64_multiarray, layout_joint_state
from heli_contract.diagnostics import DIAGNOSTIC_KEYS, status_numbers
from heli_contract.topics import JOINT_NAMES

__all__ = ["decode_arrays", "decode_diagnostics", "decode_joint_states", "scan_diagnostics"]


def decode_joint_states(raw: RawTopic, exact: bool, topic: str) -> dict[str, np.ndarray]:
    """``stamp_ns``, ``position`` and ``velocity`` of every JointState message of a topic."""
    n = len(raw)
    if n == 0:
        return {"stamp_ns": np.zeros(0, np.int64), "position": np.zeros((0, 2)),
                "velocity": np.zeros((0, 2))}
    out = None
    if not exact:
        rows = raw.rows()
        if rows is not None:
            try:
                layout = layout_joint_state(rows[0].tobytes())
            except (ValueError, IndexError, UnicodeDecodeError, struct.error):
                layout = None
            if layout is not None:
                out = decode_fixed(rows, layout)
    if out is not None and layout is not None:
        index = _joint_index(list(layout.names), topic)
        pos = _joint_values(out["position"], index, topic, "position")
        vel = (_joint_values(out["velocity"], index, topic, "velocity")
               if out["velocity"].shape[1] else np.full((n, 2), np.nan))
        return {"stamp_ns": out["stamp_ns"], "position": pos, "velocity": vel}
    ts = typestore()
    stamps = np.empty(n, dtype=np.int64)
    pos = np.full((n, 2), np.nan)
    vel = np.full((n, 2), np.nan)
    for i in range(n):
        msg = _deserialize(ts, raw, i, topic)
        stamps[i] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        index = _joint_index(list(msg.name), topic)
        pos[i] = _joint_values(np.asarray(msg.position), index, topic, "position")
        if len(msg.velocity):
            vel[i] = _joint_values(np.asarray(msg.velocity), index, topic, "velocity")
    return {"stamp_ns": stamps, "position": pos, "velocity": vel}


def _deserialize(ts: Any, raw: RawTopic, i: int, topic: str) -> Any:
    """Message ``i`` of ``raw`` deserialised by ``rosbags``; a payload that is not valid
    CDR of its type (a sequence length past its bytes, a bad string) is a BagError."""
    try:
        return ts.deserialize_cdr(raw.message(i), raw.msgtype)
    except Exception as err:  # rosbags' SerdeError, struct.error, IndexError, ValueError
        raise BagError(f"{topic}: message {i} is not valid CDR of {raw.msgtype}:"
                       f" {type(err).__name__}: {err}") from None


def _joint_index(names: list[str], topic: str) -> list[int]:
    try:
        return [names.index(j) for j in JOINT_NAMES]
    except ValueError:
        raise BagError(f"{topic}: joint names {names} do not include"
                       f" {list(JOINT_NAMES)}") from None


def _joint_values(values: np.ndarray, index: list[int], topic: str, field: str) -> np.ndarray:
    """``values[..., index]`` (the joints' entries), refusing too few values for the names."""
    if values.shape[-1] <= max(index):
        raise BagError(f"{topic}: {field} has {values.shape[-1]} values, fewer than the"
                       f" joint names it goes with")
    return values[..., index]


def decode_arrays(raw: RawTopic, exact: bool, topic: str, width: int = 2) -> np.ndarray:
    """``data`` of every Float64MultiArray message, shape ``(n, width)``."""
    n = len(raw)
    if n == 0:
        return np.zeros((0, width))
    if not exact:
        rows = raw.rows()
        if rows is not None:
            try:
                out = decode_fixed(rows, layout_float64_multiarray(rows[0].tobytes()))
            except (ValueError, IndexError, struct.error):
                out = None
            if out is not None:
                if out["data"].shape[1] != width:
                    raise BagError(f"{topic}: expected {width} values, got {out['data'].shape[1]}")
                return out["data"]
    ts = typestore()
    data = np.empty((n, width))
    for i in range(n):
        values = np.asarray(_deserialize(ts, raw, i, topic).data, dtype=float)
        if values.shape != (width,):
            raise BagError(f"{topic}: message {i} has {values.size} values, expected {width}")
        data[i] = values
    return data


_CHUNK = 1 << 26  # bytes per slice of the buffer searched at once (bounds the temporaries)


def _literal_positions(buf: np.ndarray, literal: bytes, lo: int, hi: int) -> np.ndarray:
    """Start offsets of every occurrence of ``literal`` in ``buf[lo:hi]``, with numpy."""
    lit = np.frombuffer(literal, dtype=np.uint8)
    width = lit.size
    found = []
    for start in range(lo, hi, _CHUNK):
        stop = min(hi, start + _CHUNK + width - 1)
        part = buf[start:stop]
        cand = np.flatnonzero(part[:part.size - width + 1] == lit[0])
        for j in range(1, width):
            cand = cand[part[cand + j] == lit[j]]
        found.append(cand[cand < _CHUNK] + start)
    return np.concatenate(found) if found else np.zeros(0, dtype=np.int64)


def _u32_at(buf: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return buf[pos[:, None] + np.arange(4)].copy().view("<u4")[:, 0].astype(np.int64)


def scan_diagnostics(raw: RawTopic, keys: Sequence[str],
               max_value: int = 64) -> dict[str, np.ndarray] | None:
    """The float value of each of ``keys`` in each message (NaN where absent), found and
    decoded with numpy; ``None`` where the bytes do not fit (the caller then
    deserialises message by message).

    A ``KeyValue`` in CDR is: uint32 len(key)+1, key, NUL, zero padding to 4 (relative to
    the payload after its 4-byte encapsulation header), uint32 len(value)+1, value, NUL.
    Each occurrence of ``len(key)+1, key, NUL`` is assigned to the diagnostics message
    holding it (other topics' bytes and messages without the key are handled exactly); a
    key twice in one message, a value that is not a number or is longer than
    ``max_value`` bytes, or one that runs past its message refuses the fast path.
    """
    n = len(raw)
    buf = raw.buffer
    starts, lengths, order = raw.starts_sorted, raw.lengths_sorted, raw.order_by_start
    lo, hi = int(starts[0]), int((starts + lengths).max())
    out: dict[str, np.ndarray] = {}
    # Keys of one length share a search for their common prefix (one pass over the bytes).
    by_length: dict[int, list[bytes]] = {}
    for key in keys:
        by_length.setdefault(len(key.encode()), []).append(key.encode())
    located: dict[str, np.ndarray] = {}
    for length, group in by_length.items():
        common = group[0]
        for other in group[1:]:
            while not other.startswith(common):
                common = common[:-1]
        head = (length + 1).to_bytes(4, "little") + common
        found = _literal_positions(buf, head, lo, hi)
        for encoded in group:
            tail = np.frombuffer(encoded[len(common):] + b"\x00", dtype=np.uint8)
            at = found[found + len(head) + tail.size <= buf.size]
            match = np.all(buf[at[:, None] + len(head) + np.arange(tail.size)] == tail, axis=1)
            located[encoded.decode()] = at[match]
    for key in keys:
        encoded = key.encode()
        literal = (len(encoded) + 1).to_bytes(4, "little") + encoded + b"\x00"
        pos = located[key]
        column = np.full(n, np.nan)
        out[key] = column
        if pos.size == 0:
            continue
        msg = np.searchsorted(starts, pos, side="right") - 1
        inside = msg >= 0
        inside[inside] &= pos[inside] + len(literal) <= starts[msg[inside]] + lengths[msg[inside]]
        pos, msg = pos[inside], msg[inside]
        if pos.size == 0:
            continue
        if np.any(np.diff(msg) == 0):  # positions are sorted, so msg is non-decreasing
            return None  # a key twice in one message
        end = starts[msg] + lengths[msg]
        after = pos + len(literal)
        aligned = after + (-(after - starts[msg] - 4)) % 4
        if np.any(aligned + 4 > end) or np.any(buf[np.minimum(after, aligned - 1)]
                                              [aligned > after] != 0):
            return None
        size = _u32_at(buf, aligned) - 1  # the value's length without its NUL
        value_at = aligned + 4
        if np.any(size < 0) or np.any(size > max_value) or np.any(value_at + size + 1 > end):
            return None
        if np.any(buf[value_at + size] != 0):
            return None
        width = max(1, int(size.max()))
        cols = np.arange(width)
        chars = buf[np.minimum(value_at[:, None] + cols, buf.size - 1)]
        chars = np.where(cols < size[:, None], chars, 0).astype(np.uint8)
        try:
            numbers = np.ascontiguousarray(chars).view(f"S{width}")[:, 0].astype(np.float64)
        except ValueError:
            return None
        column[order[msg]] = numbers
    return out


def decode_diagnostics(raw: RawTopic, exact: bool,
                        keys: Sequence[str] = DIAGNOSTIC_KEYS) -> dict[str, np.ndarray]:
    """Float values of ``keys`` in each DiagnosticArray (first status), NaN where missing."""
    n = len(raw)
    if n == 0:
        return {k: np.full(0, np.nan) for k in keys}
    if not exact:
        scanned = scan_diagnostics(raw, keys)
        if scanned is not None:
            return scanned
    out = {k: np.full(n, np.nan) for k in keys}
    ts = typestore()
    for i in range(n):
        msg = _deserialize(ts, raw, i, "/diagnostics")
        if not msg.status:
            continue
        pairs = ((kv.key, kv.value) for kv in msg.status[0].values)
        for key, number in status_numbers(pairs, keys).items():
            out[key][i] = number
    return out
