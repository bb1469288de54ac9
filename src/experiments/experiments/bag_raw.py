"""The raw CDR payloads of chosen topics of a rosbag2 directory, without decoding them.

:func:`read_raw_topics` reads uncompressed MCAP bags straight from their chunks and
message indexes (the ``mcap`` library reads each file's summary; numpy locates the
records), so the payloads of a topic stay views of the file's bytes; any other bag
(other storage, compression or indexing) and ``exact=True`` go through ``rosbags``'
reader. Either way a topic comes back as one :class:`RawTopic`.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bag_common import BagError
from experiments.bag_metadata import bag_files, check_bag_directory, read_metadata
from experiments.bag_reindex import unfinished_reason
from experiments.mcap_bounds import decompress_chunk

__all__ = ["RawTopic", "read_raw_topics"]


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
                data = decompress_chunk(compression, raw[records_at:records_at + records_len],
                                        size, f"{file}: chunk at byte {start}")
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

    The directory is checked first (:func:`~experiments.bag_metadata.check_bag_directory`:
    ``metadata.yaml`` within the bounded YAML loader's limits and naming files inside the
    directory, each MCAP file's record lengths, chunk sizes and offsets). The fast path
    reads ``metadata.yaml`` and the MCAP summaries only; anything it does not handle (and
    ``exact=True``) goes through ``rosbags``' reader. A bag whose writer did not finish
    (no ``metadata.yaml``, an MCAP file without summary) is refused with the command that
    makes it whole (:mod:`experiments.bag_reindex`).
    """
    path = Path(path)
    if path.is_dir():
        check_bag_directory(path)
    unfinished = unfinished_reason(path) if path.is_dir() else None
    if unfinished is not None:
        raise BagError(unfinished)
    if not exact:  # not a directory: no files here, and _open_reader refuses it
        files = _mcap_files(path)
        if files is not None:
            try:
                fast = _read_mcap_fast(files, topics)
            except (IndexError, ValueError, struct.error):  # offsets it cannot follow
                fast = None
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
    try:
        info = read_metadata(path)
        if info.get("storage_identifier") != "mcap" or (info.get("compression_mode") or ""):
            return None
        files = bag_files(path, info)
    except BagError:
        return None
    return files if files and all(f.is_file() for f in files) else None
