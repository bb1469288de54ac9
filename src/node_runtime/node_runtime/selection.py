"""Which runtime this process uses: rclpy (ROS 2 Jazzy) or the embedded Zenoh runtime.

``NODE_RUNTIME`` chooses: ``auto`` (default: rclpy when ``import rclpy`` works, else
embedded), ``rclpy`` (required; an ImportError says why it failed) or ``embedded``.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Mapping

__all__ = ["ENV_VAR", "RuntimeSelectionError", "choose_runtime", "hold_choice_line",
           "log_choice_once", "release_choice_line"]

ENV_VAR = "NODE_RUNTIME"
_CHOICES = ("auto", "rclpy", "embedded")
_logged = False
_held = False
_reason = ""


class RuntimeSelectionError(ValueError):
    """``NODE_RUNTIME`` has a value other than auto, rclpy or embedded."""


def choose_runtime(env: Mapping[str, str] | None = None) -> str:
    """``"rclpy"`` or ``"embedded"``, following ``NODE_RUNTIME``."""
    global _reason
    env = os.environ if env is None else env
    wanted = env.get(ENV_VAR, "auto").strip().lower() or "auto"
    if wanted not in _CHOICES:
        raise RuntimeSelectionError(
            f"{ENV_VAR}={env.get(ENV_VAR)!r}: expected one of {', '.join(_CHOICES)}")
    if wanted == "embedded":
        _reason = f"{ENV_VAR}=embedded"
        return "embedded"
    try:
        importlib.import_module("rclpy")
    except ImportError as exc:
        if wanted == "rclpy":
            raise ImportError(f"{ENV_VAR}=rclpy but rclpy cannot be imported ({exc}); "
                              "source a ROS 2 Jazzy installation first") from exc
        _reason = "rclpy is not importable"
        return "embedded"
    _reason = f"{ENV_VAR}=rclpy" if wanted == "rclpy" else "rclpy is importable"
    return "rclpy"


def hold_choice_line() -> None:
    """Keep :func:`log_choice_once` quiet until :func:`release_choice_line` (so that a
    process that cannot start prints its one error line and nothing else)."""
    global _held
    _held = True


def release_choice_line(runtime: str, *, log: bool = True) -> None:
    """End :func:`hold_choice_line`; print the held line now when ``log``."""
    global _held
    _held = False
    if log:
        log_choice_once(runtime)


def log_choice_once(runtime: str) -> None:
    """One line on stderr, the first time a process initialises the runtime."""
    global _logged
    if _logged or _held:
        return
    _logged = True
    what = ("rclpy (ROS 2)" if runtime == "rclpy"
            else "the embedded rmw_zenoh-compatible runtime (eclipse-zenoh)")
    sys.stderr.write(f"[node_runtime] using {what}: {_reason}\n")
    sys.stderr.flush()
