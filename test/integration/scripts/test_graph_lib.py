"""scripts/graph_lib.sh: a signal that arrives while a node is being forked still stops it."""

from __future__ import annotations

import os
import signal
import subprocess
import time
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


def _left_after_signal(forker: Path, graph_lib: Path, sig: signal.Signals, wait_until: Any,
                       live_pids: Any) -> list[int]:
    """Start the forker, signal it once it has 30 processes, and return those still alive
    10 s after it exited (every one is killed before returning)."""
    proc = subprocess.Popen(["bash", str(forker), str(graph_lib)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_until(lambda: len(live_pids(proc.pid)) >= 30, 60, "30 processes forked")
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert "interrupted: stopping every node" in err
        deadline = time.monotonic() + 10
        while live_pids(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        return list(live_pids(proc.pid))
    finally:
        for pid in live_pids(proc.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_fork_leaves_no_process_behind(repo_root: Path, tmp_path: Path,
                                                         wait_until: Any, live_pids: Any,
                                                         sig: signal.Signals) -> None:
    forker = tmp_path / "forker.sh"
    forker.write_text(_FORKER)
    graph_lib = repo_root / "scripts" / "graph_lib.sh"
    left = [_left_after_signal(forker, graph_lib, sig, wait_until, live_pids) for _ in range(5)]
    assert left == [[]] * 5
