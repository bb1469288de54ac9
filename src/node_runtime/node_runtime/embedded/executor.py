"""The single-threaded executor (``rclpy.executors.SingleThreadedExecutor``).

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
from typing import TYPE_CHECKING, Any, Protocol

from .exceptions import ExternalShutdownException
from .task import Future
from .timer import Timer
from .wake_queue import WakeQueue

if TYPE_CHECKING:
    from .context import Context
    from .logger import RcutilsLogger
    from .node import Node

__all__ = ["Executable", "SingleThreadedExecutor", "run_callback"]

_NEVER = 1 << 62  # a deadline no timer reaches: none is due without a wake-up


class Executable(Protocol):
    """What the executor runs from its wake queue (subscriptions, services, clients):
    work queued by a Zenoh thread, one item per :meth:`execute_one`."""

    @property
    def node(self) -> Node: ...

    def queued(self) -> int:
        """How many items wait to be executed."""
        ...

    def execute_one(self) -> bool:
        """Run the callback of one queued item; False when there was none."""
        ...


class SingleThreadedExecutor:
    """Runs the callbacks of its nodes on the thread that spins it."""

    def __init__(self, *, context: Context | None = None) -> None:
        from .context import default_context

        self._context = context or default_context
        self._nodes: list[Node] = []
        self._node_order: tuple[Node, ...] = ()  # the same, replaced on change: read lock-free
        # None on the queue: a bare wake-up (look at the timers and for shutdown again)
        self._queue: WakeQueue[Executable | None] = WakeQueue()
        self._is_shutdown = False
        self._spinning = 0
        self._lock = threading.Lock()
        #: monotonic ns before which no timer can be due (0: poll them; see _poll_timers)
        self._timers_due_ns = 0
        self._context.track_executor(self)

    @property
    def context(self) -> Context:
        return self._context

    @property
    def is_spinning(self) -> bool:
        return self._spinning > 0

    def add_node(self, node: Node) -> bool:
        with self._lock:
            if node in self._nodes:
                return False
            self._nodes.append(node)
            self._node_order = tuple(self._nodes)
        node.attach_executor(self)
        return True

    def remove_node(self, node: Node) -> None:
        with self._lock:
            if node in self._nodes:
                self._nodes.remove(node)
                self._node_order = tuple(self._nodes)
        node.detach_executor(self)

    def get_nodes(self) -> list[Node]:
        return list(self._nodes)

    def wake(self, entity: Executable | None = None) -> None:
        """Queue ``entity``'s turn to run (or, without one, a wake-up to look at the timers
        and for shutdown); safe from any thread."""
        self._queue.put(entity)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        self._is_shutdown = True
        self.wake()
        for node in list(self._nodes):
            self.remove_node(node)
        return True

    # -- spinning ----------------------------------------------------------------------
    def _check_shutdown(self) -> None:
        context = self._context
        if context.shutdown_requested or not context.ok():
            if context.ok():
                context.try_shutdown()
            raise ExternalShutdownException()

    def spin(self) -> None:
        self._spinning += 1
        try:
            while not self._is_shutdown:
                self._spin_once(None)
        finally:
            self._spinning -= 1

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait up to ``timeout_sec`` (None: forever) and run at most one callback."""
        self._spinning += 1
        try:
            self._spin_once(timeout_sec)
        finally:
            self._spinning -= 1

    def _ready_timer(self) -> tuple[Timer | None, float | None]:
        wait: float | None = None
        for node in self._node_order:
            for timer in node.timer_entities:
                t = timer.readiness()
                if t is None:
                    continue
                if t == 0.0:
                    return timer, 0.0
                if wait is None or t < wait:
                    wait = t
        return None, wait

    def _poll_timers(self, now_ns: int) -> tuple[Timer | None, float | None]:
        """The ready timer, or None and the seconds until one may be due (None: unknown).

        The timers are polled only once the earliest wall-time deadline seen at the last
        poll has come, or after a bare wake-up: everything that can make a timer due
        sooner wakes the executor that way (a timer created or reset, a node added, a
        ROS clock's change for its timers), and a sim-time or canceled timer, which
        polls as "unknown", only becomes due through such a change."""
        due = self._timers_due_ns
        if now_ns < due:
            return None, (due - now_ns) / 1e9 if due != _NEVER else None
        timer, wait = self._ready_timer()
        if timer is None:
            self._timers_due_ns = _NEVER if wait is None else now_ns + int(wait * 1e9)
        return timer, wait

    def _spin_once(self, timeout_sec: float | None) -> None:
        self._check_shutdown()
        clock = time.monotonic_ns
        deadline = None if timeout_sec is None else \
            clock() + int(max(0.0, timeout_sec) * 1e9)
        wake_queue = self._queue
        while True:
            now = clock()
            timer, wait = self._poll_timers(now)
            if timer is not None:
                timer.execute_one()
                return
            if deadline is not None:
                remaining = max(0, deadline - now) / 1e9
                if wait is None or remaining < wait:
                    wait = remaining
            try:
                item = wake_queue.get(timeout=wait) if wait is None or wait > 0 \
                    else wake_queue.get_nowait()
            except queue.Empty:
                item = None
                if deadline is not None and clock() >= deadline:
                    self._timers_due_ns = 0
                    timer, _ = self._poll_timers(clock())
                    if timer is not None:
                        timer.execute_one()
                    return
            self._check_shutdown()
            if self._is_shutdown:
                return
            if item is None:  # a bare wake-up: look at every timer again
                self._timers_due_ns = 0
            elif item.node in self._node_order and item.execute_one():
                return
            # Past the deadline, what is queued still gets its turn (without waiting): a
            # bare wake-up or a stale entity ahead of a ready one must not use up the call.
            if deadline is not None and clock() >= deadline and wake_queue.empty():
                return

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


def run_callback(logger: RcutilsLogger, counter: Callable[[], None],
                 callback: Callable[..., Any], args: tuple[Any, ...],
                 what: str) -> tuple[bool, Any]:
    """Call ``callback(*args)``; on an exception log the traceback, count it, go on."""
    try:
        return True, callback(*args)
    except Exception as exc:
        counter()
        logger.error(f"{what} raised {type(exc).__name__}: {exc} (the node continues)\n"
                     + "".join(traceback.format_exception(exc)).rstrip())
        return False, None
