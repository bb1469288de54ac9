"""Running independent pieces of work in forked worker processes, where that is safe."""

from __future__ import annotations

import multiprocessing
import os
import signal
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


#: The signals that end a pipeline; the parent handles them, workers leave them to it.
_INTERRUPTS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _leave_interrupts_to_the_parent() -> None:
    """A worker's signal handling: Ctrl-C (SIGINT, sent to the whole process group) is the
    parent's to handle, so it is ignored here; SIGTERM and SIGHUP (the parent's
    ``terminate``) end the worker at once, silently. Then the signals blocked while the
    pool was made are let through."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _INTERRUPTS)


def fork_map(func: Callable[[int], T], count: int, jobs: int, *,
             tick: Callable[[], None] | None = None, interval: float = 0.2) -> Iterator[T]:
    """``func(0) .. func(count - 1)``, in order, as they complete.

    With ``jobs > 1`` and :func:`can_fork`, the calls run in that many forked workers
    (``func`` and the data it reads are inherited, not pickled; results are pickled
    back) while this process calls ``tick`` every ``interval`` s as it waits; otherwise
    they run here, one after the other. The pool is closed when the iterator is
    exhausted or dropped. Workers leave Ctrl-C to this process (which ends them), so an
    interrupt prints nothing from them.

    The interrupting signals are blocked while the pool is made: an interrupt raised
    half-way through ``Pool()`` would leave its workers and its maintenance thread
    running with no pool to terminate (that thread then forks new workers at exit, which
    hang on a lock held by the dead parent). The pool's threads keep them blocked, so
    they reach this thread; they are blocked again while the pool is terminated.
    """
    if jobs <= 1 or count <= 1 or not can_fork():
        for i in range(count):
            yield func(i)
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _INTERRUPTS)
    pool = None
    try:
        pool = multiprocessing.get_context("fork").Pool(
            min(jobs, count), initializer=_leave_interrupts_to_the_parent)
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # a pending one raises here
        results = pool.imap(func, range(count))
        while True:
            try:
                item = results.next(timeout=interval)
            except multiprocessing.TimeoutError:
                if tick is not None:
                    tick()
                continue
            except StopIteration:
                return
            yield item
    finally:
        signal.pthread_sigmask(signal.SIG_BLOCK, _INTERRUPTS)  # a second Ctrl-C waits
        try:
            if pool is not None:
                pool.terminate()
                pool.join()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)
