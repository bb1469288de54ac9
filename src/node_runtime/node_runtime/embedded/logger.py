"""Loggers with rclpy's interface (``rclpy.logging``), printing to stderr as rcutils does.

Line format ``[INFO] [1700000000.123456789] [talker]: message`` (rcutils' default); a
node's logger also publishes each record on ``/rosout`` (rcl_interfaces/Log), as rcl does;
``RCUTILS_CONSOLE_OUTPUT_FORMAT`` may change it with the tokens ``{severity}``, ``{name}``,
``{message}``, ``{time}``, ``{time_as_nanoseconds}``. Levels are hierarchical over dotted
names: ``talker.child`` inherits ``talker``'s level unless set itself.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from enum import IntEnum
from typing import Any

__all__ = ["LogSink", "LoggingSeverity", "RcutilsLogger", "get_logger", "set_logger_level"]

#: Where a node's logger also sends each record (its /rosout publisher):
#: ``sink(severity, logger name, message, "file:line" of the caller)``.
LogSink = Callable[[int, str, str, str], None]


class LoggingSeverity(IntEnum):
    UNSET = 0
    DEBUG = 10
    INFO = 20
    WARN = 30
    ERROR = 40
    FATAL = 50


_levels: dict[str, int] = {}
_default_level = LoggingSeverity.INFO
_lock = threading.Lock()
_once_seen: set[tuple[str, str]] = set()
_throttle_last: dict[tuple[str, str], float] = {}
_skip_seen: set[tuple[str, str]] = set()
_DEFAULT_FORMAT = "[{severity}] [{time}] [{name}]: {message}"


def set_default_level(level: int) -> None:
    global _default_level
    _default_level = LoggingSeverity(level)


def set_logger_level(name: str, level: int) -> None:
    with _lock:
        if level == LoggingSeverity.UNSET:
            _levels.pop(name, None)
        else:
            _levels[name] = int(LoggingSeverity(level))


def get_effective_level(name: str) -> LoggingSeverity:
    parts = name.split(".") if name else []
    while parts:
        level = _levels.get(".".join(parts))
        if level is not None:
            return LoggingSeverity(level)
        parts.pop()
    return _default_level


def _emit(severity: LoggingSeverity, name: str, message: str) -> None:
    fmt = os.environ.get("RCUTILS_CONSOLE_OUTPUT_FORMAT") or _DEFAULT_FORMAT
    ns = time.time_ns()
    line = (fmt.replace("{severity}", severity.name)
            .replace("{name}", name)
            .replace("{time_as_nanoseconds}", str(ns))
            .replace("{time}", f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}")
            .replace("{message}", message))
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass  # stderr closed: logging must never take a node down


class RcutilsLogger:
    """A named logger (``rclpy.impl.rcutils_logger.RcutilsLogger``)."""

    def __init__(self, name: str = "", sink: LogSink | None = None) -> None:
        self.name = name
        self._sink = sink

    def get_child(self, name: str) -> RcutilsLogger:
        if not name:
            raise ValueError("Child logger name must not be empty")
        return RcutilsLogger(f"{self.name}.{name}" if self.name else name, self._sink)

    def set_level(self, level: int) -> None:
        set_logger_level(self.name, level)

    def get_effective_level(self) -> LoggingSeverity:
        return get_effective_level(self.name)

    def is_enabled_for(self, severity: int) -> bool:
        return severity >= self.get_effective_level()

    def log(self, message: Any, severity: int, **kwargs: Any) -> bool:
        severity = LoggingSeverity(severity)
        if not self.is_enabled_for(severity):
            return False
        key = (self.name, str(kwargs.get("_caller", message)))
        with _lock:
            if kwargs.get("once"):
                if key in _once_seen:
                    return False
                _once_seen.add(key)
            if kwargs.get("skip_first") and key not in _skip_seen:
                _skip_seen.add(key)
                return False
            period = kwargs.get("throttle_duration_sec")
            if period:
                now = time.monotonic()
                last = _throttle_last.get(key)
                if last is not None and now - last < float(period):
                    return False
                _throttle_last[key] = now
        _emit(severity, self.name, str(message))
        if self._sink is not None:
            self._sink(severity, self.name, str(message), kwargs.get("_caller", ""))
        return True

    def _caller_key(self) -> str:
        frame = sys._getframe(2)
        return f"{frame.f_code.co_filename}:{frame.f_lineno}"

    def debug(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, LoggingSeverity.DEBUG, _caller=self._caller_key(), **kwargs)

    def info(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, LoggingSeverity.INFO, _caller=self._caller_key(), **kwargs)

    def warning(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, LoggingSeverity.WARN, _caller=self._caller_key(), **kwargs)

    warn = warning

    def error(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, LoggingSeverity.ERROR, _caller=self._caller_key(), **kwargs)

    def fatal(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, LoggingSeverity.FATAL, _caller=self._caller_key(), **kwargs)


def get_logger(name: str) -> RcutilsLogger:
    return RcutilsLogger(name)
