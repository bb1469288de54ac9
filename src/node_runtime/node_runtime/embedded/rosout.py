"""The ``/rosout`` writer: publishes the log records of a Context's nodes from a thread of
its own, so that a log call never waits on the network (``docs/runtime.md``, "Logging").

A node's ``/rosout`` publisher is TRANSIENT_LOCAL (rcl's rosout profile), which on Zenoh is
an advanced publisher with a cache. While that cache answers a late joiner's or a
recovering subscriber's query, its ``put`` waits; when the querying peer has stopped
reading, the wait lasts until Zenoh gives up on that peer (``wait_before_close``, 5 s), and
it can happen again at the next query (``benchmarks/rosout_hold.py`` shows it).
Published inline, a warning logged by a control loop would hold that loop as long. Here the
caller only queues the record (up to :data:`CAPACITY`; beyond, records are dropped and
counted, and the first drop of a run of them is said on stderr); one thread per Context
publishes them in order.
"""

from __future__ import annotations

import collections
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .publisher import Publisher

__all__ = ["CAPACITY", "RosoutWriter"]

#: Records that may wait to be published (rcl's rosout history depth).
CAPACITY = 1000


class RosoutWriter:
    """Publishes queued ``(publisher, Log message)`` pairs on a thread of its own, in the
    order they were queued."""

    def __init__(self, capacity: int = CAPACITY) -> None:
        self._capacity = capacity
        self._queue: collections.deque[tuple[Publisher, Any]] = collections.deque()
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._queued = 0  # records ever queued
        self._finished = 0  # records published or given up
        self._dropping = False  # within a run of dropped records
        #: Records dropped because the queue was full or the writer closed.
        self.dropped = 0
        #: Records published.
        self.published = 0
        #: The longest a single publish took (s): how long the writer was held.
        self.longest_publish_s = 0.0

    def submit(self, publisher: Publisher, message: Any) -> bool:
        """Queue ``message`` for ``publisher``; False (and counted) if it was dropped."""
        with self._cond:
            if self._closed or len(self._queue) >= self._capacity:
                self.dropped += 1
                if not self._dropping:
                    self._dropping = True
                    print(f"[node_runtime] /rosout: the log writer is held up; records are "
                          f"dropped ({self.dropped} so far; the console still shows them)",
                          file=sys.stderr, flush=True)
                return False
            self._dropping = False
            self._queue.append((publisher, message))
            self._queued += 1
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="rosout-writer",
                                                daemon=True)
                self._thread.start()
            self._cond.notify_all()
        return True

    def pending(self) -> int:
        """Records queued and not yet taken by the thread."""
        with self._cond:
            return len(self._queue)

    def flush(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s until every record queued so far has been handled;
        whether they were."""
        deadline = time.monotonic() + timeout
        with self._cond:
            target = self._queued
            while self._finished < target:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(remaining)
        return True

    def close(self, timeout: float = 1.0) -> None:
        """Publish what is queued (waiting up to ``timeout`` s), then stop the thread; later
        records are dropped."""
        self.flush(timeout)
        with self._cond:
            self._closed = True
            self._cond.notify_all()
            thread = self._thread
        if thread is not None:
            thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closed:
                    self._cond.wait()
                if not self._queue:
                    return
                publisher, message = self._queue.popleft()
            try:
                if not publisher.destroyed:
                    started = time.monotonic()
                    publisher.publish(message)
                    self.longest_publish_s = max(self.longest_publish_s,
                                                 time.monotonic() - started)
                    self.published += 1
            except Exception:  # logging must never take a node down
                pass
            finally:
                with self._cond:
                    self._finished += 1
                    self._cond.notify_all()
