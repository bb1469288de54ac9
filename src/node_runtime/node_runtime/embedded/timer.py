"""Timers with rcl's scheduling rules (``rclpy.timer.Timer``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .clock import Clock, ROSClock

if TYPE_CHECKING:
    from .node import Node

__all__ = ["Timer"]


class Timer:
    """A periodic timer on a clock (``rclpy.timer.Timer``); rcl's scheduling rules.

    The next call moves forward by exactly one period; if the timer fell behind by more
    than a period, missed calls are skipped (one call, then back on the grid). On a clock
    that jumps backwards (sim time reset) the timer restarts from the new time.
    """

    def __init__(self, callback: Callable[[], Any], period_ns: int, clock: Clock,
                 node: Node, *, autostart: bool = True) -> None:
        if period_ns < 0:
            raise ValueError(f"timer period must be non-negative, got {period_ns} ns")
        self.callback = callback
        self._period_ns = int(period_ns)
        self._clock = clock
        self._node = node
        self._canceled = not autostart
        self._destroyed = False
        now = clock.now_ns()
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
        now = self._clock.now_ns()
        self._last_call_ns = now
        self._next_call_ns = now + self._period_ns
        self._canceled = False
        self._node.wake()

    def is_ready(self) -> bool:
        return self.readiness() == 0.0

    def time_until_next_call(self) -> int | None:
        if self._canceled or self._destroyed:
            return None
        return self._next_call_ns - self._clock.now_ns()

    def time_since_last_call(self) -> int:
        return self._clock.now_ns() - self._last_call_ns

    def readiness(self) -> float | None:
        """What the executor polls, from one reading of the clock: 0.0 when ready, else the
        seconds of wall time the executor may wait before it can be due, or None when that
        is unknown (sim time, where the clock's change callback wakes it) or it never will
        be (canceled)."""
        if self._canceled or self._destroyed:
            return None
        clock = self._clock
        now = clock.now_ns()
        if now < self._last_call_ns:  # clock went backwards: restart from now
            self._last_call_ns = now
            self._next_call_ns = now + self._period_ns
        left = self._next_call_ns - now
        if left <= 0:
            return 0.0
        if isinstance(clock, ROSClock) and clock.ros_time_is_active:
            return None  # sim time: woken by the clock subscription
        return left / 1e9

    def _call(self) -> None:
        now = self._clock.now_ns()
        self._last_call_ns = now
        nxt = self._next_call_ns + self._period_ns
        if nxt < now:
            if self._period_ns == 0:
                nxt = now
            else:
                behind = now - nxt
                nxt += (1 + (behind - 1) // self._period_ns) * self._period_ns
        self._next_call_ns = nxt

    def execute_one(self) -> bool:
        """Run the callback once (the executor calls this when :meth:`is_ready`)."""
        self._call()
        self._node.run_callback(self.callback, (), what="timer callback")
        return True

    def destroy(self) -> None:
        self._destroyed = True
        self._node.forget_entity(self)
