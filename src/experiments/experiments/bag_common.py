"""What writing and reading a bag share: the error type, the type store, constants."""

from __future__ import annotations

from typing import Any, Final

__all__ = ["BAG_VERSION", "BagError", "typestore"]

#: rosbag2 metadata version written (Jazzy's).
BAG_VERSION: Final = 9


class BagError(ValueError):
    """A bag that cannot be written or read as a run (the message says which and why)."""


def typestore() -> Any:
    """The ROS 2 Jazzy type store the node runtime uses too (``node_runtime.typestore``:
    rosbags' with ``char`` read as ``uint8``), so a bag's type hashes are the wire's."""
    from node_runtime.typestore import typestore as shared

    return shared()

