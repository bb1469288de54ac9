"""What publishers, subscriptions, services and clients share, as rmw_zenoh maps them.

Every endpoint has a data key expression (:mod:`.keyexpr`), a liveliness token announcing
it (its node's token plus the entity id, kind, name, type, hash and QoS:
:mod:`.liveliness`), a GID derived from that token, and counters (:class:`EndpointStats`).
Payloads larger than :data:`MAX_PAYLOAD_BYTES` are counted and dropped, never raised.

From its node an endpoint uses the node's public API plus a small protocol the node
provides for its entities: ``liveliness_token``, ``wake(entity)`` (queue the entity's turn
on the node's executor), ``has_executor()``, ``run_callback(...)`` (run a user callback,
logging and counting what it raises) and ``forget_entity(entity)`` (a destroyed entity
leaves the node's lists).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

from ..typestore import type_hash
from .keyexpr import dds_type_name, topic_keyexpr
from .liveliness import EntityKind, entity_gid
from .qos import QoSProfile, adapt

if TYPE_CHECKING:
    from .context import Context
    from .node import Node

__all__ = ["MAX_PAYLOAD_BYTES", "Endpoint", "EndpointStats", "callback_handler"]

#: Payloads larger than this are dropped (and counted); Zenoh itself accepts more.
MAX_PAYLOAD_BYTES = 64 * 1024 * 1024


class EndpointStats:
    """Counters of one endpoint (all ints; read them, never reset them from outside)."""

    __slots__ = ("callback_errors", "delivered", "dropped_malformed", "dropped_overflow",
                 "dropped_oversized", "received")

    def __init__(self) -> None:
        self.received = 0
        self.delivered = 0
        self.dropped_malformed = 0
        self.dropped_oversized = 0
        self.dropped_overflow = 0
        self.callback_errors = 0

    def as_dict(self) -> dict[str, int]:
        return {k: getattr(self, k) for k in self.__slots__}

    def __repr__(self) -> str:
        return f"EndpointStats({self.as_dict()})"


def callback_handler(fn: Callable[[Any], None]) -> Any:
    """A Zenoh callback run by zenoh-python's dispatch thread (``indirect``), so Zenoh's
    network threads never wait for the GIL while a long user callback runs."""
    import zenoh

    return zenoh.handlers.Callback(fn, indirect=True)


class Endpoint:
    """Base of the four endpoint kinds: identity on the graph, counters, teardown."""

    kind: ClassVar[EntityKind]

    def __init__(self, node: Node, type_name: str, name: str, qos: QoSProfile) -> None:
        self._node = node
        self._context: Context = node.context
        self.qos_profile = adapt(qos)
        self._name = name
        self._type_name = type_name
        self._type_hash = type_hash(type_name)
        dds_name = dds_type_name(type_name)
        self._keyexpr = topic_keyexpr(self._context.domain_id, name, dds_name,
                                      self._type_hash)
        self.entity_id = self._context.next_entity_id()
        self._token_info = node.liveliness_token.for_entity(
            entity_id=self.entity_id, kind=self.kind, topic=name, type_name=dds_name,
            type_hash=self._type_hash, qos=self.qos_profile)
        self.gid = entity_gid(self._token_info.keyexpr)
        self.stats = EndpointStats()
        self._token: Any = None
        self._destroyed = False
        #: (graph generation, kind, count) of the last :meth:`_count_matching`
        self._matching_count: tuple[int, EntityKind, int] | None = None

    @property
    def node(self) -> Node:
        """The node this endpoint belongs to."""
        return self._node

    @property
    def keyexpr(self) -> str:
        return self._keyexpr

    @property
    def liveliness_keyexpr(self) -> str:
        return self._token_info.keyexpr

    @property
    def destroyed(self) -> bool:
        """True once :meth:`destroy` ran (the endpoint is off the graph)."""
        return self._destroyed

    def destroy(self) -> None:
        """Undeclare the endpoint and its token; it leaves its node's lists."""
        if not self._destroyed:
            self._destroyed = True
            self._undeclare(self._zenoh_entity())
            self._node.forget_entity(self)

    def _zenoh_entity(self) -> Any:
        """The Zenoh publisher, subscriber, queryable or querier behind the endpoint."""
        raise NotImplementedError

    def _receive(self, payload: Any) -> bool:
        """Count an arriving sample, query or reply payload; False (dropped, and counted
        as malformed or oversized) when the endpoint is destroyed, it has no payload or a
        payload above :data:`MAX_PAYLOAD_BYTES`."""
        if self._destroyed:
            return False
        self.stats.received += 1
        if payload is None:
            self.stats.dropped_malformed += 1
            return False
        if len(payload) > MAX_PAYLOAD_BYTES:
            self.stats.dropped_oversized += 1
            return False
        return True

    def _declare_token(self) -> None:
        self._token = self._context.session.liveliness().declare_token(
            self._token_info.keyexpr)

    def _undeclare(self, *objs: Any) -> None:
        for obj in (self._token, *objs):
            if obj is None:
                continue
            try:
                obj.undeclare()
            except Exception:
                pass  # the session may be closing already
        self._token = None

    def _count_matching(self, kind: EntityKind) -> int:
        """The graph's ``kind`` endpoints of this topic and type (this process's too),
        counted again only when the graph has changed: cheap enough to ask per sample."""
        graph = self._context.graph
        generation = graph.generation  # read first: a change while counting recounts
        cached = self._matching_count
        if cached is not None and cached[0] == generation and cached[1] is kind:
            return cached[2]
        count = sum(1 for t in graph.tokens(kind)
                    if t.topic == self._name and t.type_hash == self._type_hash)
        self._matching_count = (generation, kind, count)
        return count
