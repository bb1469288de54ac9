"""Every running node's Python thread stacks, for the benchmark scripts whose wait for a
node ran out (``bench_graph.py``, ``fault_campaign.py``: each imports this from its own
directory)."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

_STACK_LINES = ("Thread 0x", "Current thread 0x", "  File ")


def node_stacks(nodes: Mapping[str, tuple[subprocess.Popen[Any], Path]],
                wait: float = 1.0) -> dict[str, str]:
    """SIGUSR1 to every node process still running (the node runner prints each thread's
    stack and goes on, :func:`node_runtime.execution.dump_stacks_on_sigusr1`), ``wait`` s,
    then, by name, the stack lines the dump added to the process's log file."""
    sizes = {}
    for name, (popen, log) in nodes.items():
        if popen.poll() is None:
            sizes[name] = log.stat().st_size
            try:
                popen.send_signal(signal.SIGUSR1)
            except ProcessLookupError:
                pass
    time.sleep(wait)
    dumps = {}
    for name, size in sizes.items():
        with nodes[name][1].open("rb") as f:
            f.seek(size)
            text = f.read().decode(errors="replace")
        dumps[name] = "\n".join(line for line in text.splitlines()
                                if line.startswith(_STACK_LINES))
    return dumps
