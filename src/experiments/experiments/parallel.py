"""Running independent pieces of work in forked worker processes, where that is safe."""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator
from typing import TypeVar

__all__ = ["can_fork", "default_jobs", "fork_map"]

T = TypeVar("T")


def default_jobs() -> int:
    """Workers by default: the machine's cores, at most 2 (each run or figure is one core)."""
    return max(1, min(2, os.cpu_count() or 1))


def can_fork() -> bool:
    """Whether forking is available and safe: the ``fork`` start method exists and this
    process runs no other thread (forking a multi-threaded process can deadlock)."""
    return "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1


def fork_map(func: Callable[[int], T], count: int, jobs: int) -> Iterator[T]:
    """``func(0) .. func(count - 1)``, in order, as they complete.

    With ``jobs > 1`` and :func:`can_fork`, the calls run in that many forked workers
    (``func`` and the data it reads are inherited, not pickled; results are pickled
    back); otherwise they run here, one after the other. The pool is closed when the
    iterator is exhausted or dropped.
    """
    if jobs <= 1 or count <= 1 or not can_fork():
        for i in range(count):
            yield func(i)
        return
    pool = multiprocessing.get_context("fork").Pool(min(jobs, count))
    try:
        yield from pool.imap(func, range(count))
    finally:
        pool.terminate()
        pool.join()
