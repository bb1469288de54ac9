"""Time, Duration and clocks with rclpy's names and semantics (``rclpy.time``,
``rclpy.duration``, ``rclpy.clock``).

A ``ROS_TIME`` clock reads the system clock until ``use_sim_time`` activates the override,
which is then set from ``clock`` (rosgraph_msgs/Clock) messages, exactly as rclpy's
``TimeSource`` does; before the first message the override reads zero.
"""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Callable
from enum import IntEnum
from functools import total_ordering
from typing import TYPE_CHECKING, Any, overload

if TYPE_CHECKING:
    from .messages import Message

__all__ = ["Clock", "ClockType", "Duration", "ROSClock", "Time"]

_NS = 1_000_000_000


class ClockType(IntEnum):
    """``rcl_clock_type_t``."""

    UNINITIALIZED = 0
    ROS_TIME = 1
    SYSTEM_TIME = 2
    STEADY_TIME = 3


def _total_ns(seconds: float | int, nanoseconds: int) -> int:
    if isinstance(seconds, float):
        return round(seconds * _NS) + int(nanoseconds)
    return int(seconds) * _NS + int(nanoseconds)


@total_ordering
class Duration:
    """A signed span of time in integer nanoseconds (``rclpy.duration.Duration``)."""

    __slots__ = ("_ns",)

    def __init__(self, *, seconds: float | int = 0, nanoseconds: int = 0) -> None:
        self._ns = _total_ns(seconds, nanoseconds)

    @property
    def nanoseconds(self) -> int:
        return self._ns

    def to_msg(self) -> Message:
        """builtin_interfaces/msg/Duration (sec, nanosec with nanosec in [0, 1e9))."""
        from .messages import get_message

        sec, nsec = divmod(self._ns, _NS)
        return get_message("builtin_interfaces/msg/Duration")(sec=int(sec), nanosec=int(nsec))

    @classmethod
    def from_msg(cls, msg: Message) -> Duration:
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Duration) and self._ns == other._ns

    def __lt__(self, other: Duration) -> bool:
        if not isinstance(other, Duration):
            return NotImplemented
        return self._ns < other._ns

    def __hash__(self) -> int:
        return hash(("Duration", self._ns))

    def __add__(self, other: Duration) -> Duration:
        if not isinstance(other, Duration):
            return NotImplemented
        return Duration(nanoseconds=self._ns + other._ns)

    def __sub__(self, other: Duration) -> Duration:
        if not isinstance(other, Duration):
            return NotImplemented
        return Duration(nanoseconds=self._ns - other._ns)

    def __mul__(self, factor: float) -> Duration:
        return Duration(nanoseconds=int(self._ns * factor))

    __rmul__ = __mul__

    def __repr__(self) -> str:
        return f"Duration(nanoseconds={self._ns})"


@total_ordering
class Time:
    """A point in time of a given clock type (``rclpy.time.Time``); non-negative."""

    __slots__ = ("_clock_type", "_ns")

    def __init__(self, *, seconds: float | int = 0, nanoseconds: int = 0,
                 clock_type: ClockType = ClockType.SYSTEM_TIME) -> None:
        ns = _total_ns(seconds, nanoseconds)
        if ns < 0:
            raise ValueError(f"Time: total nanoseconds must be non-negative, got {ns}")
        if ns >= 2**63:
            raise OverflowError("Time: total nanoseconds value is too large")
        self._ns = ns
        self._clock_type = ClockType(clock_type)

    @property
    def nanoseconds(self) -> int:
        return self._ns

    @property
    def clock_type(self) -> ClockType:
        return self._clock_type

    def seconds_nanoseconds(self) -> tuple[int, int]:
        sec, nsec = divmod(self._ns, _NS)
        return int(sec), int(nsec)

    def to_msg(self) -> Message:
        """builtin_interfaces/msg/Time."""
        from .messages import get_message

        sec, nsec = divmod(self._ns, _NS)
        return get_message("builtin_interfaces/msg/Time")(sec=int(sec), nanosec=int(nsec))

    @classmethod
    def from_msg(cls, msg: Message, clock_type: ClockType = ClockType.ROS_TIME) -> Time:
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec, clock_type=clock_type)

    def _check(self, other: Time) -> None:
        if self._clock_type != other._clock_type:
            raise TypeError("Can't compare or subtract times with different clock types")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Time):
            return NotImplemented
        self._check(other)
        return self._ns == other._ns

    def __lt__(self, other: Time) -> bool:
        if not isinstance(other, Time):
            return NotImplemented
        self._check(other)
        return self._ns < other._ns

    def __hash__(self) -> int:
        return hash(("Time", self._ns, int(self._clock_type)))

    def __add__(self, other: Duration) -> Time:
        if not isinstance(other, Duration):
            return NotImplemented
        return Time(nanoseconds=self._ns + other.nanoseconds, clock_type=self._clock_type)

    __radd__ = __add__

    @overload
    def __sub__(self, other: Time) -> Duration: ...

    @overload
    def __sub__(self, other: Duration) -> Time: ...

    def __sub__(self, other: Time | Duration) -> Any:
        if isinstance(other, Time):
            self._check(other)
            return Duration(nanoseconds=self._ns - other._ns)
        if isinstance(other, Duration):
            return Time(nanoseconds=self._ns - other.nanoseconds, clock_type=self._clock_type)
        return NotImplemented

    def __repr__(self) -> str:
        return f"Time(nanoseconds={self._ns}, clock_type={self._clock_type.name})"


class Clock:
    """A clock of one type (``rclpy.clock.Clock``). ``Clock()`` is the system clock."""

    def __new__(cls, *, clock_type: ClockType = ClockType.SYSTEM_TIME) -> Clock:
        if clock_type == ClockType.ROS_TIME and cls is Clock:
            return super().__new__(ROSClock)
        return super().__new__(cls)

    def __init__(self, *, clock_type: ClockType = ClockType.SYSTEM_TIME) -> None:
        self._clock_type = ClockType(clock_type)
        self._changed = threading.Condition()
        self._sleepers = 0  # threads in sleep_until (changed under _changed)
        self._jump_callbacks: list[Callable[[], None]] = []

    @property
    def clock_type(self) -> ClockType:
        return self._clock_type

    def now(self) -> Time:
        return Time(nanoseconds=self.now_ns(), clock_type=self._clock_type)

    def now_ns(self) -> int:
        """``now()`` as integer nanoseconds, without building a ``Time`` (timers poll it)."""
        if self._clock_type == ClockType.STEADY_TIME:
            return _time.monotonic_ns()
        return _time.time_ns()

    def sleep_for(self, rel_time: Duration) -> bool:
        return self.sleep_until(self.now() + rel_time)

    def sleep_until(self, until: Time) -> bool:
        """Block until this clock reaches ``until``; True when reached."""
        if until.clock_type != self._clock_type:
            raise ValueError("until's clock type does not match this clock's")
        while True:
            remaining = (until - self.now()).nanoseconds
            if remaining <= 0:
                return True
            with self._changed:
                self._sleepers += 1
                try:
                    self._changed.wait(timeout=min(remaining / _NS, 0.1))
                finally:
                    self._sleepers -= 1

    def __repr__(self) -> str:
        return f"Clock(clock_type={self._clock_type.name})"


class ROSClock(Clock):
    """A ROS_TIME clock: system time, or the override set from ``clock`` under sim time."""

    def __init__(self, *, clock_type: ClockType = ClockType.ROS_TIME) -> None:
        super().__init__(clock_type=ClockType.ROS_TIME)
        self._ros_time_is_active = False
        self._override_ns = 0

    @property
    def ros_time_is_active(self) -> bool:
        """True while the clock reads the override (``use_sim_time``); settable."""
        return self._ros_time_is_active

    @ros_time_is_active.setter
    def ros_time_is_active(self, enabled: bool) -> None:
        self._ros_time_is_active = bool(enabled)
        self._notify()

    def set_ros_time_override(self, time: Time) -> None:
        self.set_ros_time_override_ns(time.nanoseconds)

    def set_ros_time_override_ns(self, ns: int) -> None:
        """:meth:`set_ros_time_override` from integer nanoseconds (the time source's
        path: no ``Time`` built per ``/clock`` message)."""
        self._override_ns = ns
        self._notify()

    def now_ns(self) -> int:
        return self._override_ns if self._ros_time_is_active else _time.time_ns()

    def add_change_callback(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` whenever the time source changes the clock (a new override or
        sim time switched on/off); what wakes timers under sim time. rclpy's nearest is
        ``create_jump_callback``, which filters by jump size."""
        self._jump_callbacks.append(callback)

    def remove_change_callback(self, callback: Callable[[], None]) -> None:
        """Forget ``callback`` (every time it was added); unknown callbacks are ignored."""
        self._jump_callbacks[:] = [c for c in self._jump_callbacks if c != callback]

    def _notify(self) -> None:
        if self._sleepers:  # a sleeper that misses it wakes by its 0.1 s timeout anyway
            with self._changed:
                self._changed.notify_all()
        for callback in list(self._jump_callbacks):
            callback()
