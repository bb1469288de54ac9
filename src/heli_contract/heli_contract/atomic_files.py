"""Writing a file so that a crash leaves the old file or the new one, never half of one.

Every file a later run trusts (``run.yaml``, ``metrics.json``, ``report.md``, figures,
parameter files, session config files) is written with these: the bytes go to a
temporary file beside the target (same directory, so same file system), are flushed to
disk, and the temporary file is renamed over the target (``os.replace``, atomic on
POSIX). If writing fails or the process dies, the target is untouched; the temporary
file is removed when the failure is an exception (a killed process leaves a hidden
``.NAME.PID.tmp`` that nothing reads).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["replacing", "write_bytes_atomically", "write_text_atomically"]


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def _write(fh: object, data: bytes) -> None:
    """The one place the bytes are written (tests make it fail halfway)."""
    fh.write(data)  # type: ignore[attr-defined]


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed over ``path`` when the block
    ends without an exception, removed when it raises."""
    target = Path(path)
    tmp = _temporary(target)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomically(path: str | Path, data: bytes) -> Path:
    """Write ``data`` as the file ``path`` (replacing it atomically); the path."""
    target = Path(path)
    with replacing(target) as tmp, open(tmp, "wb") as fh:
        _write(fh, data)
    return target


def write_text_atomically(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` as the file ``path`` (replacing it atomically); the path."""
    return write_bytes_atomically(path, text.encode(encoding))
