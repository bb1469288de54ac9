"""What writing and reading a bag share: the error type, the type store, how a topic is
added to a bag, constants."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Final

__all__ = ["BAG_VERSION", "REINDEX_COMMAND", "BagError", "add_topic", "typestore"]

#: rosbag2 metadata version written (Jazzy's).
BAG_VERSION: Final = 9

#: The command that makes a bag whose writer died whole again (``{bag}``: the bag).
REINDEX_COMMAND: Final = "heli-experiments bag reindex {bag}"


class BagError(ValueError):
    """A bag that cannot be written or read as a run (the message says which and why)."""


def typestore() -> Any:
    """The ROS 2 Jazzy type store the node runtime uses too (``node_runtime.typestore``:
    rosbags' with ``char`` read as ``uint8``), so a bag's type hashes are the wire's."""
    from node_runtime.typestore import typestore as shared

    return shared()



def add_topic(writer: Any, topic: str, msgtype: str, *, msgdef: str | None = None,
              rihs01: str | None = None, offered_qos_profiles: Sequence[Any] = ()) -> Any:
    """Add ``topic`` of ``msgtype`` to an open ``rosbags`` rosbag2 ``Writer``; its
    connection.

    The message definition and type hash come from :func:`typestore` unless both are
    given (a bag being rebuilt keeps those it recorded, and its offered QoS profiles).
    The graph's bags record no offered QoS profiles: every data topic of the graph uses
    the default (reliable, volatile, keep last 10: ``heli_contract.topics.CONTROL_QOS``),
    which is what a player falls back to; a reliable ``/clock`` also serves rclpy's
    best-effort clock subscription (``CLOCK_QOS``).

    Raises:
        BagError: ``msgtype`` is not in the type store (and no definition was given).
    """
    if msgdef is not None and rihs01 is not None:
        return writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=rihs01,
                                     offered_qos_profiles=offered_qos_profiles)
    store = typestore()
    if msgtype not in store.types:
        raise BagError(f"{topic}: type {msgtype} is not in the ROS 2 Jazzy type store, so"
                       " its definition cannot be recorded")
    return writer.add_connection(topic, msgtype, typestore=store,
                                 offered_qos_profiles=offered_qos_profiles)
