"""Subscriptions (``rclpy.subscription.Subscription``) as rmw_zenoh maps them.

A Zenoh subscriber on the topic's key expression (for TRANSIENT_LOCAL an
AdvancedSubscriber with history, late-publisher detection and, when RELIABLE, heartbeat
recovery, as rmw_zenoh Jazzy >= 0.2.2 does). Samples are decoded on arrival, on Zenoh's
thread, and wait in a KEEP_LAST(depth) queue until the executor runs the callback, like
rmw's queue; malformed, oversized and overflowing samples are counted (``stats``).
Publishers of the same Context deliver into that queue directly (:mod:`.intra_process`);
their samples arriving through Zenoh as well are recognised by the GID and dropped.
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

#: Where the publisher's GID starts in the attachment (after sequence number, timestamp
#: and the GID's length byte).
_GID_START = att.ATTACHMENT_SIZE - att.GID_SIZE


class Subscription(Endpoint):
    """``rclpy.subscription.Subscription``: samples wait in a KEEP_LAST queue."""

    kind = EntityKind.SUBSCRIPTION

    def __init__(self, node: Node, msg_type: type[Message], topic: str,
                 callback: Callable[[Any], Any], qos: QoSProfile, *,
                 raw: bool = False, immediate: bool = False) -> None:
        from zenoh import ext

        self.msg_type = msg_type
        self.callback = callback
        self.raw = raw
        #: Run the callback where the sample arrives (a Zenoh thread, or the publishing
        #: thread in this Context), not on the executor: the node's time source only, whose
        #: callback sets the clock and keeps nothing (rclcpp's TimeSource likewise takes
        #: ``/clock`` on a thread of its own by default).
        self.immediate = immediate
        super().__init__(node, msg_type.__msgtype__, topic, qos)
        self._what = f"subscription callback on {self._name}"
        prepare(msg_type)
        q = self.qos_profile
        self._inbox: collections.deque[tuple[Any, bytes | None]] = collections.deque(
            maxlen=None if q.history == HistoryPolicy.KEEP_ALL else q.depth)
        self._last_attachment: bytes | None = None
        self._local_gids = self._context.intra_process.local_gids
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
        self._context.intra_process.add_subscription(
            self, replay=q.durability == DurabilityPolicy.TRANSIENT_LOCAL)
        self._declare_token()

    @property
    def topic_name(self) -> str:
        return self._name

    @property
    def last_attachment(self) -> att.Attachment | None:
        """The attachment of the message last handed to the callback (None if it had
        none, or not rmw_zenoh's layout)."""
        data = self._last_attachment
        if data is None:
            return None
        try:
            return att.decode(data)
        except ValueError:
            return None

    def _on_sample(self, sample: Any) -> None:  # Zenoh thread
        attachment = sample.attachment
        attachment_bytes = None if attachment is None else attachment.to_bytes()
        if attachment_bytes is not None and \
                attachment_bytes[_GID_START:] in self._local_gids:
            return  # from a publisher of this Context: delivered to us directly
        payload = sample.payload
        if not self._receive(payload):
            return
        # Wake the spinning thread now: its OS wake-up overlaps the decoding below (it
        # cannot run Python before this callback returns anyway, the GIL is ours).
        if not self.immediate:
            self._node.wake()
        self._decode_and_queue(payload.to_bytes(), attachment_bytes)

    def deliver_payload(self, payload: bytes, attachment: bytes) -> None:
        """A local publisher's CDR bytes (intra-process): decoded (unless ``raw``) and
        queued as a sample from Zenoh would be."""
        if self._receive(payload):
            self._decode_and_queue(payload, attachment)

    def deliver_message(self, msg: Message, attachment: bytes) -> None:
        """A local publisher's message, already a copy of our own (intra-process)."""
        if not self._destroyed:
            self.stats.received += 1
            self._queue(msg, attachment)

    def _run_now(self, msg: Any, attachment: bytes | None) -> None:
        """The callback on one sample, on this thread: the executor's for a queued sample,
        the one the sample came on for an ``immediate`` subscription."""
        if attachment is not None:
            self._last_attachment = attachment
        self.stats.delivered += 1
        ok, _ = self._node.run_callback(self.callback, (msg,), what=self._what)
        if not ok:
            self.stats.callback_errors += 1

    def _decode_and_queue(self, data: bytes, attachment: bytes | None) -> None:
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
        self._queue(msg, attachment)

    def _queue(self, msg: Any, attachment: bytes | None) -> None:
        if self.immediate:
            self._run_now(msg, attachment)
            return
        inbox = self._inbox
        if inbox.maxlen is not None and len(inbox) >= inbox.maxlen:
            self.stats.dropped_overflow += 1
        inbox.append((msg, attachment))
        self._node.wake(self)

    def queued(self) -> int:
        return len(self._inbox)

    def execute_one(self) -> bool:  # executor thread
        try:
            msg, attachment = self._inbox.popleft()
        except IndexError:
            return False
        self._run_now(msg, attachment)
        return True

    def get_publisher_count(self) -> int:
        return self._count_matching(EntityKind.PUBLISHER)

    def destroy(self) -> None:
        if not self._destroyed:
            self._context.intra_process.remove_subscription(self)
        super().destroy()

    def _zenoh_entity(self) -> Any:
        return self._sub
