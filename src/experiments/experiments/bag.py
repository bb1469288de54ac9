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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cdr import decode_fixed, layout_float64_multiarray, layout_joint_state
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
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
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


def _default_qos() -> list[Any]:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    infinite = QosTime(sec=2147483647, nsec=4294967295)
    return [Qos(history=QosHistory.KEEP_LAST, depth=10, reliability=QosReliability.RELIABLE,
                durability=QosDurability.VOLATILE, deadline=infinite, lifespan=infinite,
                liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=infinite,
                avoid_ros_namespace_conventions=False)]


def write_run_bag(path: str | Path, run: RunData, diagnostics: Sequence[Mapping[str, Any]],
                  *, controller_node: str = "controller") -> Path:
    """Write ``run`` as a rosbag2 directory with MCAP storage at ``path`` (must not exist).

    Args:
        path: The bag directory to create.
        run: The signals; ``run.command`` must answer the first ``M`` states.
        diagnostics: One flat dict per command (the controller's ``diagnostics.as_dict()``).
        controller_node: ``DiagnosticStatus.name`` (the controller node's name).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    if path.exists():
        raise BagError(f"{path}: exists already; a bag is never overwritten")
    m = run.command_stamps_ns.shape[0]
    if len(diagnostics) != m:
        raise BagError(f"diagnostics: {len(diagnostics)} entries for {m} commands")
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

    def stamp(ns: int) -> Any:
        return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))

    cmd_index = {int(s): j for j, s in enumerate(run.command_stamps_ns)}
    qos = _default_qos()
    writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        conns = {topic: writer.add_connection(topic, msgtype, typestore=ts,
                                              offered_qos_profiles=qos)
                 for topic, msgtype in TOPIC_TYPES.items()}
        write = writer.write
        last_r: tuple[float, float] | None = None
        last_tau: tuple[float, float] | None = None
        for k, ns in enumerate(run.stamps_ns.tolist()):
            st = stamp(ns)
            header = Header(stamp=st, frame_id="")
            write(conns["/clock"], ns, ser(Clock(clock=st), Clock.__msgtype__))
            r = (float(run.setpoint[k, 0]), float(run.setpoint[k, 1]))
            if r != last_r:
                msg = JointState(header=header, name=names, position=np.array(r), velocity=empty,
                                 effort=empty)
                write(conns["/setpoint"], ns, ser(msg, JointState.__msgtype__))
                last_r = r
            tau = (float(run.disturbance[k, 0]), float(run.disturbance[k, 1]))
            if tau != last_tau:
                write(conns["/disturbance"], ns,
                      ser(F64(layout=layout, data=np.array(tau)), F64.__msgtype__))
                last_tau = tau
            msg = JointState(header=header, name=names, position=run.position[k].copy(),
                             velocity=run.velocity[k].copy(), effort=empty)
            write(conns["/joint_states"], ns, ser(msg, JointState.__msgtype__))
            j = cmd_index.get(ns)
            if j is not None:
                write(conns["/motor_voltages"], ns,
                      ser(F64(layout=layout, data=run.command[j].copy()), F64.__msgtype__))
                diag = diagnostics[j]
                status = DStatus(
                    level=_diag_level(diag), name=controller_node,
                    message=str(diag.get("solver_status", "")), hardware_id="heli",
                    values=[KeyValue(key=str(key), value=_diag_value(val))
                            for key, val in diag.items()],
                )
                write(conns["/diagnostics"], ns,
                      ser(DArray(header=header, status=[status]), DArray.__msgtype__))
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
        """All payloads concatenated, in order."""
        total = int(self.lengths.sum())
        if total == 0:
            return b""
        ends = np.cumsum(self.lengths)
        shift = np.repeat(self.starts - (ends - self.lengths), self.lengths)
        return self.buffer[np.arange(total) + shift].tobytes()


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
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    return None


def _read_mcap_fast(files: Sequence[Path], topics: Sequence[str],
                    types: Mapping[str, str]) -> dict[str, RawTopic] | None:
    """Raw payloads from indexed MCAP chunks with numpy; ``None`` if a file does not fit."""
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk

    parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray, int]]] = {t: [] for t in topics}
    buffers: list[np.ndarray] = []
    base = 0
    for file in files:
        raw = file.read_bytes()
        try:
            summary = make_reader(io.BytesIO(raw)).get_summary()
        except Exception:
            return None
        if summary is None or not summary.chunk_indexes:
            return None
        by_channel = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in topics}
        if any(ch.message_encoding != "cdr" for cid, ch in summary.channels.items()
               if cid in by_channel):
            return None
        stats = summary.statistics.channel_message_counts if summary.statistics else None
        found = dict.fromkeys(by_channel, 0)
        for index in summary.chunk_indexes:
            wanted = [cid for cid in by_channel if cid in index.message_index_offsets]
            if not wanted:
                continue
            start = index.chunk_start_offset
            body = raw[start + 9:start + index.chunk_length]
            chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
            data = _decompress(chunk.compression, chunk.data, chunk.uncompressed_size)
            if data is None or len(data) != chunk.uncompressed_size:
                return None
            records = np.frombuffer(data, dtype=np.uint8)
            for cid in wanted:
                off = index.message_index_offsets[cid]
                if raw[off] != 0x07:
                    return None
                (count_bytes,) = np.frombuffer(raw, dtype="<u4", count=1, offset=off + 11)
                pairs = np.frombuffer(raw, dtype="<u8", count=int(count_bytes) // 8,
                                      offset=off + 15).reshape(-1, 2)
                offsets = pairs[:, 1].astype(np.int64)
                if offsets.size and (offsets.max() + 31 > records.size
                                     or np.any(records[offsets] != 0x05)):
                    return None
                # Message record: opcode(1) length(8) channel(2) sequence(4) log(8) publish(8) data
                idx8 = offsets[:, None] + 1 + np.arange(8)
                rec_len = records[idx8].copy().view("<u8")[:, 0].astype(np.int64)
                parts[by_channel[cid]].append((pairs[:, 0].astype(np.int64), offsets + 31 + base,
                                               rec_len - 22, cid))
                found[cid] += offsets.size
            buffers.append(records)
            base += records.size
        if stats is not None and any(stats.get(cid, 0) != n for cid, n in found.items()):
            return None  # some messages of a wanted channel are outside the indexed chunks
    buffer = np.concatenate(buffers) if buffers else np.zeros(0, dtype=np.uint8)
    out: dict[str, RawTopic] = {}
    for topic, chunks in parts.items():
        if not chunks and topic not in types:
            continue
        log = np.concatenate([c[0] for c in chunks]) if chunks else np.zeros(0, np.int64)
        starts = np.concatenate([c[1] for c in chunks]) if chunks else np.zeros(0, np.int64)
        lengths = np.concatenate([c[2] for c in chunks]) if chunks else np.zeros(0, np.int64)
        order = np.argsort(log, kind="stable")
        out[topic] = RawTopic(types[topic], log[order], starts[order], lengths[order], buffer)
    return out


def read_raw_topics(path: str | Path, topics: Sequence[str], *,
                    exact: bool = False) -> dict[str, RawTopic]:
    """Raw payloads of ``topics`` (those present) in the bag directory ``path``."""
    path = Path(path)
    reader = _open_reader(path)
    try:
        types = {c.topic: c.msgtype for c in reader.connections if c.topic in topics}
        present = [t for t in topics if t in types]
        fast = None
        if not exact:
            files = _mcap_files(path)
            if files is not None:
                fast = _read_mcap_fast(files, present, types)
        return fast if fast is not None else _read_rosbags(reader, present)
    finally:
        reader.close()


def _mcap_files(path: Path) -> list[Path] | None:
    """The bag's MCAP files per ``metadata.yaml``, or ``None`` if it is not uncompressed MCAP."""
    import yaml

    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        info = meta["rosbag2_bagfile_information"]
        if info.get("storage_identifier") != "mcap" or (info.get("compression_mode") or ""):
            return None
        return [path / Path(p).name for p in info["relative_file_paths"]]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return None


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
            except (ValueError, IndexError):
                layout = None
            if layout is not None:
                out = decode_fixed(rows, layout)
    if out is not None:
        msg0 = typestore().deserialize_cdr(raw.message(0), raw.msgtype)
        index = _joint_index(list(msg0.name), topic)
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
            except (ValueError, IndexError):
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


def _diag_pattern(keys: Sequence[str]) -> re.Pattern[bytes]:
    # KeyValue in CDR: uint32 len(key)+1, key, NUL, zero padding to 4, uint32 len(value)+1,
    # value, NUL. A value length's low byte is never 0 for the short strings written here.
    alternatives = b"|".join(
        re.escape(len(k.encode()).__add__(1).to_bytes(4, "little") + k.encode() + b"\x00")
        for k in keys)
    return re.compile(b"(" + alternatives + rb")\x00{0,3}([\x01-\xff])\x00\x00\x00([^\x00]*)\x00")


def _decode_diagnostics(raw: RawTopic, exact: bool,
                        keys: Sequence[str] = DIAGNOSTIC_KEYS) -> dict[str, np.ndarray]:
    """Float values of ``keys`` in each DiagnosticArray (first status), NaN where missing."""
    n = len(raw)
    out = {k: np.full(n, np.nan) for k in keys}
    if n == 0:
        return out
    if not exact:
        blob = raw.blob()
        matches = _diag_pattern(keys).findall(blob)
        lookup = {len(k.encode()).__add__(1).to_bytes(4, "little") + k.encode() + b"\x00": k
                  for k in keys}
        per_key: dict[str, list[bytes]] = {k: [] for k in keys}
        consistent = True
        for key_bytes, length, value in matches:
            if length[0] != len(value) + 1:
                consistent = False
                break
            per_key[lookup[key_bytes]].append(value)
        if consistent and all(len(v) in (0, n) for v in per_key.values()):
            for k, values in per_key.items():
                if values:
                    try:
                        out[k] = np.array(values).astype(np.float64)
                    except ValueError:
                        consistent = False
            if consistent:
                return out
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
