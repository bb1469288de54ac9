"""Service classes by their short names (``from node_runtime.srv import SetParameters``);
the generated rcl_interfaces classes under ROS 2, the embedded ones otherwise."""

from __future__ import annotations

from typing import Any

from . import get_service

TYPES = {
    "GetParameters": "rcl_interfaces/srv/GetParameters",
    "SetParameters": "rcl_interfaces/srv/SetParameters",
    "SetParametersAtomically": "rcl_interfaces/srv/SetParametersAtomically",
    "ListParameters": "rcl_interfaces/srv/ListParameters",
    "DescribeParameters": "rcl_interfaces/srv/DescribeParameters",
    "GetParameterTypes": "rcl_interfaces/srv/GetParameterTypes",
}

__all__ = sorted(TYPES)  # resolved lazily by __getattr__


def __getattr__(name: str) -> Any:
    if name in TYPES:
        cls = get_service(TYPES[name])
        globals()[name] = cls
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
