"""What writing and reading a bag share: the error type, the type store, constants."""

from __future__ import annotations

from typing import Any, Final

__all__ = ["BAG_VERSION", "BagError", "typestore"]

#: rosbag2 metadata version written (Jazzy's).
BAG_VERSION: Final = 9


class BagError(ValueError):
    """A bag that cannot be written or read as a run (the message says which and why)."""


_TYPESTORE: Any = None


def typestore() -> Any:
    """The ROS 2 Jazzy type store of ``rosbags`` (created once)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore

        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE

