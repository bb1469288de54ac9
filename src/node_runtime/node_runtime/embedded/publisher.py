"""Publishers (``rclpy.publisher.Publisher``) as rmw_zenoh maps them.

A Zenoh publisher on the topic's key expression; every sample carries the 33-byte
attachment (sequence number from 1, ``time.time_ns()``, the publisher's GID).
TRANSIENT_LOCAL uses zenoh-ext's AdvancedPublisher with a cache of ``depth`` samples and
publisher detection (plus sporadic heartbeat miss detection when RELIABLE), as rmw_zenoh
Jazzy >= 0.2.2 does. Congestion control DROP, BLOCK for RELIABLE + KEEP_ALL.
"""

from __future__ import annotations

import itertools
import time
from typing import TYPE_CHECKING, Any

from . import attachment as att
from .endpoint import Endpoint
from .liveliness import EntityKind
from .messages import Message
from .qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from .serialization import prepare, serialize

if TYPE_CHECKING:
    from .node import Node

__all__ = ["Publisher"]


class Publisher(Endpoint):
    """``rclpy.publisher.Publisher``."""

    kind = EntityKind.PUBLISHER

    def __init__(self, node: Node, msg_type: type[Message], topic: str,
                 qos: QoSProfile) -> None:
        import zenoh
        from zenoh import ext

        self.msg_type = msg_type
        super().__init__(node, msg_type.__msgtype__, topic, qos)
        prepare(msg_type)
        q = self.qos_profile
        reliable = q.reliability == ReliabilityPolicy.RELIABLE
        congestion = (zenoh.CongestionControl.BLOCK
                      if reliable and q.history == HistoryPolicy.KEEP_ALL
                      else zenoh.CongestionControl.DROP)
        reliability = zenoh.Reliability.RELIABLE if reliable else \
            zenoh.Reliability.BEST_EFFORT
        session = self._context.session
        if q.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            self._pub = ext.declare_advanced_publisher(
                session, self._keyexpr, congestion_control=congestion,
                reliability=reliability, cache=ext.CacheConfig(max_samples=q.depth),
                publisher_detection=True,
                sample_miss_detection=(ext.MissDetectionConfig(heartbeat=None,
                                                               sporadic_heartbeat=0.5)
                                       if reliable else None))
        else:
            self._pub = session.declare_publisher(
                self._keyexpr, congestion_control=congestion, reliability=reliability)
        self._seq = itertools.count(1)  # next() is atomic under the GIL
        self._declare_token()

    @property
    def topic_name(self) -> str:
        return self._name

    @property
    def topic(self) -> str:
        return self._name

    def publish(self, msg: Message | bytes | bytearray | memoryview) -> None:
        """Serialise and send ``msg`` (or send ``bytes`` already in CDR, as rclpy allows)."""
        if self._destroyed:
            raise RuntimeError(f"publisher on {self._name} has been destroyed")
        if isinstance(msg, (bytes, bytearray, memoryview)):
            payload = bytes(msg)
        elif isinstance(msg, self.msg_type):
            payload = serialize(msg)
        else:
            raise TypeError(f"Expected {self.msg_type.__msgtype__}, got "
                            f"{type(msg).__name__} on {self._name}")
        self._pub.put(payload, attachment=att.encode(next(self._seq), time.time_ns(),
                                                     self.gid))

    def get_subscription_count(self) -> int:
        return self._count_matching(EntityKind.SUBSCRIPTION)

    def _zenoh_entity(self) -> Any:
        return self._pub
