"""Whether a bag is whole, and making a bag whose writer died whole again (``ros2 bag
reindex``).

A streaming writer (:mod:`experiments.bag_stream`) writes ``metadata.yaml`` and the MCAP
file's summary (schemas, channels, chunk indexes, statistics) only when it closes the
bag. A recorder killed outright leaves a bag directory with an MCAP file that ends after
its last written chunk, possibly in the middle of a record, and no ``metadata.yaml``.
:func:`unfinished_reason` says so (the analysis refuses such a bag naming
:data:`~experiments.bag_common.REINDEX_COMMAND`); :func:`reindex_bag` reads the MCAP
file's records in order up to the last complete one (a chunk counts only whole, its CRC
checked), writes a new file with a summary and a new ``metadata.yaml`` beside the old
ones, and moves them into place (one atomic rename each).
"""

from __future__ import annotations

import os
import shutil
import struct
from collections import Counter
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

from experiments.bag_common import REINDEX_COMMAND, BagError, typestore
from experiments.bag_stream import StreamingBagWriter
from experiments.mcap_bounds import decompress_chunk

__all__ = ["ReindexReport", "has_summary", "mcap_files", "reindex_bag", "unfinished_reason"]

_MAGIC = b"\x89MCAP0\r\n"
_FOOTER = struct.Struct("<BQQQI")  # opcode, record length (20), summary start, offsets, crc
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length


@dataclass
class ReindexReport:
    """What :func:`reindex_bag` found and kept.

    Attributes:
        file: The MCAP file rebuilt.
        file_bytes: Its size before.
        kept_bytes: Bytes up to the end of the last complete record (or chunk).
        complete: The old file had its footer (its writer had finished).
        messages: Messages in the rebuilt bag.
        topics: Messages per topic.
        problem: Why reading stopped before the end of the file, if it did.
    """

    file: Path
    file_bytes: int
    kept_bytes: int
    complete: bool
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    problem: str | None = None

    def summary(self) -> str:
        """One line for the user."""
        topics = ", ".join(f"{t} {n}" for t, n in sorted(self.topics.items())) or "no topics"
        if self.complete:
            tail = "the file was complete"
        else:
            dropped = self.file_bytes - self.kept_bytes
            tail = (f"kept {self.kept_bytes} of {self.file_bytes} bytes, dropped {dropped}"
                    f" after the last complete record"
                    + (f" ({self.problem})" if self.problem else ""))
        return f"{self.messages} messages ({topics}); {tail}"


def mcap_files(path: Path) -> list[Path]:
    """The MCAP files of the bag directory ``path``: those ``metadata.yaml`` names, or, if
    it is missing, unreadable, refused by the bounded YAML loader or names a file outside
    the directory, every ``*.mcap`` in the directory (never a file outside it)."""
    from experiments.bag_metadata import bag_files, read_metadata

    try:
        files = bag_files(path, read_metadata(path))
        if files and all(f.suffix == ".mcap" and f.is_file() for f in files):
            return files
    except BagError:  # missing, refused or naming files outside: the directory's own
        pass
    return sorted(p for p in path.glob("*.mcap") if p.is_file())


def has_summary(file: Path) -> bool:
    """Whether the MCAP ``file`` ends with a footer that points at a summary section."""
    try:
        size = file.stat().st_size
        if size < len(_MAGIC) * 2 + _FOOTER.size:
            return False
        with file.open("rb") as f:
            f.seek(size - len(_MAGIC) - _FOOTER.size)
            tail = f.read()
    except OSError:
        return False
    if tail[-len(_MAGIC):] != _MAGIC:
        return False
    opcode, length, summary_start, _, _ = _FOOTER.unpack_from(tail)
    return opcode == 0x02 and length == 20 and 0 < summary_start < size


def unfinished_reason(path: Path) -> str | None:
    """Why the bag directory ``path`` is not whole, naming the command that fixes it;
    ``None`` if it is whole or is no MCAP bag at all (other checks judge those)."""
    files = mcap_files(path)
    if not files:
        return None
    fix = f"make it whole with `{REINDEX_COMMAND.format(bag=path)}`"
    if not (path / "metadata.yaml").is_file():
        return (f"{path}: a bag without metadata.yaml (its writer did not finish: a killed"
                f" recorder?); {fix}")
    for file in files:
        if not has_summary(file):
            return (f"{path}: {file.name} has no MCAP summary (its writer did not finish:"
                    f" a killed recorder?); {fix}")
    return None


@dataclass
class _Records:
    """The complete records of an MCAP file, in order."""

    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    #: ``("channel", Channel)`` and ``("message", Message)`` records, in file order.
    items: list[tuple[str, Any]] = field(default_factory=list)
    kept: int = 0
    complete: bool = False
    problem: str | None = None


def _read_records(raw: bytes) -> _Records:
    """Schemas, channels and messages of ``raw`` up to its last complete record."""
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import breakup_chunk

    out = _Records()
    if raw[:len(_MAGIC)] != _MAGIC:
        out.problem = "no MCAP magic at the start"
        return out
    pos = out.kept = len(_MAGIC)
    size = len(raw)

    def take(record: Any) -> None:
        if isinstance(record, Schema):
            out.schemas[record.id] = record
        elif isinstance(record, Channel):
            out.items.append(("channel", record))
        elif isinstance(record, Message):
            out.items.append(("message", record))

    while pos + _RECORD_HEAD.size <= size:
        opcode, length = _RECORD_HEAD.unpack_from(raw, pos)
        end = pos + _RECORD_HEAD.size + length
        if end > size:
            out.problem = f"a record of {length} bytes at byte {pos} is cut off"
            break
        stream = ReadDataStream(BytesIO(raw[pos + _RECORD_HEAD.size:end]))
        try:
            if opcode == Opcode.CHUNK:
                for record in breakup_chunk(_decompressed(Chunk.read(stream), pos),
                                            validate_crc=True):
                    take(record)
            elif opcode == Opcode.SCHEMA:
                take(Schema.read(stream))
            elif opcode == Opcode.CHANNEL:
                take(Channel.read(stream))
            elif opcode == Opcode.MESSAGE:
                take(Message.read(stream, length))
        except Exception as err:  # a damaged record: mcap's errors, struct errors, CRC
            out.problem = f"a damaged record at byte {pos}: {type(err).__name__}: {err}"
            break
        pos = out.kept = end
        if opcode == Opcode.FOOTER:
            out.complete = raw[pos:pos + len(_MAGIC)] == _MAGIC
            out.kept = pos + len(_MAGIC) if out.complete else pos
            break
    return out


def _decompressed(chunk: Any, pos: int) -> Any:
    """``chunk`` with its records decompressed within bounds
    (:func:`~experiments.mcap_bounds.decompress_chunk`), as an uncompressed chunk."""
    from mcap.records import Chunk

    data = decompress_chunk(chunk.compression, chunk.data, chunk.uncompressed_size,
                            f"chunk at byte {pos}")
    return Chunk(compression="", data=data, message_start_time=chunk.message_start_time,
                 message_end_time=chunk.message_end_time,
                 uncompressed_crc=chunk.uncompressed_crc,
                 uncompressed_size=chunk.uncompressed_size)


def _connection(writer: StreamingBagWriter, channel: Any, schemas: dict[int, Any],
                store: Any) -> Any:
    """The new bag's connection of an MCAP channel: its topic, its schema's type and
    definition, the type hash it recorded (else the type store's) and its offered QoS."""
    from rosbags.rosbag2.metadata import parse_qos

    schema = schemas.get(channel.schema_id)
    if schema is None:
        raise BagError(f"channel {channel.topic}: its schema {channel.schema_id} is not in"
                       " the file")
    try:
        qos = parse_qos(channel.metadata.get("offered_qos_profiles", ""))
    except Exception:  # not rosbag2's QoS text: the profiles are not kept
        qos = []
    rihs01 = channel.metadata.get("topic_type_hash")
    if not rihs01 and schema.name in store.types:
        rihs01 = store.hash_rihs01(schema.name)
    if not rihs01:  # add_topic refuses a type it cannot hash
        return writer.add_topic(channel.topic, schema.name, offered_qos_profiles=qos)
    return writer.add_topic(channel.topic, schema.name, msgdef=schema.data.decode(),
                            rihs01=rihs01, offered_qos_profiles=qos)


def _rebuild(records: _Records, target: Path, file_name: str) -> Counter[str]:
    """Write ``records`` as a new bag directory ``target`` whose MCAP file is
    ``file_name``; messages per topic."""
    store = typestore()
    writer = StreamingBagWriter(target, file_name=file_name).open()
    counts: Counter[str] = Counter()
    conns: dict[int, Any] = {}
    try:
        for kind, item in records.items:
            if kind == "channel":
                if item.id not in conns:
                    conns[item.id] = _connection(writer, item, records.schemas, store)
                continue
            conn = conns.get(item.channel_id)
            if conn is None:
                raise BagError(f"a message of channel {item.channel_id}, which the file does"
                               " not define before it")
            writer.write(conn, item.log_time, item.data)
            counts[conn.topic] += 1
    except BaseException:
        writer.abort()
        raise
    writer.close()
    return counts


def reindex_bag(path: str | Path) -> ReindexReport:
    """Rebuild ``metadata.yaml`` and the MCAP summary of the bag directory ``path``.

    Works on a bag whose writer died (no ``metadata.yaml``, an MCAP file without summary,
    cut in the middle of a record) and on a whole one (rebuilt the same). ``run.yaml`` and
    anything else in the directory are left alone.

    Raises:
        BagError: Not a directory, no MCAP file or more than one, or a file that is not
            MCAP. Nothing is changed then.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory (no such directory)")
    files = mcap_files(path)
    if not files:
        raise BagError(f"{path}: no .mcap file in it, so nothing to reindex")
    if len(files) > 1:
        raise BagError(f"{path}: {len(files)} MCAP files; reindex handles bags of one file"
                       " (as the recorder writes them)")
    file = files[0]
    raw = file.read_bytes()
    records = _read_records(raw)
    if records.kept == 0 or (records.problem and raw[:len(_MAGIC)] != _MAGIC):
        raise BagError(f"{file}: not an MCAP file ({records.problem})")
    work = path / f".reindex-{os.getpid()}"
    shutil.rmtree(work, ignore_errors=True)
    try:
        try:
            counts = _rebuild(records, work, file.name)
        except BagError as err:
            raise BagError(f"{file}: {err}") from None
        except Exception as err:  # a damaged schema or channel outside any chunk's CRC
            raise BagError(f"{file}: cannot rebuild it: {type(err).__name__}: "
                           + " ".join(str(err).split())) from None
        os.replace(work / file.name, file)
        os.replace(work / "metadata.yaml", path / "metadata.yaml")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return ReindexReport(file=file, file_bytes=len(raw), kept_bytes=records.kept,
                         complete=records.complete, messages=sum(counts.values()),
                         topics=dict(counts), problem=records.problem)
