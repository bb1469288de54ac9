"""Sends that may wait on a peer, run on a thread of their own so that no callback waits
for them (``docs/runtime.md``, "Sends that wait on a peer").

Two kinds of send in Zenoh 1.10 can wait as long as a peer does not take data, up to the
5 s after which Zenoh closes the transport to it (``wait_before_close``), and again at the
next one:

* a transient-local publish (a node's ``/rosout`` records): it is an advanced publisher,
  whose ``put`` waits while its cache answers a subscriber's history or recovery query
  with ``BLOCK`` replies (``benchmarks/rosout_hold.py`` shows it);
* a service reply, sent with ``BLOCK`` (``benchmarks/zenoh_blocked_peer.py``).

Sent from the executor, either would stop a node's timers and callbacks for that long; a
log call made by a reception callback would stop that reception too. A Context has one
:class:`SendQueue` for each kind: the caller only queues the send (up to the queue's
capacity; beyond, it is refused, counted, and the first refusal of a run of them is said
on stderr), and the queue's thread runs the sends in the order they came.
"""

from __future__ import annotations

import collections
import sys
import threading
import time
from collections.abc import Callable

__all__ = ["REPLY_CAPACITY", "ROSOUT_CAPACITY", "SendQueue"]

#: Log records that may wait to be published (rcl's rosout history depth).
ROSOUT_CAPACITY = 1000
#: Service replies that may wait to be sent.
REPLY_CAPACITY = 10_000


class SendQueue:
    """Runs queued sends on a thread of its own (started at the first), in order."""

    def __init__(self, name: str, what: str, capacity: int) -> None:
        self.name = name
        self._what = what  # what is sent, for the stderr line ("log records")
        self._capacity = capacity
        self._queue: collections.deque[Callable[[], None]] = collections.deque()
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._queued = 0  # sends ever queued
        self._finished = 0  # sends run (or failed)
        self._refusing = False  # within a run of refused sends
        #: Sends refused because the queue was full or closed.
        self.dropped = 0
        #: Sends run.
        self.sent = 0
        #: The longest a single send took (s): how long the thread was held.
        self.longest_send_s = 0.0

    def submit(self, send: Callable[[], None]) -> bool:
        """Queue ``send``; False (counted in :attr:`dropped`) when it was refused."""
        with self._cond:
            if self._closed or len(self._queue) >= self._capacity:
                self.dropped += 1
                if not self._refusing:
                    self._refusing = True
                    print(f"[node_runtime] {self.name}: held up; {self._what} are dropped "
                          f"({self.dropped} so far)", file=sys.stderr, flush=True)
                return False
            self._refusing = False
            self._queue.append(send)
            self._queued += 1
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self.name,
                                                daemon=True)
                self._thread.start()
            self._cond.notify_all()
        return True

    def pending(self) -> int:
        """Sends queued and not yet taken by the thread."""
        with self._cond:
            return len(self._queue)

    def flush(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s until every send queued so far has run; whether they
        have."""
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
        """Run what is queued (waiting up to ``timeout`` s), then stop the thread; later
        sends are refused."""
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
                send = self._queue.popleft()
            started = time.monotonic()
            try:
                send()
                self.sent += 1
            except Exception:  # a failed send (a peer gone) must not stop the others
                pass
            finally:
                self.longest_send_s = max(self.longest_send_s, time.monotonic() - started)
                with self._cond:
                    self._finished += 1
                    self._cond.notify_all()
