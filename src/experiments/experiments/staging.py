"""Pipeline outputs built beside their directory and moved into place when complete.

A pipeline writing ``DIR`` builds everything in ``.DIR.partial-<pid>`` next to it (same
file system, so the final moves are renames) and records its owner there (pid and the
process' start time, so a reused pid is not taken for the owner). A partial directory
whose owner is no longer alive is stale: the next pipeline writing ``DIR`` removes it.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path

__all__ = ["OWNER_FILE", "create_partial", "is_stale", "remove_stale_partials", "swap_into"]

#: The owner record inside a partial directory: ``<pid> <start time>``.
OWNER_FILE = ".owner"


def _start_time(pid: int) -> str:
    """The start time of process ``pid`` in clock ticks since boot (Linux ``/proc``), or
    ``""`` where that is not known."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
    except OSError:
        return ""
    fields = stat[stat.rfind(")") + 2:].split()  # after "pid (comm) "
    return fields[19] if len(fields) > 19 else ""  # field 22 of proc(5)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _partial_glob(out: Path) -> str:
    return f".{out.name}.partial-*"


def create_partial(out: Path) -> Path:
    """Create this process' partial directory beside ``out`` (replacing one left by an
    earlier process with the same pid) and record the owner in it."""
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    (tmp / OWNER_FILE).write_text(f"{os.getpid()} {_start_time(os.getpid())}\n",
                                  encoding="ascii")
    return tmp


def is_stale(partial: Path) -> bool:
    """Whether ``partial``'s owner is gone: its pid (from the owner record, else from the
    directory name) is not alive, or is alive with another start time (a reused pid)."""
    try:
        pid_text, _, start = (partial / OWNER_FILE).read_text(encoding="ascii").partition(" ")
        pid = int(pid_text)
    except (OSError, ValueError):
        suffix = partial.name.rpartition("-")[2]
        if not suffix.isdigit():
            return False  # not ours to judge
        pid, start = int(suffix), ""
    if pid == os.getpid():
        return False
    if not _alive(pid):
        return True
    start, now = start.strip(), _start_time(pid)
    return bool(start and now and now != start)


def remove_stale_partials(out: Path) -> list[Path]:
    """Remove the stale partial directories of ``out`` (see :func:`is_stale`); returns them."""
    removed = []
    if out.parent.is_dir():
        for partial in sorted(out.parent.glob(_partial_glob(out))):
            if partial.is_dir() and not partial.is_symlink() and is_stale(partial):
                shutil.rmtree(partial, ignore_errors=True)
                removed.append(partial)
    return removed


def swap_into(tmp: Path, out: Path, names: Sequence[str]) -> None:
    """Move the outputs ``names`` from ``tmp`` into ``out``, replacing what ``out`` had under
    those names (a name ``tmp`` lacks is removed from ``out``); other files are left alone.
    ``tmp`` is removed."""
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        src, dst = tmp / name, out / name
        if dst.is_dir() and not dst.is_symlink():
            shutil.rmtree(dst)
        elif dst.exists() or dst.is_symlink():
            dst.unlink()
        if src.exists():
            os.replace(src, dst)
    shutil.rmtree(tmp, ignore_errors=True)
