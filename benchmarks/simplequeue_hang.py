"""``queue.SimpleQueue.get(timeout=...)`` that never returns, and the executor's queue.

    .venv/bin/python benchmarks/simplequeue_hang.py [--seconds 10] [--hogs 3]

Repeats, on each queue for ``--seconds`` s while ``--hogs`` busy processes keep the cores
full: two ``put`` calls, two ``get`` calls that take the items without waiting (which
leaves ``SimpleQueue``'s lock free), then a ``get`` with a 2 µs timeout on the empty
queue, which must raise ``queue.Empty``. A watchdog thread counts every such ``get``
still waiting after 0.5 s as a hang and ends it with a ``put``. CPython's
``SimpleQueue`` hangs when the thread is preempted between its first lock attempt and its
timeout's recomputation (``node_runtime.embedded.wake_queue``); the executor's
``WakeQueue`` should never. Prints the gets and hangs of each.
"""

from __future__ import annotations

import argparse
import multiprocessing
import queue
import sys
import threading
import time
from typing import Any

from node_runtime.embedded.wake_queue import WakeQueue


def _hog() -> None:
    while True:
        pass


def _run(q: Any, seconds: float) -> tuple[int, int]:
    since = [0.0]
    hangs = [0]
    done = threading.Event()

    def watchdog() -> None:
        while not done.wait(0.05):
            if since[0] and time.monotonic() - since[0] > 0.5:
                hangs[0] += 1
                since[0] = 0.0
                q.put("unblock")

    thread = threading.Thread(target=watchdog, daemon=True)
    thread.start()
    gets = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        q.put(1)
        q.put(2)
        q.get()
        q.get()
        since[0] = time.monotonic()
        try:
            q.get(timeout=2e-6)
        except queue.Empty:
            pass
        since[0] = 0.0
        while not q.empty():
            q.get_nowait()
        gets += 1
    done.set()
    thread.join()
    return gets, hangs[0]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--hogs", type=int, default=3)
    args = parser.parse_args()
    hogs = [multiprocessing.Process(target=_hog, daemon=True) for _ in range(args.hogs)]
    for hog in hogs:
        hog.start()
    try:
        for name, q in (("queue.SimpleQueue", queue.SimpleQueue()), ("WakeQueue", WakeQueue())):
            gets, hangs = _run(q, args.seconds)
            print(f"{name:18s} {gets:8d} gets with a 2 us timeout, {hangs} never returned "
                  f"(ended by a put after 0.5 s)", flush=True)
    finally:
        for hog in hogs:
            hog.terminate()
    print(f"Python {sys.version.split()[0]}, {args.hogs} busy processes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
