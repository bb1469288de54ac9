"""Single-threaded executor, timers and futures (``rclpy.executors``, ``rclpy.timer``,
``rclpy.task``).

Zenoh delivers samples, queries and replies on its own threads; those only queue the data
on the entity and put the entity on its executor's wake queue. Every user callback --
subscriptions, timers, services, client responses, parameter callbacks -- runs on the
thread that calls ``spin``/``spin_once``, one callback per ``spin_once`` as in rclpy.

Unlike rclpy, a callback that raises does not stop ``spin``: the exception is logged with
its traceback and counted (``Node.callback_errors``), and the node lives on.
"""

from __future__ import annotations

import queue
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

from .clock import Clock, ROSClock
from .exceptions import ExternalShutdownException

__all__ = ["Future", "SingleThreadedExecutor", "Timer"]

_WAKE = object()  # sentinel: re-evaluate timers / shutdown


class Future:
    """The result of an asynchronous operation (``rclpy.task.Future``)."""

    def __init__(self, *, executor: Any = None) -> None:
        self._done = threading.Event()
        self._result: Any = None
        self._exception: BaseException | None = None
        self._cancelled = False
        self._callbacks: list[Callable[[Future], None]] = []
        self._lock = threading.Lock()

    def done(self) -> bool:
        return self._done.is_set()

    def cancelled(self) -> bool:
        return self._cancelled

    def cancel(self) -> None:
        with self._lock:
            if self._done.is_set():
                return
            self._cancelled = True
        self._finish()

    def result(self) -> Any:
        if self._exception is not None:
            raise self._exception
        return self._result

    def exception(self) -> BaseException | None:
        return self._exception

    def set_result(self, result: Any) -> None:
        with self._lock:
            self._result = result
        self._finish()

    def set_exception(self, exception: BaseException) -> None:
        with self._lock:
            self._exception = exception
        self._finish()

    def add_done_callback(self, callback: Callable[[Future], None]) -> None:
        with self._lock:
            if not self._done.is_set():
                self._callbacks.append(callback)
                return
        callback(self)

    def _finish(self) -> None:
        self._done.set()
        with self._lock:
            callbacks, self._callbacks = self._callbacks, []
        for callback in callbacks:
            callback(self)

    def _wait(self, timeout: float | None) -> bool:
        return self._done.wait(timeout)


class Timer:
    """A periodic timer on a clock (``rclpy.timer.Timer``); rcl's scheduling rules.

    The next call moves forward by exactly one period; if the timer fell behind by more
    than a period, missed calls are skipped (one call, then back on the grid). On a clock
    that jumps backwards (sim time reset) the timer restarts from the new time.
    """

    def __init__(self, callback: Callable[[], Any], period_ns: int, clock: Clock,
                 node: Any, *, autostart: bool = True) -> None:
        if period_ns < 0:
            raise ValueError(f"timer period must be non-negative, got {period_ns} ns")
        self.callback = callback
        self._period_ns = int(period_ns)
        self._clock = clock
        self._node = node
        self._canceled = not autostart
        self._destroyed = False
        now = clock._now_ns()
        self._last_call_ns = now
        self._next_call_ns = now + self._period_ns

    @property
    def clock(self) -> Clock:
        return self._clock

    @property
    def timer_period_ns(self) -> int:
        return self._period_ns

    @timer_period_ns.setter
    def timer_period_ns(self, value: int) -> None:
        self._period_ns = int(value)
        self.reset()

    def is_canceled(self) -> bool:
        return self._canceled

    def cancel(self) -> None:
        self._canceled = True

    def reset(self) -> None:
        now = self._clock._now_ns()
        self._last_call_ns = now
        self._next_call_ns = now + self._period_ns
        self._canceled = False
        self._node._wake()

    def is_ready(self) -> bool:
        if self._canceled or self._destroyed:
            return False
        now = self._clock._now_ns()
        if now < self._last_call_ns:  # clock went backwards: restart from now
            self._last_call_ns = now
            self._next_call_ns = now + self._period_ns
        return now >= self._next_call_ns

    def time_until_next_call(self) -> int | None:
        if self._canceled or self._destroyed:
            return None
        return self._next_call_ns - self._clock._now_ns()

    def time_since_last_call(self) -> int:
        return self._clock._now_ns() - self._last_call_ns

    def _wall_timeout(self) -> float | None:
        """Seconds of wall time to wait before this timer may be due (None: unknown)."""
        if self._canceled or self._destroyed:
            return None
        if isinstance(self._clock, ROSClock) and self._clock.ros_time_is_active:
            return None  # sim time: woken by the clock subscription
        return max(0.0, (self._next_call_ns - self._clock._now_ns()) / 1e9)

    def _call(self) -> None:
        now = self._clock._now_ns()
        self._last_call_ns = now
        nxt = self._next_call_ns + self._period_ns
        if nxt < now:
            if self._period_ns == 0:
                nxt = now
            else:
                behind = now - nxt
                nxt += (1 + (behind - 1) // self._period_ns) * self._period_ns
        self._next_call_ns = nxt

    def destroy(self) -> None:
        self._destroyed = True
        self._node._timers.discard(self)


class SingleThreadedExecutor:
    """Runs the callbacks of its nodes on the thread that spins it."""

    def __init__(self, *, context: Any = None) -> None:
        from .context import default_context

        self._context = context or default_context
        self._nodes: list[Any] = []
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._is_shutdown = False
        self._spinning = 0
        self._lock = threading.Lock()
        self._context._add_executor(self)

    @property
    def context(self) -> Any:
        return self._context

    @property
    def is_spinning(self) -> bool:
        return self._spinning > 0

    def add_node(self, node: Any) -> bool:
        with self._lock:
            if node in self._nodes:
                return False
            self._nodes.append(node)
        node._attach_executor(self)
        return True

    def remove_node(self, node: Any) -> None:
        with self._lock:
            if node in self._nodes:
                self._nodes.remove(node)
        node._detach_executor(self)

    def get_nodes(self) -> list[Any]:
        return list(self._nodes)

    def wake(self, entity: Any = _WAKE) -> None:
        self._queue.put(entity)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        self._is_shutdown = True
        self.wake()
        for node in list(self._nodes):
            self.remove_node(node)
        return True

    # -- spinning ----------------------------------------------------------------------
    def _check_shutdown(self) -> None:
        if self._context.shutdown_requested or not self._context.ok():
            if self._context.ok():
                self._context.try_shutdown()
            raise ExternalShutdownException()

    def spin(self) -> None:
        while not self._is_shutdown:
            self.spin_once()

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait up to ``timeout_sec`` (None: forever) and run at most one callback."""
        self._spinning += 1
        try:
            self._spin_once(timeout_sec)
        finally:
            self._spinning -= 1

    def _ready_timer(self) -> tuple[Timer | None, float | None]:
        wait: float | None = None
        for node in list(self._nodes):
            for timer in list(node._timers):
                if timer.is_ready():
                    return timer, 0.0
                t = timer._wall_timeout()
                if t is not None and (wait is None or t < wait):
                    wait = t
        return None, wait

    def _spin_once(self, timeout_sec: float | None) -> None:
        self._check_shutdown()
        deadline = None if timeout_sec is None else time.monotonic() + max(0.0, timeout_sec)
        while True:
            timer, wait = self._ready_timer()
            if timer is not None:
                self._run_timer(timer)
                return
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            if wait is None or (remaining is not None and remaining < wait):
                wait = remaining
            try:
                item = self._queue.get(timeout=wait) if wait is None or wait > 0 \
                    else self._queue.get_nowait()
            except queue.Empty:
                item = _WAKE
                if deadline is not None and time.monotonic() >= deadline:
                    timer, _ = self._ready_timer()
                    if timer is not None:
                        self._run_timer(timer)
                    return
            self._check_shutdown()
            if self._is_shutdown:
                return
            if item is not _WAKE and item._node in self._nodes:
                if item._execute_one():
                    return
            # Past the deadline, what is queued still gets its turn (without waiting): a
            # bare wake-up or a stale entity ahead of a ready one must not use up the call.
            if deadline is not None and time.monotonic() >= deadline and self._queue.empty():
                return

    def _run_timer(self, timer: Timer) -> None:
        timer._call()
        node = timer._node
        node._run_callback(timer.callback, (), what="timer callback")

    def spin_until_future_complete(self, future: Future,
                                   timeout_sec: float | None = None) -> None:
        if timeout_sec is None:
            while not future.done() and not self._is_shutdown:
                self.spin_once(timeout_sec=0.1)
            return
        end = time.monotonic() + timeout_sec
        while not future.done() and not self._is_shutdown:
            remaining = end - time.monotonic()
            if remaining <= 0:
                return
            self.spin_once(timeout_sec=min(remaining, 0.1))


def run_callback(logger: Any, counter: Callable[[], None], callback: Callable[..., Any],
                 args: tuple, what: str) -> tuple[bool, Any]:
    """Call ``callback(*args)``; on an exception log the traceback, count it, go on."""
    try:
        return True, callback(*args)
    except Exception as exc:
        counter()
        logger.error(f"{what} raised {type(exc).__name__}: {exc} (the node continues)\n"
                     + "".join(traceback.format_exception(exc)).rstrip())
        return False, None
