"""What Linux's ``/proc`` says about a process and the machine, for the benchmark scripts
(``bench_graph.py``, ``fault_campaign.py``: each imports this from its own directory)."""

from __future__ import annotations

import os
from pathlib import Path

_CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float | None:
    """CPU time process ``pid`` used so far, user + system (``/proc/<pid>/stat``), s; None
    once it has gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as ``/proc/loadavg`` prints them."""
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])
