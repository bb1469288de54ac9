"""Reading a run back from a rosbag2 directory, for analysis.

Works on any bag with the contract's topics (one made by ``ros2 bag record`` on the node
graph as well): it reads only the topics the analysis needs, straight from the MCAP
chunks and message indexes (via the ``mcap`` library's summary), decodes the
fixed-layout topics in bulk (:mod:`experiments.cdr`) and finds and decodes the needed
diagnostics values with numpy; wherever a bag does not fit those fast paths
(other storage, compression or indexing, layouts that change within a topic) it falls
back to ``rosbags``' reader and deserialiser, message by message. ``exact=True`` forces
that path.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bag_common import DIAGNOSTIC_KEYS, BagError, typestore
from experiments.cdr import decode_fixed, layout_float64_multiarray, layout_joint_state
from experiments.contract import JOINT_NAMES, TOPIC_TYPES
from experiments.rundata import RunData

__all__ = ["RawTopic", "read_raw_topics", "read_run_bag"]

_REQUIRED = ("/joint_states", "/setpoint", "/motor_voltages")
_OPTIONAL = ("/disturbance", "/diagnostics")


@dataclass
class RawTopic:
    """The raw CDR payloads of one topic: message ``i`` is
    ``buffer[starts[i]:starts[i] + lengths[i]]``, logged at ``log_ns[i]`` (sorted)."""

    msgtype: str
    log_ns: np.ndarray
    starts: np.ndarray
    lengths: np.ndarray
    buffer: np.ndarray

    def __len__(self) -> int:
        return int(self.log_ns.shape[0])

    @property
    def order_by_start(self) -> np.ndarray:
        """Message indices sorted by their position in the buffer."""
        if not hasattr(self, "_order"):
            self._order = np.argsort(self.starts, kind="stable")
        return self._order

    @property
    def starts_sorted(self) -> np.ndarray:
        return self.starts[self.order_by_start]

    @property
    def lengths_sorted(self) -> np.ndarray:
        return self.lengths[self.order_by_start]

    def message(self, i: int) -> bytes:
        s = int(self.starts[i])
        return self.buffer[s:s + int(self.lengths[i])].tobytes()

    def rows(self) -> np.ndarray | None:
        """All payloads as an ``(n, L)`` matrix if they have one length ``L``, else ``None``."""
        if len(self) == 0 or np.any(self.lengths != self.lengths[0]):
            return None
        width = int(self.lengths[0])
        return self.buffer[self.starts[:, None] + np.arange(width)]


def _from_list(msgtype: str, items: list[tuple[int, bytes]]) -> RawTopic:
    items.sort(key=lambda it: it[0])
    lengths = np.array([len(d) for _, d in items], dtype=np.int64)
    starts = np.concatenate(([0], np.cumsum(lengths)[:-1])).astype(np.int64) if items else \
        np.zeros(0, dtype=np.int64)
    buf = np.frombuffer(b"".join(d for _, d in items), dtype=np.uint8)
    return RawTopic(msgtype, np.array([t for t, _ in items], dtype=np.int64), starts,
                    lengths, buf)


def _open_reader(path: Path) -> Any:
    from rosbags.rosbag2 import Reader

    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory (expected a directory with metadata.yaml)")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags raises its own error types and OSErrors
        raise BagError(f"{path}: cannot open bag: {err}") from None
    return reader


def _read_rosbags(reader: Any, topics: Sequence[str]) -> dict[str, RawTopic]:
    """Raw payloads through ``rosbags``' reader (any storage, compression, layout)."""
    conns = [c for c in reader.connections if c.topic in topics]
    items: dict[str, list[tuple[int, bytes]]] = {c.topic: [] for c in conns}
    types = {c.topic: c.msgtype for c in conns}
    for conn, ns, data in reader.messages(connections=conns):
        items[conn.topic].append((ns, bytes(data)))
    return {t: _from_list(types[t], items[t]) for t in items}


def _decompress(compression: str, data: bytes, size: int) -> bytes | None:
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    return None


_CHUNK_HEAD = struct.Struct("<BQQQQII")  # opcode, length, start, end, size, crc, len(compression)


def _read_mcap_fast(files: Sequence[Path], topics: Sequence[str]) -> dict[str, RawTopic] | None:
    """Raw payloads from indexed MCAP chunks with numpy; ``None`` if a file does not fit.

    Uses the ``mcap`` library for each file's summary (channels, schemas, chunk indexes)
    and reads the per-channel message indexes and the message records with numpy.
    Payloads of uncompressed chunks are not copied: they stay views of the file's bytes.
    """
    from mcap.reader import make_reader

    parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {t: [] for t in topics}
    types: dict[str, str] = {}
    buffers: list[np.ndarray] = []
    base = 0
    for file in files:
        raw = file.read_bytes()
        raw_arr = np.frombuffer(raw, dtype=np.uint8)
        try:
            summary = make_reader(io.BytesIO(raw)).get_summary()
        except Exception:
            return None
        if summary is None or not summary.chunk_indexes:
            return None
        by_channel = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in topics}
        for cid in by_channel:
            ch = summary.channels[cid]
            schema = summary.schemas.get(ch.schema_id)
            if ch.message_encoding != "cdr" or schema is None:
                return None
            if types.setdefault(ch.topic, schema.name) != schema.name:
                return None  # one topic, two types: leave it to rosbags' reader
        stats = summary.statistics.channel_message_counts if summary.statistics else None
        found = dict.fromkeys(by_channel, 0)
        file_buffers = [raw_arr]
        file_size = raw_arr.size
        for index in summary.chunk_indexes:
            wanted = [cid for cid in by_channel if cid in index.message_index_offsets]
            if not wanted:
                continue
            start = index.chunk_start_offset
            try:
                op, _, _, _, size, _, clen = _CHUNK_HEAD.unpack_from(raw, start)
            except struct.error:
                return None
            if op != 0x06:
                return None
            compression = raw[start + 41:start + 41 + clen].decode("ascii", "replace")
            (records_len,) = struct.unpack_from("<Q", raw, start + 41 + clen)
            records_at = start + 49 + clen
            if compression == "":
                if records_len != size:
                    return None
                records, records_base = raw_arr[records_at:records_at + size], records_at
            else:
                data = _decompress(compression, raw[records_at:records_at + records_len], size)
                if data is None or len(data) != size:
                    return None
                records = np.frombuffer(data, dtype=np.uint8)
                records_base = file_size
                file_buffers.append(records)
                file_size += records.size
            for cid in wanted:
                off = index.message_index_offsets[cid]
                if raw[off] != 0x07:
                    return None
                (count_bytes,) = struct.unpack_from("<I", raw, off + 11)
                pairs = np.frombuffer(raw, dtype="<u8", count=count_bytes // 8,
                                      offset=off + 15).reshape(-1, 2)
                offsets = pairs[:, 1].astype(np.int64)
                if offsets.size and (offsets.max() + 31 > records.size
                                     or np.any(records[offsets] != 0x05)):
                    return None
                # Message record: opcode(1) length(8) channel(2) sequence(4) log(8) publish(8) data
                rec_len = records[offsets[:, None] + np.arange(1, 9)].copy().view("<u8")[:, 0]
                if offsets.size and (np.any(rec_len < 22) or np.any(
                        offsets + 9 + rec_len.astype(np.int64) > records.size)):
                    return None  # a record running past its chunk: let rosbags judge the file
                parts[by_channel[cid]].append((pairs[:, 0].astype(np.int64),
                                               offsets + 31 + records_base + base,
                                               rec_len.astype(np.int64) - 22))
                found[cid] += offsets.size
        if stats is not None and any(stats.get(cid, 0) != n for cid, n in found.items()):
            return None  # some messages of a wanted channel are outside the indexed chunks
        buffers.extend(file_buffers)
        base += file_size
    buffer = buffers[0] if len(buffers) == 1 else np.concatenate(buffers)
    out: dict[str, RawTopic] = {}
    for topic, chunks in parts.items():
        if topic not in types:
            continue
        log = np.concatenate([c[0] for c in chunks]) if chunks else np.zeros(0, np.int64)
        starts = np.concatenate([c[1] for c in chunks]) if chunks else np.zeros(0, np.int64)
        lengths = np.concatenate([c[2] for c in chunks]) if chunks else np.zeros(0, np.int64)
        order = np.argsort(log, kind="stable")
        out[topic] = RawTopic(types[topic], log[order], starts[order], lengths[order], buffer)
    return out


def read_raw_topics(path: str | Path, topics: Sequence[str], *,
                    exact: bool = False) -> dict[str, RawTopic]:
    """Raw payloads of ``topics`` (those present) in the bag directory ``path``.

    The fast path reads ``metadata.yaml`` and the MCAP summaries only; anything it does
    not handle (and ``exact=True``) goes through ``rosbags``' reader.
    """
    path = Path(path)
    if not exact:  # not a directory: no files here, and _open_reader refuses it
        files = _mcap_files(path)
        if files is not None:
            fast = _read_mcap_fast(files, topics)
            if fast is not None:
                return fast
    reader = _open_reader(path)
    try:
        present = [t for t in topics if any(c.topic == t for c in reader.connections)]
        return _read_rosbags(reader, present)
    except Exception as err:  # rosbags' own error types (a damaged file, a bad record)
        raise BagError(f"{path}: cannot read bag: {type(err).__name__}: {err}") from None
    finally:
        reader.close()


def _mcap_files(path: Path) -> list[Path] | None:
    """The bag's MCAP files per ``metadata.yaml``, or ``None`` if it is not uncompressed MCAP."""
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        meta = yaml.load((path / "metadata.yaml").read_text(encoding="utf-8"), Loader=loader)
        info = meta["rosbag2_bagfile_information"]
        if info.get("storage_identifier") != "mcap" or (info.get("compression_mode") or ""):
            return None
        files = [path / Path(p).name for p in info["relative_file_paths"]]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return None
    return files if files and all(f.is_file() for f in files) else None


def _decode_joint_states(raw: RawTopic, exact: bool, topic: str) -> dict[str, np.ndarray]:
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
        msg = ts.deserialize_cdr(raw.message(i), raw.msgtype)
        stamps[i] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        index = _joint_index(list(msg.name), topic)
        pos[i] = _joint_values(np.asarray(msg.position), index, topic, "position")
        if len(msg.velocity):
            vel[i] = _joint_values(np.asarray(msg.velocity), index, topic, "velocity")
    return {"stamp_ns": stamps, "position": pos, "velocity": vel}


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


def _decode_arrays(raw: RawTopic, exact: bool, topic: str, width: int = 2) -> np.ndarray:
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
        values = np.asarray(ts.deserialize_cdr(raw.message(i), raw.msgtype).data, dtype=float)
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


def _diag_scan(raw: RawTopic, keys: Sequence[str],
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


def _decode_diagnostics(raw: RawTopic, exact: bool,
                        keys: Sequence[str] = DIAGNOSTIC_KEYS) -> dict[str, np.ndarray]:
    """Float values of ``keys`` in each DiagnosticArray (first status), NaN where missing."""
    n = len(raw)
    if n == 0:
        return {k: np.full(0, np.nan) for k in keys}
    if not exact:
        scanned = _diag_scan(raw, keys)
        if scanned is not None:
            return scanned
    out = {k: np.full(n, np.nan) for k in keys}
    ts = typestore()
    for i in range(n):
        msg = ts.deserialize_cdr(raw.message(i), raw.msgtype)
        if not msg.status:
            continue
        for kv in msg.status[0].values:
            if kv.key in out:
                try:
                    out[kv.key][i] = float(kv.value)
                except ValueError:
                    pass
    return out


def _hold(stamps: np.ndarray, msg_stamps: np.ndarray, values: np.ndarray,
          default: float = 0.0) -> np.ndarray:
    """The latest ``values`` row at or before each of ``stamps`` (the first row before the
    first message; ``default`` if there is no message)."""
    if msg_stamps.size == 0:
        return np.full((stamps.size, values.shape[1] if values.ndim == 2 else 2), default)
    idx = np.searchsorted(msg_stamps, stamps, side="right") - 1
    return values[np.clip(idx, 0, None)]


def read_run_bag(path: str | Path, *, exact: bool = False) -> RunData:
    """Read the run recorded in the bag directory ``path`` (see the module docstring).

    ``setpoint`` and ``disturbance`` are held onto the ``joint_states`` stamps (latest
    message at or before each), ``requested`` voltages and solve times are matched to
    ``motor_voltages`` by stamp. ``run.yaml`` beside the bag, when present, is parsed into
    ``RunData.info``.

    Raises:
        BagError: Not a bag, a required topic is missing, or its type is not the contract's.
    """
    path = Path(path)
    wanted = list(_REQUIRED + _OPTIONAL)
    raws = read_raw_topics(path, wanted, exact=exact)
    for topic in _REQUIRED:
        if topic not in raws:
            raise BagError(f"{path}: topic {topic} ({TOPIC_TYPES[topic]}) is missing;"
                           f" the bag has: {', '.join(sorted(raws)) or 'none of the contract'}")
    for topic, raw in raws.items():
        if raw.msgtype != TOPIC_TYPES[topic]:
            raise BagError(f"{path}: topic {topic} has type {raw.msgtype},"
                           f" expected {TOPIC_TYPES[topic]}")
    js = _decode_joint_states(raws["/joint_states"], exact, "/joint_states")
    order = np.argsort(js["stamp_ns"], kind="stable")
    stamps = js["stamp_ns"][order]
    if stamps.size < 2:
        raise BagError(f"{path}: /joint_states has {stamps.size} messages; need at least 2")
    sp = _decode_joint_states(raws["/setpoint"], exact, "/setpoint")
    sp_order = np.argsort(sp["stamp_ns"], kind="stable")
    if sp["stamp_ns"].size == 0:
        raise BagError(f"{path}: /setpoint has no messages")
    setpoint = _hold(stamps, sp["stamp_ns"][sp_order], sp["position"][sp_order])
    if "/disturbance" in raws and len(raws["/disturbance"]):
        dist_raw = raws["/disturbance"]
        values = _decode_arrays(dist_raw, exact, "/disturbance")
        disturbance = _hold(stamps, dist_raw.log_ns, values)
    else:
        disturbance = np.zeros((stamps.size, 2))
    cmd_raw = raws["/motor_voltages"]
    command = _decode_arrays(cmd_raw, exact, "/motor_voltages")
    cmd_stamps = cmd_raw.log_ns
    requested = np.full(command.shape, np.nan)
    solve = np.full(cmd_stamps.shape, np.nan)
    if "/diagnostics" in raws and len(raws["/diagnostics"]):
        diag_raw = raws["/diagnostics"]
        values = _decode_diagnostics(diag_raw, exact)
        pos = np.searchsorted(diag_raw.log_ns, cmd_stamps)
        ok = (pos < diag_raw.log_ns.size)
        ok[ok] &= diag_raw.log_ns[pos[ok]] == cmd_stamps[ok]
        requested[ok, 0] = values["requested_v_mp"][pos[ok]]
        requested[ok, 1] = values["requested_v_my"][pos[ok]]
        solve[ok] = values["solve_time_s"][pos[ok]]
    info: dict[str, Any] = {}
    run_yaml = path / "run.yaml"
    if run_yaml.is_file():
        import yaml

        try:
            info = yaml.safe_load(run_yaml.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError as err:
            raise BagError(f"{run_yaml}: not valid YAML: {err}") from None
    return RunData(
        stamps_ns=stamps, position=js["position"][order], velocity=js["velocity"][order],
        setpoint=setpoint, disturbance=disturbance, command_stamps_ns=cmd_stamps,
        command=command, requested=requested, solve_time_s=solve, name=path.name, info=info,
    )
