"""Subscriptions (``rclpy.subscription.Subscription``) as rmw_zenoh maps them.

A Zenoh subscriber on the topic's key expression (for TRANSIENT_LOCAL an
AdvancedSubscriber with history, late-publisher detection and, when RELIABLE, heartbeat
recovery, as rmw_zenoh Jazzy >= 0.2.2 does). Samples are decoded on arrival, on Zenoh's
thread, and wait in a KEEP_LAST(depth) queue until the executor runs the callback, like
rmw's queue; malformed, oversized and overflowing samples are counted (``stats``).
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from . import attachment as att
from .endpoint import Endpoint, callback_handler
from .liveliness import EntityKind
from .messages import Message
from .qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from .serialization import deserialize, prepare

if TYPE_CHECKING:
    from .node import Node

__all__ = ["Subscription"]


class Subscription(Endpoint):
    """``rclpy.subscription.Subscription``: samples wait in a KEEP_LAST queue."""

    kind = EntityKind.SUBSCRIPTION

    def __init__(self, node: Node, msg_type: type[Message], topic: str,
                 callback: Callable[[Any], Any], qos: QoSProfile, *,
                 raw: bool = False) -> None:
        from zenoh import ext

        self.msg_type = msg_type
        self.callback = callback
        self.raw = raw
        super().__init__(node, msg_type.__msgtype__, topic, qos)
        prepare(msg_type)
        q = self.qos_profile
        self._inbox: collections.deque[tuple[Any, bytes | None]] = collections.deque(
            maxlen=None if q.history == HistoryPolicy.KEEP_ALL else q.depth)
        session = self._context.session
        handler = callback_handler(self._on_sample)
        if q.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            self._sub = ext.declare_advanced_subscriber(
                session, self._keyexpr, handler,
                history=ext.HistoryConfig(detect_late_publishers=True, max_samples=q.depth),
                recovery=(ext.RecoveryConfig(periodic_queries=None, heartbeat=True)
                          if q.reliability == ReliabilityPolicy.RELIABLE else None),
                subscriber_detection=True)
        else:
            self._sub = session.declare_subscriber(self._keyexpr, handler)
        self._declare_token()
        self.last_attachment: att.Attachment | None = None

    @property
    def topic_name(self) -> str:
        return self._name

    def _on_sample(self, sample: Any) -> None:  # Zenoh thread
        payload = sample.payload
        if not self._receive(payload):
            return
        # Wake the spinning thread now: its OS wake-up overlaps the decoding below (it
        # cannot run Python before this callback returns anyway, the GIL is ours).
        self._node.wake()
        data = payload.to_bytes()
        if self.raw:
            msg: Any = data
        else:
            try:
                msg = deserialize(self.msg_type, data)
            except Exception as exc:
                self.stats.dropped_malformed += 1
                self._node.get_logger().warning(
                    f"dropped a malformed {self._type_name} sample on {self._name} "
                    f"({len(data)} bytes): {exc}", throttle_duration_sec=5.0)
                return
        attachment = sample.attachment
        inbox = self._inbox
        if inbox.maxlen is not None and len(inbox) >= inbox.maxlen:
            self.stats.dropped_overflow += 1
        inbox.append((msg, None if attachment is None else attachment.to_bytes()))
        self._node.wake(self)

    def queued(self) -> int:
        return len(self._inbox)

    def execute_one(self) -> bool:  # executor thread
        try:
            msg, attachment = self._inbox.popleft()
        except IndexError:
            return False
        if attachment is not None:
            try:
                self.last_attachment = att.decode(attachment)
            except ValueError:
                self.last_attachment = None
        self.stats.delivered += 1
        ok, _ = self._node.run_callback(self.callback, (msg,),
                                        what=f"subscription callback on {self._name}")
        if not ok:
            self.stats.callback_errors += 1
        return True

    def get_publisher_count(self) -> int:
        return self._count_matching(EntityKind.PUBLISHER)

    def _zenoh_entity(self) -> Any:
        return self._sub
