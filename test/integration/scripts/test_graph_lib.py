"""scripts/graph_lib.sh: a signal during a fork still stops the new node; a second one during
the stop kills what is left."""

from __future__ import annotations

import signal
import subprocess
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


def _run_sourcing_graph_lib(scripts: Any, text: str, tmp_path: Path
                            ) -> subprocess.Popen[str]:
    """``bash`` running ``text``, which sources ``scripts/graph_lib.sh`` (its ``$1``)."""
    script = tmp_path / "script.sh"
    script.write_text(text)
    return scripts.spawn("bash", str(script), str(scripts.root / "scripts" / "graph_lib.sh"))


def _left_after_signal(scripts: Any, tmp_path: Path, sig: signal.Signals, wait_until: Any,
                       live_pids: Any, left_behind: Any) -> list[int]:
    """Run the forker, signal it once it has 30 processes, and return those left behind."""
    proc = _run_sourcing_graph_lib(scripts, _FORKER, tmp_path)
    wait_until(lambda: len(live_pids(proc.pid)) >= 30, 60, "30 processes forked")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted: stopping every node" in err
    return list(left_behind(proc.pid))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_fork_leaves_no_process_behind(scripts: Any, tmp_path: Path,
                                                         wait_until: Any, live_pids: Any,
                                                         left_behind: Any,
                                                         sig: signal.Signals) -> None:
    left = [_left_after_signal(scripts, tmp_path, sig, wait_until, live_pids, left_behind)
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


def test_a_second_ctrl_c_during_the_stop_kills_what_is_left(scripts: Any, tmp_path: Path,
                                                            wait_until: Any, live_pids: Any,
                                                            left_behind: Any) -> None:
    proc = _run_sourcing_graph_lib(scripts, _STUBBORN, tmp_path)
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
    assert left_behind(proc.pid) == []
