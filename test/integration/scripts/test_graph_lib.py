"""scripts/graph_lib.sh: a signal that arrives while a node is being forked still stops it."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.slow

# Forks `sleep 60` through graph_lib's start() as fast as it can (at most 400), then waits:
# a signal lands during a fork most of the time, when bash runs the trap before start()
# has recorded the new process.
_FORKER = """set -euo pipefail
PROG=forker
. "$1"
for _ in $(seq 400); do start sleeper /dev/null sleep 60; done
wait
"""


@contextmanager
def _script(text: str, tmp_path: Path, graph_lib: Path, live_pids: Any
            ) -> Iterator[subprocess.Popen[str]]:
    """``bash -c TEXT`` sourcing ``graph_lib`` (its ``$1``), in a session of its own; every
    process of that session is killed on leaving."""
    script = tmp_path / "script.sh"
    script.write_text(text)
    proc = subprocess.Popen(["bash", str(script), str(graph_lib)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        yield proc
    finally:
        for pid in live_pids(proc.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=10)


def _left_behind(live_pids: Any, sid: int) -> list[int]:
    """The processes of session ``sid`` still alive once its script has exited (at most
    10 s for the last ones to end)."""
    deadline = time.monotonic() + 10
    while live_pids(sid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return list(live_pids(sid))


def _left_after_signal(tmp_path: Path, graph_lib: Path, sig: signal.Signals, wait_until: Any,
                       live_pids: Any) -> list[int]:
    """Run the forker, signal it once it has 30 processes, and return those left behind."""
    with _script(_FORKER, tmp_path, graph_lib, live_pids) as proc:
        wait_until(lambda: len(live_pids(proc.pid)) >= 30, 60, "30 processes forked")
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert "interrupted: stopping every node" in err
        return _left_behind(live_pids, proc.pid)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_fork_leaves_no_process_behind(repo_root: Path, tmp_path: Path,
                                                         wait_until: Any, live_pids: Any,
                                                         sig: signal.Signals) -> None:
    graph_lib = repo_root / "scripts" / "graph_lib.sh"
    left = [_left_after_signal(tmp_path, graph_lib, sig, wait_until, live_pids)
            for _ in range(5)]
    assert left == [[]] * 5


# One node that ignores SIGINT (`sleep 61`, only SIGKILL ends it) and one that does not.
_STUBBORN = """set -euo pipefail
PROG=forker
. "$1"
start stubborn /dev/null bash -c 'trap "" INT; exec sleep 61'
start sleeper /dev/null sleep 62
wait
"""


def _commands(live_pids: Any, sid: int) -> list[str]:
    out = []
    for pid in live_pids(sid):
        try:
            out.append(Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode())
        except OSError:
            pass
    return out


def test_a_second_ctrl_c_during_the_stop_kills_what_is_left(repo_root: Path, tmp_path: Path,
                                                            wait_until: Any,
                                                            live_pids: Any) -> None:
    graph_lib = repo_root / "scripts" / "graph_lib.sh"
    with _script(_STUBBORN, tmp_path, graph_lib, live_pids) as proc:
        wait_until(lambda: sum("sleep 6" in c for c in _commands(live_pids, proc.pid)) == 2, 60,
                   "both nodes started")
        proc.send_signal(signal.SIGINT)
        # the stop has begun: the node that takes SIGINT is gone, the stubborn one waits
        wait_until(lambda: not any("sleep 62" in c for c in _commands(live_pids, proc.pid)),
                   30, "the first SIGINT to stop the sleeper")
        assert any("sleep 61" in c for c in _commands(live_pids, proc.pid))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert "interrupted again: stopping every node within 3 s" in err
        assert _left_behind(live_pids, proc.pid) == []
