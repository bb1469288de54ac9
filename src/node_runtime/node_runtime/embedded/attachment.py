"""The attachment rmw_zenoh (Jazzy >= 0.2.4) puts on every sample, query and reply.

``AttachmentData::serialize_to_zbytes`` writes, with zenoh-ext's serializer, the sequence
number (int64), the source timestamp (int64 ns since the UNIX epoch) and the 16-byte GID
(``std::array<uint8_t, 16>``, serialised as a sequence: a LEB128 length, then the bytes).
The design doc spells it out: 8 bytes LE, 8 bytes LE, 1 byte length (16), 16 bytes GID;
33 bytes in all.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

__all__ = ["ATTACHMENT_SIZE", "GID_SIZE", "Attachment", "decode", "encode"]

GID_SIZE = 16
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
_HEAD = struct.Struct("<qqB")


@dataclass(frozen=True)
class Attachment:
    """Decoded attachment: ``sequence_number``, ``source_timestamp`` (ns), ``source_gid``."""

    sequence_number: int
    source_timestamp: int
    source_gid: bytes


def encode(sequence_number: int, source_timestamp: int, gid: bytes) -> bytes:  # hot path
    """The 33 attachment bytes for (sequence number, timestamp in ns, 16-byte GID)."""
    if len(gid) != GID_SIZE:
        raise ValueError(f"GID must be {GID_SIZE} bytes, got {len(gid)}")
    return _HEAD.pack(sequence_number, source_timestamp, GID_SIZE) + gid


def decode(data: bytes) -> Attachment:
    """Parse attachment bytes; ValueError if they are not rmw_zenoh's layout."""
    if len(data) < _HEAD.size:
        raise ValueError(f"attachment of {len(data)} bytes is shorter than {_HEAD.size}")
    sequence_number, source_timestamp, _ = _HEAD.unpack_from(data, 0)
    # The GID length is a LEB128 varint (one byte for 16, but parse it properly).
    pos, length, shift = 16, 0, 0
    while True:
        if pos >= len(data) or shift > 63:
            raise ValueError("attachment: truncated GID length")
        byte = data[pos]
        pos += 1
        length |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            break
    if length != GID_SIZE:
        raise ValueError(f"attachment: GID length {length}, expected {GID_SIZE}")
    if len(data) != pos + length:
        raise ValueError(f"attachment of {len(data)} bytes, expected {pos + length}")
    return Attachment(sequence_number, source_timestamp, bytes(data[pos:pos + length]))
