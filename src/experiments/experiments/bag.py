"""rosbag2 directories with MCAP storage: writing a run, reading one back for analysis.

Writing uses ``rosbags`` (its rosbag2 ``Writer`` with the MCAP storage plugin and the
ROS 2 Jazzy type store, so the bag carries Jazzy's message definitions and type
hashes). Per step ``k`` the bag holds, all stamped and logged at sim time ``t_k``:

- ``/clock`` (rosgraph_msgs/msg/Clock);
- ``/setpoint`` and ``/disturbance``: at ``t_0`` and then only when their value changes
  (a scenario node publishes on change; the analysis holds the latest value);
- ``/joint_states``: measured ``[θ, ψ]`` and ``[θ̇, ψ̇]`` at ``t_k``;
- ``/motor_voltages``: the command answering that state, applied over ``[t_k, t_k+1)``;
- ``/diagnostics``: one ``DiagnosticStatus`` with the controller's diagnostics as strings.

Reading works on any bag with these topics (one made by ``ros2 bag record`` on the node
graph as well): it reads only the topics the analysis needs, straight from the MCAP
chunks and message indexes (via the ``mcap`` library's summary), decodes the
fixed-layout topics in bulk (:mod:`experiments.cdr`) and pulls the needed diagnostics
values out with one pattern scan; wherever a bag does not fit those fast paths
(unindexed or unknown compression, varying layouts) it falls back to ``rosbags``'
reader and deserialiser, message by message. ``exact=True`` forces that path.
"""

from __future__ import annotations

import io
import math
import re
import shutil
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cdr import (
    decode_fixed,
    encode_diagnostic_array,
    encode_fixed,
    layout_clock,
    layout_float64_multiarray,
    layout_joint_state,
)
from experiments.contract import JOINT_NAMES, TOPIC_TYPES
from experiments.rundata import RunData

__all__ = [
    "DIAGNOSTIC_KEYS",
    "BagError",
    "read_raw_topics",
    "read_run_bag",
    "typestore",
    "write_run_bag",
]

#: rosbag2 metadata version written (Jazzy's).
BAG_VERSION = 9
#: Diagnostics keys the analysis reads (``requested_*``: the voltage before clipping).
DIAGNOSTIC_KEYS: tuple[str, ...] = ("requested_v_mp", "requested_v_my", "solve_time_s")

_REQUIRED = ("/joint_states", "/setpoint", "/motor_voltages")
_OPTIONAL = ("/disturbance", "/diagnostics")


class BagError(ValueError):
    """A bag that cannot be written or read as a run (the message says which and why)."""


_TYPESTORE: Any = None


def typestore() -> Any:
    """The ROS 2 Jazzy type store of ``rosbags`` (created once)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore

        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


# --------------------------------------------------------------------------- writing


def _diag_value(value: object) -> str:
    """A diagnostics value as text: floats by ``repr`` (exact round trip), bools as
    ``true``/``false``, ``None`` as empty, sequences as ``[a, b]``."""
    cls = type(value)
    if cls is float:
        return repr(value)
    if cls is str:
        return value  # type: ignore[return-value]
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(float(value))
    if isinstance(value, np.floating):
        return repr(float(value))
    if value is None:
        return ""
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_diag_value(v) for v in value) + "]"
    return str(value)


def _diag_level(diag: Mapping[str, Any]) -> int:
    """``DiagnosticStatus`` level: WARN (1) when the controller fell back, else OK (0)."""
    try:
        return 1 if int(diag.get("fallbacks", 0) or 0) > 0 else 0
    except (TypeError, ValueError):
        return 0


def _change_indices(values: np.ndarray) -> list[int]:
    """Indices of the rows that differ from the previous row (and row 0)."""
    if values.shape[0] == 0:
        return []
    changed = np.any(values[1:] != values[:-1], axis=1)
    return [0, *(np.flatnonzero(changed) + 1).tolist()]


def _diag_fields(diag: Mapping[str, Any], node: str) -> tuple[int, str, str, str,
                                                                 list[tuple[str, str]]]:
    return (_diag_level(diag), node, str(diag.get("solver_status", "")), "heli",
            [(str(key), _diag_value(val)) for key, val in diag.items()])


def _payloads_rosbags(run: RunData, diagnostics: Sequence[Mapping[str, Any]],
                      node: str, steps: Mapping[str, list[int]]) -> dict[str, list[bytes]]:
    """Every message serialised by ``rosbags`` (the reference path)."""
    ts = typestore()
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    JointState, Clock = T["sensor_msgs/msg/JointState"], T["rosgraph_msgs/msg/Clock"]
    F64, Layout = T["std_msgs/msg/Float64MultiArray"], T["std_msgs/msg/MultiArrayLayout"]
    DArray = T["diagnostic_msgs/msg/DiagnosticArray"]
    DStatus = T["diagnostic_msgs/msg/DiagnosticStatus"]
    KeyValue = T["diagnostic_msgs/msg/KeyValue"]
    ser = ts.serialize_cdr
    names = list(JOINT_NAMES)
    empty = np.zeros(0, dtype=np.float64)
    layout = Layout(dim=[], data_offset=0)

    def header(ns: int) -> Any:
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                      frame_id="")

    stamps = run.stamps_ns.tolist()
    cstamps = run.command_stamps_ns.tolist()
    out: dict[str, list[bytes]] = {}
    out["/clock"] = [ser(Clock(clock=header(ns).stamp), Clock.__msgtype__) for ns in stamps]
    out["/joint_states"] = [
        ser(JointState(header=header(ns), name=names, position=run.position[k].copy(),
                       velocity=run.velocity[k].copy(), effort=empty), JointState.__msgtype__)
        for k, ns in enumerate(stamps)]
    out["/setpoint"] = [
        ser(JointState(header=header(stamps[k]), name=names, position=run.setpoint[k].copy(),
                       velocity=empty, effort=empty), JointState.__msgtype__)
        for k in steps["/setpoint"]]
    out["/disturbance"] = [
        ser(F64(layout=layout, data=run.disturbance[k].copy()), F64.__msgtype__)
        for k in steps["/disturbance"]]
    out["/motor_voltages"] = [ser(F64(layout=layout, data=run.command[j].copy()), F64.__msgtype__)
                              for j in range(len(cstamps))]
    diags = []
    for j, ns in enumerate(cstamps):
        level, name, message, hwid, values = _diag_fields(diagnostics[j], node)
        status = DStatus(level=level, name=name, message=message, hardware_id=hwid,
                         values=[KeyValue(key=k, value=v) for k, v in values])
        diags.append(ser(DArray(header=header(ns), status=[status]), DArray.__msgtype__))
    out["/diagnostics"] = diags
    return out


def _payloads_fast(run: RunData, diagnostics: Sequence[Mapping[str, Any]],
                   node: str, steps: Mapping[str, list[int]]) -> dict[str, list[bytes]]:
    """The same bytes as :func:`_payloads_rosbags`, from ``rosbags``-made templates filled
    in bulk (:func:`experiments.cdr.encode_fixed`) and the string-only diagnostics encoder."""
    ts = typestore()
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    JointState, Clock = T["sensor_msgs/msg/JointState"], T["rosgraph_msgs/msg/Clock"]
    F64, Layout = T["std_msgs/msg/Float64MultiArray"], T["std_msgs/msg/MultiArrayLayout"]
    ser = ts.serialize_cdr
    zero_header = Header(stamp=Time(sec=0, nanosec=0), frame_id="")
    names = list(JOINT_NAMES)
    two, empty = np.zeros(2), np.zeros(0)
    js_t = bytes(ser(JointState(header=zero_header, name=names, position=two, velocity=two,
                                effort=empty), JointState.__msgtype__))
    sp_t = bytes(ser(JointState(header=zero_header, name=names, position=two, velocity=empty,
                                effort=empty), JointState.__msgtype__))
    f64_t = bytes(ser(F64(layout=Layout(dim=[], data_offset=0), data=two), F64.__msgtype__))
    clock_t = bytes(ser(Clock(clock=zero_header.stamp), Clock.__msgtype__))

    def rows(matrix: np.ndarray) -> list[bytes]:
        return [row.tobytes() for row in matrix]

    sp_idx, dist_idx = steps["/setpoint"], steps["/disturbance"]
    out: dict[str, list[bytes]] = {
        "/clock": rows(encode_fixed(clock_t, layout_clock(clock_t), run.stamps_ns, {})),
        "/joint_states": rows(encode_fixed(
            js_t, layout_joint_state(js_t), run.stamps_ns,
            {"position": run.position, "velocity": run.velocity})),
        "/setpoint": rows(encode_fixed(
            sp_t, layout_joint_state(sp_t), run.stamps_ns[sp_idx],
            {"position": run.setpoint[sp_idx]})),
        "/disturbance": rows(encode_fixed(f64_t, layout_float64_multiarray(f64_t), None,
                                          {"data": run.disturbance[dist_idx]})),
        "/motor_voltages": rows(encode_fixed(f64_t, layout_float64_multiarray(f64_t), None,
                                             {"data": run.command})),
    }
    cache: dict[str, bytes] = {}
    stamps = run.command_stamps_ns.tolist()
    columns = _diag_columns(diagnostics)
    if columns is None:
        out["/diagnostics"] = [
            encode_diagnostic_array(ns, *_diag_fields(diagnostics[j], node), _cache=cache)
            for j, ns in enumerate(stamps)]
        return out
    keys, texts = columns
    levels = [_diag_level(d) for d in diagnostics]
    messages = [str(d.get("solver_status", "")) for d in diagnostics]
    out["/diagnostics"] = [
        encode_diagnostic_array(ns, levels[j], node, messages[j], "heli",
                                list(zip(keys, row, strict=True)), _cache=cache)
        for j, (ns, row) in enumerate(zip(stamps, zip(*texts, strict=True), strict=True))]
    return out


def _diag_columns(diagnostics: Sequence[Mapping[str, Any]]
                  ) -> tuple[list[str], list[list[str]]] | None:
    """Keys and per-key value texts when every dict has the same keys in the same order
    (what a controller's ``as_dict()`` gives); ``None`` otherwise. Formats a column at a
    time: the same texts as :func:`_diag_value`, a fifth of the cost."""
    if not diagnostics:
        return None
    keys = list(diagnostics[0])
    if any(list(d) != keys for d in diagnostics):
        return None
    texts = []
    for key in keys:
        column = [d[key] for d in diagnostics]
        kinds = {type(v) for v in column}
        if kinds == {float}:
            texts.append(list(map(repr, column)))
        elif kinds == {str}:
            texts.append(column)
        elif kinds == {int}:
            texts.append(list(map(str, column)))
        else:
            texts.append([_diag_value(v) for v in column])
    return [str(k) for k in keys], texts


def write_run_bag(path: str | Path, run: RunData, diagnostics: Sequence[Mapping[str, Any]],
                  *, controller_node: str = "controller", serializer: str = "fast") -> Path:
    """Write ``run`` as a rosbag2 directory with MCAP storage at ``path`` (must not exist).

    Args:
        path: The bag directory to create.
        run: The signals; every ``run.command_stamps_ns`` must be a ``joint_states`` stamp.
        diagnostics: One flat dict per command (the controller's ``diagnostics.as_dict()``).
        controller_node: ``DiagnosticStatus.name`` (the controller node's name).
        serializer: ``"fast"`` (bulk encoders, the default) or ``"rosbags"`` (every
            message through ``rosbags``' serialiser); both write the same bytes.

    Returns:
        ``path`` as a :class:`~pathlib.Path`. On any error nothing is left at ``path``.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    if path.exists():
        raise BagError(f"{path}: exists already; a bag is never overwritten")
    m = run.command_stamps_ns.shape[0]
    if len(diagnostics) != m:
        raise BagError(f"diagnostics: {len(diagnostics)} entries for {m} commands")
    step_of = {int(ns): k for k, ns in enumerate(run.stamps_ns.tolist())}
    try:
        cmd_steps = [step_of[int(ns)] for ns in run.command_stamps_ns.tolist()]
    except KeyError as err:
        raise BagError(f"motor_voltages: stamp {err} ns is not a joint_states stamp") from None
    steps = {"/setpoint": _change_indices(run.setpoint),
             "/disturbance": _change_indices(run.disturbance)}
    if serializer == "fast":
        payloads = _payloads_fast(run, diagnostics, controller_node, steps)
    elif serializer == "rosbags":
        payloads = _payloads_rosbags(run, diagnostics, controller_node, steps)
    else:
        raise BagError(f"serializer: {serializer!r} is not 'fast' or 'rosbags'")
    # Per step: clock, setpoint/disturbance on change, joint_states, then the answer.
    at_step: dict[str, dict[int, int]] = {
        "/setpoint": {k: i for i, k in enumerate(steps["/setpoint"])},
        "/disturbance": {k: i for i, k in enumerate(steps["/disturbance"])},
        "/motor_voltages": {k: j for j, k in enumerate(cmd_steps)},
    }
    ts = typestore()
    writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        # No offered QoS profiles are recorded: every topic of the graph uses the default
        # (reliable, volatile, keep last 10), which is what a player falls back to.
        conns = {topic: writer.add_connection(topic, msgtype, typestore=ts)
                 for topic, msgtype in TOPIC_TYPES.items()}
        write = writer.write
        c_clock, c_sp, c_dist = conns["/clock"], conns["/setpoint"], conns["/disturbance"]
        c_js, c_mv, c_diag = conns["/joint_states"], conns["/motor_voltages"], conns["/diagnostics"]
        p_clock, p_sp, p_dist = payloads["/clock"], payloads["/setpoint"], payloads["/disturbance"]
        p_js, p_mv, p_diag = (payloads["/joint_states"], payloads["/motor_voltages"],
                              payloads["/diagnostics"])
        sp_at, dist_at, mv_at = (at_step["/setpoint"], at_step["/disturbance"],
                                 at_step["/motor_voltages"])
        for k, ns in enumerate(run.stamps_ns.tolist()):
            write(c_clock, ns, p_clock[k])
            i = sp_at.get(k)
            if i is not None:
                write(c_sp, ns, p_sp[i])
            i = dist_at.get(k)
            if i is not None:
                write(c_dist, ns, p_dist[i])
            write(c_js, ns, p_js[k])
            j = mv_at.get(k)
            if j is not None:
                write(c_mv, ns, p_mv[j])
                write(c_diag, ns, p_diag[j])
    except BaseException:
        writer.abort()
        shutil.rmtree(path, ignore_errors=True)  # never leave half a bag behind
        raise
    writer.close()
    return path


# --------------------------------------------------------------------------- reading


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

    def blob(self) -> bytes:
        """All payloads concatenated, in order (computed once)."""
        if not hasattr(self, "_blob"):
            view = self.buffer.data
            self._blob = b"".join([view[s:s + n] for s, n in zip(
                self.starts.tolist(), self.lengths.tolist(), strict=True)])
        return self._blob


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
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory (expected a directory with metadata.yaml)")
    if not exact:
        files = _mcap_files(path)
        if files is not None:
            fast = _read_mcap_fast(files, topics)
            if fast is not None:
                return fast
    reader = _open_reader(path)
    try:
        present = [t for t in topics if any(c.topic == t for c in reader.connections)]
        return _read_rosbags(reader, present)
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
        pos = out["position"]
        vel = out["velocity"] if out["velocity"].shape[1] else np.full((n, pos.shape[1]), np.nan)
        return {"stamp_ns": out["stamp_ns"], "position": pos[:, index],
                "velocity": vel[:, index]}
    ts = typestore()
    stamps = np.empty(n, dtype=np.int64)
    pos = np.full((n, 2), np.nan)
    vel = np.full((n, 2), np.nan)
    for i in range(n):
        msg = ts.deserialize_cdr(raw.message(i), raw.msgtype)
        stamps[i] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        index = _joint_index(list(msg.name), topic)
        pos[i] = np.asarray(msg.position)[index]
        if len(msg.velocity):
            vel[i] = np.asarray(msg.velocity)[index]
    return {"stamp_ns": stamps, "position": pos, "velocity": vel}


def _joint_index(names: list[str], topic: str) -> list[int]:
    try:
        return [names.index(j) for j in JOINT_NAMES]
    except ValueError:
        raise BagError(f"{topic}: joint names {names} do not include"
                       f" {list(JOINT_NAMES)}") from None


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


def _diag_pattern(key: str) -> re.Pattern[bytes]:
    """A ``KeyValue`` with key ``key`` in CDR: uint32 len(key)+1, key, NUL, zero padding to
    4, uint32 len(value)+1, value, NUL. Groups: the value length's low byte, the value
    (a value length's low byte is never 0 for the short strings the controllers write)."""
    prefix = (len(key.encode()) + 1).to_bytes(4, "little") + key.encode() + b"\x00"
    return re.compile(re.escape(prefix) + rb"\x00{0,3}([\x01-\xff])\x00\x00\x00([^\x00]*)\x00")


def _parse_values(lengths: Sequence[bytes], values: list[bytes]) -> np.ndarray | None:
    """Check each value's CDR length byte and parse the values as floats (``None`` if not)."""
    vals = np.array(values, dtype=np.bytes_)
    if vals.size and not np.array_equal(
            np.frombuffer(b"".join(lengths), dtype=np.uint8).astype(np.int64),
            np.char.str_len(vals).astype(np.int64) + 1):
        return None
    try:
        return vals.astype(np.float64) if vals.size else np.zeros(0)
    except ValueError:
        return None


def _diag_scan(raw: RawTopic, key: str) -> np.ndarray | None:
    """The float value of ``key`` in each message (NaN where absent), by a pattern scan
    over the buffer; ``None`` if a message holds the key twice or a value is not a number.

    Fast case: the payloads concatenated hold exactly one match per message (a
    controller's diagnostics dict has unique keys). Otherwise each match in the buffer is
    located and assigned to its message.
    """
    n = len(raw)
    pattern = _diag_pattern(key)
    matches = pattern.findall(raw.blob())
    if len(matches) == n:  # every match is inside a diagnostics payload: one per message
        lengths, values = zip(*matches, strict=True)
        numbers = _parse_values(lengths, list(values))
        if numbers is None:
            return None
        return numbers
    view = raw.buffer.data
    out = np.full(n, np.nan)
    positions, lengths_l, values_l = [], [], []
    for match in pattern.finditer(view):
        positions.append(match.start())
        lengths_l.append(match.group(1))
        values_l.append(match.group(2))
    if not positions:
        return out
    pos = np.array(positions, dtype=np.int64)
    msg = np.searchsorted(raw.starts_sorted, pos, side="right") - 1
    inside = msg >= 0
    inside[inside] &= pos[inside] < (raw.starts_sorted[msg[inside]]
                                     + raw.lengths_sorted[msg[inside]])
    if not np.any(inside):
        return out
    owners = raw.order_by_start[msg[inside]]
    if np.unique(owners).size != owners.size:
        return None
    keep = np.flatnonzero(inside).tolist()
    numbers = _parse_values([lengths_l[i] for i in keep], [values_l[i] for i in keep])
    if numbers is None:
        return None
    out[owners] = numbers
    return out


def _decode_diagnostics(raw: RawTopic, exact: bool,
                        keys: Sequence[str] = DIAGNOSTIC_KEYS) -> dict[str, np.ndarray]:
    """Float values of ``keys`` in each DiagnosticArray (first status), NaN where missing."""
    n = len(raw)
    if n == 0:
        return {k: np.full(0, np.nan) for k in keys}
    if not exact:
        scanned = {k: _diag_scan(raw, k) for k in keys}
        if all(v is not None for v in scanned.values()):
            return scanned  # type: ignore[return-value]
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


def nan_to_none(value: float) -> float | None:
    """``None`` for NaN (JSON has no NaN), else the value."""
    return None if (value is None or (isinstance(value, float) and math.isnan(value))) else value
