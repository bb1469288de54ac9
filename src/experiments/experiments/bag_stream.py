"""Writing a rosbag2 directory with MCAP storage message by message, as messages come.

:class:`StreamingBagWriter` is ``rosbags``' rosbag2 ``Writer`` -- the same connections,
type hashes and ``metadata.yaml`` as the in-process bags of :mod:`experiments.bag_writer`
-- on a storage that writes the MCAP file with the ``mcap`` library's ``Writer``:
messages collect in a chunk, which is closed and written to the file when it reaches
``chunk_size`` bytes or when :meth:`StreamingBagWriter.flush` is called; the owner calls
:meth:`~StreamingBagWriter.maybe_flush` often, and it flushes once ``flush_interval`` s
of wall time have passed since the last flush. What reached the file survives a SIGKILL
of the process; ``metadata.yaml`` and the MCAP summary (chunk indexes, statistics) are
written by :meth:`~StreamingBagWriter.close`. :mod:`experiments.bag_reindex` rebuilds
both for a bag whose writer died.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from importlib.metadata import version
from pathlib import Path
from typing import Any

from experiments.bag_common import BAG_VERSION, BagError, add_topic

__all__ = ["DEFAULT_CHUNK_SIZE", "DEFAULT_FLUSH_INTERVAL", "McapStreamStorage",
           "StreamingBagWriter"]

#: Bytes of messages after which a chunk is closed whatever the time (rosbag2's MCAP
#: default chunk size is 768 KiB; ours is smaller so that a slow topic's chunk does not
#: hold much).
DEFAULT_CHUNK_SIZE = 256 * 1024
#: Wall time, s, after which the open chunk is closed and written to the file.
DEFAULT_FLUSH_INTERVAL = 0.5


class McapStreamStorage:
    """The MCAP file of a bag, written with ``mcap.writer.Writer`` (a ``rosbags`` storage
    plugin: ``add_msgtype``, ``add_connection``, ``write``, ``close``, ``abort``).

    A schema per message type (``ros2msg`` text), a channel per connection with the
    ``ros2`` profile's ``offered_qos_profiles`` and rosbag2's ``topic_type_hash``; chunks
    uncompressed, as the in-process bags' are, each with its message indexes; at close
    the ``rosbag2`` metadata record and the summary.
    """

    def __init__(self, path: Path, compression: Any = None, *, file_name: str | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE) -> None:
        from mcap.writer import CompressionType
        from mcap.writer import Writer as McapWriter

        self.path = path / (file_name or f"{path.name}.mcap")
        self._file = self.path.open("xb")
        self._mcap = McapWriter(self._file, chunk_size=chunk_size,
                                compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library=f"heli-experiments (mcap {version('mcap')})")
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}
        self._pending = 0  # messages written since the last flush

    def add_msgtype(self, connection: Any) -> None:
        from rosbags.interfaces import MessageDefinitionFormat

        encoding = ("ros2msg" if connection.msgdef.format == MessageDefinitionFormat.MSG
                    else "ros2idl")
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, encoding, connection.msgdef.data.encode())

    def add_connection(self, connection: Any, offered_qos_profiles: str) -> None:
        self._channels[connection.id] = self._mcap.register_channel(
            connection.topic, connection.ext.serialization_format,
            self._schemas[connection.msgtype],
            {"offered_qos_profiles": offered_qos_profiles,
             "topic_type_hash": connection.digest})

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        self._mcap.add_message(self._channels[connection.id], timestamp, bytes(data),
                               timestamp)
        self._pending += 1

    def flush(self) -> bool:
        """Close the open chunk and write it (and its message indexes) to the file;
        whether there was anything to write."""
        if not self._pending:
            return False
        self._mcap.flush()
        self._pending = 0
        return True

    def close(self, version: int, metadata: str) -> None:
        """The ``rosbag2`` metadata record, the summary and the footer; closes the file."""
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": metadata})
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        """Close the file without a summary, after writing what is pending (the bag can
        be reindexed)."""
        try:
            self.flush()
        finally:
            self._file.close()


class StreamingBagWriter:
    """A rosbag2 directory (MCAP storage, metadata version 9) written as messages come.

    Args:
        path: The bag directory to create (must not exist).
        chunk_size: Bytes after which a chunk is closed.
        flush_interval: Wall time, s, after which :meth:`maybe_flush` closes the chunk.
        file_name: The MCAP file's name (default ``<directory name>.mcap``).
        clock: Wall clock for :meth:`maybe_flush` (``time.monotonic``).

    Raises:
        BagError: ``path`` exists, or a refused argument.
    """

    def __init__(self, path: str | Path, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval: float = DEFAULT_FLUSH_INTERVAL, file_name: str | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: exists already; a bag is never overwritten")
        if not chunk_size > 0:
            raise BagError(f"chunk_size: must be > 0 bytes, got {chunk_size!r}")
        if not flush_interval > 0:
            raise BagError(f"flush_interval: must be > 0 s, got {flush_interval!r}")
        self.flush_interval = float(flush_interval)
        self._clock = clock
        self._storage: McapStreamStorage | None = None

        def storage(bag: Path, compression: Any) -> McapStreamStorage:
            self._storage = McapStreamStorage(bag, compression, file_name=file_name,
                                              chunk_size=chunk_size)
            return self._storage

        self._writer: Any = Writer(self.path, version=BAG_VERSION,
                                   storage_plugin=StoragePlugin.MCAP)
        plugins: dict[Any, Any] = {StoragePlugin.MCAP: storage}
        self._writer.STORAGE_PLUGINS = plugins  # this writer's MCAP storage is ours
        self._connections: dict[tuple[str, str], Any] = {}
        self._last_flush = clock()
        self.flushes = 0
        self.closed = False

    @property
    def file(self) -> Path:
        """The MCAP file (once open)."""
        if self._storage is None:
            raise BagError(f"{self.path}: not open")
        return self._storage.path

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self._writer.counts.values())

    def open(self) -> StreamingBagWriter:
        """Create the directory and the MCAP file (with its header); returns ``self``."""
        try:
            self._writer.open()
        except Exception as err:  # rosbags' WriterError, OSError
            raise BagError(f"{self.path}: cannot create the bag: {err}") from None
        self._last_flush = self._clock()
        return self

    def add_topic(self, topic: str, msgtype: str, *, msgdef: str | None = None,
                  rihs01: str | None = None, offered_qos_profiles: Sequence[Any] = ()) -> Any:
        """The connection of ``topic`` with ``msgtype`` (added on first use; see
        :func:`experiments.bag_common.add_topic`)."""
        conn = self._connections.get((topic, msgtype))
        if conn is None:
            conn = self._connections[(topic, msgtype)] = add_topic(
                self._writer, topic, msgtype, msgdef=msgdef, rihs01=rihs01,
                offered_qos_profiles=offered_qos_profiles)
        return conn

    def write(self, connection: Any, log_ns: int, data: bytes | memoryview) -> None:
        """Append one serialised message of ``connection`` logged at ``log_ns``."""
        self._writer.write(connection, int(log_ns), data)

    def flush(self) -> bool:
        """Close the open chunk and write it to the file now; whether there was any."""
        self._last_flush = self._clock()
        if self._storage is None:
            return False
        wrote = self._storage.flush()
        self.flushes += int(wrote)
        return wrote

    def maybe_flush(self) -> bool:
        """:meth:`flush` if ``flush_interval`` has passed since the last one."""
        if self._clock() - self._last_flush < self.flush_interval:
            return False
        return self.flush()

    def close(self) -> None:
        """Write the summary and ``metadata.yaml``: the bag is whole."""
        if self.closed:
            return
        self.closed = True
        self._writer.close()

    def abort(self) -> None:
        """Stop without a summary or ``metadata.yaml`` (what was written stays)."""
        if self.closed:
            return
        self.closed = True
        self._writer.abort()
