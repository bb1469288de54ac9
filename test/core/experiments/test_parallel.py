"""fork_map: same results in order, forked or not; never forks a multi-threaded process."""

from __future__ import annotations

import os
import threading

from experiments.parallel import can_fork, fork_map


def _square_and_pid(i: int) -> tuple[int, int]:
    return i * i, os.getpid()


def test_results_in_order_serial_and_forked():
    serial = list(fork_map(_square_and_pid, 6, jobs=1))
    assert [r for r, _ in serial] == [0, 1, 4, 9, 16, 25]
    assert {pid for _, pid in serial} == {os.getpid()}
    forked = list(fork_map(_square_and_pid, 6, jobs=2))
    assert [r for r, _ in forked] == [0, 1, 4, 9, 16, 25]
    if can_fork():
        assert os.getpid() not in {pid for _, pid in forked}


def test_no_fork_while_another_thread_runs():
    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)
    worker.start()
    try:
        assert not can_fork()
        results = list(fork_map(_square_and_pid, 3, jobs=2))
        assert {pid for _, pid in results} == {os.getpid()}
    finally:
        stop.set()
        worker.join()
