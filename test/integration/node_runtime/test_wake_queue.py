"""The executor's wake queue: FIFO from many threads, and a timeout that always ends."""

from __future__ import annotations

import itertools
import queue
import threading

import pytest

from node_runtime.embedded import wake_queue
from node_runtime.embedded.wake_queue import WakeQueue


def test_items_come_out_in_order_and_an_empty_queue_says_so() -> None:
    q: WakeQueue[int] = WakeQueue()
    assert q.empty() and q.qsize() == 0
    with pytest.raises(queue.Empty):
        q.get_nowait()
    with pytest.raises(queue.Empty):
        q.get(timeout=0.01)
    for i in range(3):
        q.put(i)
    assert q.qsize() == 3
    assert [q.get(), q.get_nowait(), q.get(timeout=0)] == [0, 1, 2]


def test_a_timeout_that_passes_after_a_spurious_wake_up_still_ends(monkeypatch) -> None:
    """Where ``SimpleQueue.get`` waits forever: its lock left free by two puts taken
    without waiting, the first try takes it, and the deadline passes before the wait is
    recomputed (here the clock jumps 10 s right after that first try)."""
    q: WakeQueue[int] = WakeQueue()
    q.put(1)
    q.put(2)
    q.get()
    q.get()                                   # empty, its signal lock free
    readings = itertools.chain([100.0, 100.0], itertools.repeat(110.0))
    monkeypatch.setattr(wake_queue, "monotonic", lambda: next(readings))
    outcome: list[str] = []

    def get() -> None:
        try:
            q.get(timeout=0.001)
            outcome.append("item")
        except queue.Empty:
            outcome.append("empty")

    thread = threading.Thread(target=get, daemon=True)
    thread.start()
    thread.join(5.0)
    if thread.is_alive():
        q.put(0)                              # let it go before failing
    assert outcome == ["empty"]


def test_items_from_many_threads_each_reach_a_waiting_consumer_once() -> None:
    q: WakeQueue[tuple[int, int]] = WakeQueue()
    producers, per_producer = 4, 2000
    received: list[tuple[int, int]] = []

    def produce(p: int) -> None:
        for i in range(per_producer):
            q.put((p, i))

    threads = [threading.Thread(target=produce, args=(p,)) for p in range(producers)]
    for t in threads:
        t.start()
    empties = 0
    while len(received) < producers * per_producer and empties < 1000:
        try:
            received.append(q.get(timeout=0.005))
        except queue.Empty:
            empties += 1
    for t in threads:
        t.join(5.0)
    assert sorted(received) == [(p, i) for p in range(producers) for i in range(per_producer)]
    for p in range(producers):                # each producer's items in its order
        assert [i for q_, i in received if q_ == p] == list(range(per_producer))
