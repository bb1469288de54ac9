"""Publishers (``rclpy.publisher.Publisher``) as rmw_zenoh maps them.

A Zenoh publisher on the topic's key expression; every sample carries the 33-byte
attachment (sequence number from 1, ``time.time_ns()``, the publisher's GID).
TRANSIENT_LOCAL uses zenoh-ext's AdvancedPublisher with a cache of ``depth`` samples and
publisher detection (plus sporadic heartbeat miss detection when RELIABLE), as rmw_zenoh
Jazzy >= 0.2.2 does. Congestion control DROP, BLOCK for RELIABLE + KEEP_ALL.

Subscriptions of the same Context get each publication directly (a copy of the message,
no CDR, no Zenoh) and the Zenoh put is skipped when no one else can receive it: the rules
are in :mod:`.intra_process`.
"""

from __future__ import annotations

import collections
import itertools
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

from . import attachment as att
from .endpoint import Endpoint
from .liveliness import EntityKind
from .message_copy import copy_message
from .messages import Message
from .qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from .serialization import prepare, serialize

if TYPE_CHECKING:
    from .node import Node

__all__ = ["Publisher"]


def _cdr(message: Message | None, payload: bytes | None) -> bytes:
    """The payload: given, or serialised from the message (one of them is given)."""
    return payload if payload is not None else serialize(cast(Message, message))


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
        #: TRANSIENT_LOCAL: the last ``depth`` (payload, attachment) for local late joiners
        self._history: collections.deque[tuple[bytes, bytes]] | None = None
        if q.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            # the size of the Zenoh cache below (zenoh-ext's default: 1)
            self._history = collections.deque(maxlen=1 if q.depth is None else q.depth)
            self._pub: Any = ext.declare_advanced_publisher(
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
        self._intra = self._context.intra_process
        self._route = self._intra.add_publisher(self)
        self._remote_generation = -1  # graph cache generation of _remote_known
        self._remote_known = False
        self._declare_token()

    @property
    def topic_name(self) -> str:
        return self._name

    @property
    def topic(self) -> str:
        return self._name

    def publish(self, msg: Message | bytes | bytearray | memoryview) -> None:
        """Send ``msg`` (or ``bytes`` already in CDR, as rclpy allows): to this Context's
        subscriptions directly, and serialised on Zenoh when anyone else may listen."""
        if self._destroyed:
            raise RuntimeError(f"publisher on {self._name} has been destroyed")
        message: Message | None
        payload: bytes | None
        if isinstance(msg, self.msg_type):
            message, payload = msg, None
        elif isinstance(msg, (bytes, bytearray, memoryview)):
            message, payload = None, bytes(msg)
        else:
            raise TypeError(f"Expected {self.msg_type.__msgtype__}, got "
                            f"{type(msg).__name__} on {self._name}")
        attachment = att.encode(next(self._seq), time.time_ns(), self.gid)
        history = self._history
        if history is not None:
            payload = _cdr(message, payload)
            with self._intra.lock:  # a subscription joining sees it cached or live, once
                self._deliver_local(self._route.subscriptions, message, payload, attachment)
                history.append((payload, attachment))
            self._pub.put(payload, attachment=attachment)
            return
        local = self._route.subscriptions
        if local:
            payload = self._deliver_local(local, message, payload, attachment)
        # the graph cache first: with local subscriptions and no remote one known, Zenoh's
        # matching status (a call into Zenoh) is not needed
        if (not local or self._remote_subscriber()) and self._pub.matching_status.matching:
            self._pub.put(_cdr(message, payload), attachment=attachment)

    @staticmethod
    def _deliver_local(subscriptions: Sequence[Any], message: Message | None,
                       payload: bytes | None, attachment: bytes) -> bytes | None:
        """Hand every local subscription its own copy (or the CDR bytes); returns the
        payload, serialised here if a raw subscription needed it."""
        for sub in subscriptions:
            if message is not None and not sub.raw:
                # an immediate subscription (the time source) reads it before we return
                sub.deliver_message(message if sub.immediate else copy_message(message),
                                    attachment)
            else:
                payload = _cdr(message, payload)
                sub.deliver_payload(payload, attachment)
        return payload

    def _remote_subscriber(self) -> bool:
        """Whether the graph cache holds a subscription token of this topic and type from
        another session (recomputed only when the graph changed)."""
        graph = self._context.graph
        generation = graph.generation
        if generation != self._remote_generation:
            zid, name, type_hash = self._context.zid, self._name, self._type_hash
            self._remote_known = any(t.zid != zid and t.topic == name
                                     and t.type_hash == type_hash
                                     for t in graph.tokens(EntityKind.SUBSCRIPTION))
            self._remote_generation = generation
        return self._remote_known

    def local_history(self) -> list[tuple[bytes, bytes]]:
        """TRANSIENT_LOCAL: the cached (payload, attachment) pairs, oldest first (empty for
        a volatile publisher)."""
        return list(self._history) if self._history is not None else []

    def get_subscription_count(self) -> int:
        return self._count_matching(EntityKind.SUBSCRIPTION)

    def destroy(self) -> None:
        if not self._destroyed:
            self._intra.remove_publisher(self)
        super().destroy()

    def _zenoh_entity(self) -> Any:
        return self._pub
