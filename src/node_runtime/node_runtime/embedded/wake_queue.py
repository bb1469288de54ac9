"""The executor's wake queue: ``queue.SimpleQueue``'s ``put`` and ``get``, with a timeout
that always ends.

CPython's ``SimpleQueue.get(timeout=t)`` (3.11) can wait forever. Its lock is left free
when two ``put`` calls came before a ``get`` that took their items without waiting; the
next ``get`` on the empty queue then takes the lock at its first, non-blocking try,
recomputes the timeout, and waits again with it. If the thread was preempted past the
deadline in between, the recomputed timeout is negative, which the lock takes as "wait
forever", until the next ``put``. An executor waiting for its next timer's deadline has
short timeouts, and a node whose only next event is its own timer (a simulator in real
time) then stops for good. ``benchmarks/simplequeue_hang.py`` shows it on a busy machine.
``threading.Lock.acquire(timeout=...)`` has no such case, and this queue waits on one.
"""

from __future__ import annotations

import collections
import queue
import threading
from time import monotonic
from typing import Generic, TypeVar

__all__ = ["WakeQueue"]

T = TypeVar("T")


class WakeQueue(Generic[T]):
    """A FIFO for many producer threads and one consumer (``SimpleQueue``'s ``put``,
    ``get``, ``get_nowait``, ``empty``, ``qsize``); ``get`` raises ``queue.Empty`` when its
    timeout ends."""

    def __init__(self) -> None:
        self._items: collections.deque[T] = collections.deque()
        # Released by a put to wake the consumer; held (taken by the consumer) while it
        # may wait. A release it does not need only makes its next wait start over.
        self._signal = threading.Lock()
        self._signal.acquire()
        self._held = True

    def put(self, item: T) -> None:
        """Append ``item`` and wake the consumer if it may wait (any thread)."""
        self._items.append(item)
        if self._held:
            self._held = False
            try:
                self._signal.release()
            except RuntimeError:  # another producer released it just now: one is enough
                pass

    def get(self, timeout: float | None = None) -> T:
        """The oldest item, waiting for one up to ``timeout`` s (None: as long as it
        takes); ``queue.Empty`` when the timeout ends first."""
        items = self._items
        deadline = None if timeout is None else monotonic() + timeout
        while not items:
            if deadline is None:
                self._signal.acquire()
            else:
                remaining = deadline - monotonic()
                if remaining <= 0 or not self._signal.acquire(timeout=remaining):
                    raise queue.Empty
            self._held = True  # then look again: the item may have come before the flag
        return items.popleft()

    def get_nowait(self) -> T:
        """The oldest item, or ``queue.Empty`` at once."""
        try:
            return self._items.popleft()
        except IndexError:
            raise queue.Empty from None

    def empty(self) -> bool:
        return not self._items

    def qsize(self) -> int:
        return len(self._items)
