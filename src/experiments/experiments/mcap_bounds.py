"""Checking an MCAP file's sizes and offsets before any reader trusts them.

The ``mcap`` library and ``rosbags`` read a record's length, a chunk's sizes and the
summary's offsets from the file and allocate (or decompress) what they claim: a record
length of 2^63, a chunk index whose ``compressed_size`` runs past the file, or a zstd
chunk whose frame declares (or expands to) gigabytes make them allocate that much or die
with an error that names no file. :func:`check_mcap_file` walks the file's top-level
records first (headers only: opcode and length, then seek) and refuses, with a
:class:`~experiments.bag_common.BagError` naming the file, the byte offset and what is
wrong:

- a record whose length runs past the end of the file (in a file that ends with the
  MCAP magic; one that does not is a file whose writer died, which every reader refuses
  first naming ``bag reindex``, and which reindex cuts before that record);
- a chunk whose ``uncompressed_size`` is above :data:`MAX_CHUNK_BYTES`, whose records
  length disagrees with its record length, with a compression other than ``""``,
  ``lz4``, ``zstd``, or whose data does not decompress to exactly ``uncompressed_size``
  (decompression stops one byte past it: a bomb costs at most the claimed size);
  records inside a chunk are then bounded by the chunk's bytes in memory (the readers
  refuse one that runs past its chunk themselves);
- a footer, summary offset, chunk index or message index offset that is not where a
  record of the right kind starts, or a chunk index whose sizes and compression
  disagree with its chunk.

:func:`decompress_chunk` is the bounded decompression the bag readers use.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from experiments.bag_common import BagError

__all__ = ["MAX_CHUNK_BYTES", "check_mcap_file", "decompress_chunk"]

#: The largest uncompressed chunk accepted, bytes (writers chunk at about 1 MiB; a chunk
#: holds at least one whole message).
MAX_CHUNK_BYTES = 256 * 1024 * 1024

_MAGIC = b"\x89MCAP0\r\n"
_HEAD = struct.Struct("<BQ")  # opcode, record length
_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed size, crc
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_FOOTER, _CHUNK_OP, _INDEX_OP, _CHUNK_INDEX_OP, _SUMMARY_OFFSET_OP = 0x02, 0x06, 0x07, 0x08, 0x0E


@dataclass(frozen=True)
class _Chunk:
    length: int
    compression: str
    compressed: int
    uncompressed: int


def decompress_chunk(compression: str, data: bytes | memoryview, size: int,
                     where: str = "chunk") -> bytes:
    """``data`` decompressed (``""``, ``lz4`` or ``zstd``), refused unless it is exactly
    ``size`` bytes; never produces more than ``size + 1`` bytes.

    Raises:
        BagError: Unknown compression, ``size`` above :data:`MAX_CHUNK_BYTES`, damaged
            data, or a size other than ``size``.
    """
    if size > MAX_CHUNK_BYTES:
        raise BagError(f"{where}: claims {size} uncompressed bytes, more than the"
                       f" {MAX_CHUNK_BYTES} accepted")
    if compression == "":
        out = bytes(data)
    elif compression == "zstd":
        import zstandard

        try:
            declared = zstandard.frame_content_size(bytes(data[:18]))
        except zstandard.ZstdError as err:
            raise BagError(f"{where}: damaged zstd data: {err}") from None
        if declared >= 0 and declared > size:  # -1: the frame does not say
            raise BagError(f"{where}: its zstd frame declares {declared} bytes, more than"
                           f" the {size} bytes it claims")
        try:
            reader = zstandard.ZstdDecompressor().stream_reader(
                io.BytesIO(data), read_across_frames=True)
            out = reader.read(size + 1)
        except zstandard.ZstdError as err:
            raise BagError(f"{where}: damaged zstd data: {err}") from None
    elif compression == "lz4":
        out = _lz4_bounded(data, size + 1, where)
    else:
        raise BagError(f"{where}: unknown compression {compression!r}")
    if len(out) != size:
        more = "more than" if len(out) > size else f"{len(out)} bytes, not"
        raise BagError(f"{where}: decompresses to {more} the {size} bytes it claims")
    return out


def _lz4_bounded(data: bytes | memoryview, limit: int, where: str) -> bytes:
    """Concatenated lz4 frames decompressed, stopping at ``limit`` bytes of output."""
    import lz4.frame

    parts: list[bytes] = []
    total = 0
    rest = bytes(data)
    try:
        while rest and total < limit:
            dec = lz4.frame.LZ4FrameDecompressor()
            part = dec.decompress(rest, max_length=limit - total)
            parts.append(part)
            total += len(part)
            if not dec.eof:
                if total < limit:
                    raise BagError(f"{where}: truncated lz4 data")
                break
            rest = dec.unused_data or b""
    except RuntimeError as err:  # lz4's error for damaged frames
        raise BagError(f"{where}: damaged lz4 data: {err}") from None
    return b"".join(parts)


def check_mcap_file(file: Path) -> None:
    """Refuse ``file`` if its sizes or offsets could make a reader allocate or decompress
    more than the file holds (see the module docstring). A file without MCAP magic, an
    empty file and a file without footer whose last record is cut (a writer that died)
    are left to the readers, which refuse them or, with :mod:`experiments.bag_reindex`,
    keep what is whole.

    Raises:
        BagError: A record, chunk or offset as listed in the module docstring.
        OSError: The file cannot be read.
    """
    with open(file, "rb") as fh:
        size = fh.seek(0, io.SEEK_END)
        fh.seek(0)
        if fh.read(len(_MAGIC)) != _MAGIC:
            return
        _Walk(fh, size, str(file)).run()


class _Walk:
    """One pass over the top-level records of an open MCAP file (headers, chunks and the
    summary's index records read; everything else skipped)."""

    def __init__(self, fh: BinaryIO, size: int, name: str) -> None:
        self.fh, self.size, self.name = fh, size, name
        self.starts: dict[int, int] = {}  # record offset -> opcode
        self.chunks: dict[int, _Chunk] = {}

    def read(self, at: int, n: int) -> bytes:
        self.fh.seek(at)
        data = self.fh.read(n)
        if len(data) != n:
            raise BagError(f"{self.name}: {n} bytes at byte {at} run past the end of the file")
        return data

    def run(self) -> None:
        size, name = self.size, self.name
        footer: int | None = None
        indexes: list[tuple[int, bytes]] = []
        offsets: list[tuple[int, bytes]] = []
        pos = len(_MAGIC)
        while pos + _HEAD.size <= size:
            opcode, length = _HEAD.unpack(self.read(pos, _HEAD.size))
            body = pos + _HEAD.size
            if length > size - body:
                if opcode != _FOOTER and self.read(size - len(_MAGIC), len(_MAGIC)) != _MAGIC:
                    return  # the last record of a file whose writer died: readers judge it
                raise BagError(f"{name}: the record at byte {pos} (opcode 0x{opcode:02x})"
                               f" claims {length} bytes, past the end of the file"
                               f" ({size} bytes)")
            self.starts[pos] = opcode
            if opcode == _CHUNK_OP:
                self.chunks[pos] = self.chunk(body, length, f"{name}: chunk at byte {pos}")
            elif opcode == _CHUNK_INDEX_OP:
                indexes.append((pos, self.read(body, length)))
            elif opcode == _SUMMARY_OFFSET_OP:
                offsets.append((pos, self.read(body, length)))
            elif opcode == _FOOTER:
                footer = pos
                break
            pos = body + length
        if footer is None:
            return  # no summary to trust: the readers refuse or reindex the file
        try:
            summary_start, summary_offset_start = struct.unpack_from(
                "<QQ", self.read(footer + _HEAD.size, 16))
        except BagError:
            raise BagError(f"{name}: the footer at byte {footer} is cut") from None
        for what, offset in (("summary", summary_start),
                             ("summary offsets", summary_offset_start)):
            if offset and offset not in self.starts:
                raise BagError(f"{name}: the footer's {what} start {offset} is not where a"
                               " record starts")
        for at, record in indexes:
            self.chunk_index(at, record)
        for at, record in offsets:
            if len(record) < 9:
                raise BagError(f"{name}: the summary offset at byte {at} is too short")
            (group_start,) = _U64.unpack_from(record, 1)
            if group_start not in self.starts:
                raise BagError(f"{name}: the summary offset at byte {at} points at byte"
                               f" {group_start}, where no record starts")

    def chunk(self, body: int, length: int, where: str) -> _Chunk:
        if length < _CHUNK.size + 4 + 8:
            raise BagError(f"{where}: a chunk record of {length} bytes is too short")
        _, _, uncompressed, _ = _CHUNK.unpack(self.read(body, _CHUNK.size))
        (clen,) = _U32.unpack(self.read(body + _CHUNK.size, 4))
        if _CHUNK.size + 4 + clen + 8 > length:
            raise BagError(f"{where}: its compression name runs past the chunk")
        at = body + _CHUNK.size + 4
        compression = self.read(at, clen).decode("ascii", "replace")
        (records_len,) = _U64.unpack(self.read(at + clen, 8))
        data_at = at + clen + 8
        if records_len != length - (data_at - body):
            raise BagError(f"{where}: its records length {records_len} does not fill the"
                           f" chunk record ({length - (data_at - body)} bytes)")
        if uncompressed > MAX_CHUNK_BYTES:
            raise BagError(f"{where}: claims {uncompressed} uncompressed bytes, more than"
                           f" the {MAX_CHUNK_BYTES} accepted")
        if compression == "" and records_len != uncompressed:
            raise BagError(f"{where}: uncompressed, but claims {uncompressed} bytes for"
                           f" {records_len} bytes of records")
        if records_len > MAX_CHUNK_BYTES + (MAX_CHUNK_BYTES >> 4):
            raise BagError(f"{where}: {records_len} bytes of compressed records, more than"
                           f" a chunk of {MAX_CHUNK_BYTES} bytes needs")
        if compression != "":  # uncompressed records are read as they are, within the file
            decompress_chunk(compression, self.read(data_at, records_len), uncompressed, where)
        return _Chunk(length, compression, records_len, uncompressed)

    def chunk_index(self, at: int, record: bytes) -> None:
        """A chunk index names a chunk of this file with that chunk's sizes and
        compression, and message indexes where message index records start."""
        where = f"{self.name}: the chunk index at byte {at}"
        try:
            _, _, chunk_at, chunk_len = struct.unpack_from("<QQQQ", record, 0)
            (map_len,) = _U32.unpack_from(record, 32)
            if 36 + map_len > len(record):
                raise BagError(f"{where}: its message index map runs past the record")
            for i in range(map_len // 10):
                _, offset = struct.unpack_from("<HQ", record, 36 + 10 * i)
                if self.starts.get(offset) != _INDEX_OP:
                    raise BagError(f"{where}: a message index offset {offset} is not where"
                                   " a message index record starts")
            p = 36 + map_len + 8
            (clen,) = _U32.unpack_from(record, p)
            if p + 4 + clen + 16 > len(record):
                raise BagError(f"{where}: its compression name runs past the record")
            compression = record[p + 4:p + 4 + clen].decode("ascii", "replace")
            compressed, uncompressed = struct.unpack_from("<QQ", record, p + 4 + clen)
        except struct.error:
            raise BagError(f"{where}: the record is too short") from None
        chunk = self.chunks.get(chunk_at)
        if chunk is None:
            raise BagError(f"{where}: its chunk start {chunk_at} is not where a chunk starts")
        if (chunk_len != chunk.length + _HEAD.size or compressed != chunk.compressed
                or uncompressed != chunk.uncompressed or compression != chunk.compression):
            raise BagError(f"{where}: its sizes or compression ({chunk_len}, {compressed},"
                           f" {uncompressed}, {compression!r}) are not its chunk's")
