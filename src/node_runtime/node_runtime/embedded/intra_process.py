"""Intra-process delivery: a publication reaches the subscriptions of its own Context
directly, without CDR and without Zenoh.

**The rule.** A publisher and a subscription are *local* to each other when they belong
to the same :class:`~.context.Context` (one Zenoh session) and have the same data key
expression -- domain, topic name, DDS type name and type hash, exactly what Zenoh matches
them by. Everything else is *remote*, another Context of the same process included (its
own session sees the wire traffic, as another process would).

**Local path.** ``publish()`` hands each local subscription its own deep copy of the
message (:func:`.message_copy.copy_message`; rclpy decodes a fresh message for every
subscriber, so later changes to the publisher's object never show), or the CDR bytes for
a ``raw`` subscription, with the attachment the wire would carry (sequence number,
timestamp, GID). The subscription's KEEP_LAST/KEEP_ALL queue applies as for a sample from
Zenoh. A TRANSIENT_LOCAL publisher keeps its last ``depth`` payloads, which a
TRANSIENT_LOCAL subscription created later in the Context receives first (decoded then:
the cache holds bytes, so it shares nothing).

**Remote path, unchanged.** Remote subscribers get the same Zenoh samples as before: key
expression, attachment, CDR bytes. A sample of a local publisher that comes back through
Zenoh anyway (another subscriber made the publisher put it; a TRANSIENT_LOCAL history
query) is recognised by the publisher's GID in its attachment and dropped, so each
subscription sees each publisher on one path only and in publication order. The put is
skipped when nobody outside the local path can receive it: when Zenoh matches no
subscriber at all, or when the only matching subscribers are this Context's own (no
subscription token of the topic and type from another session in the graph cache). A
remote subscriber gets every publication from the moment its token is in the graph cache.
TRANSIENT_LOCAL publishers always put (their Zenoh cache serves remote late joiners).

Services and clients are not shortcut: a query between entities of one session is
already delivered by Zenoh without the network.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .publisher import Publisher
    from .subscription import Subscription

__all__ = ["IntraProcess", "Route"]


class Route:
    """The local publishers and subscriptions of one data key expression. Both are tuples,
    replaced (never changed in place) under :attr:`IntraProcess.lock`, so a publisher
    reads them without a lock."""

    __slots__ = ("keyexpr", "publishers", "subscriptions")

    def __init__(self, keyexpr: str) -> None:
        self.keyexpr = keyexpr
        self.publishers: tuple[Publisher, ...] = ()
        self.subscriptions: tuple[Subscription, ...] = ()


class IntraProcess:
    """The routes of one Context and the GIDs of its publishers."""

    def __init__(self) -> None:
        #: Held while a TRANSIENT_LOCAL publisher delivers and caches, and while a
        #: subscription joins (and replays the caches), so neither misses nor repeats one.
        self.lock = threading.RLock()
        self._routes: dict[str, Route] = {}
        #: GIDs of this Context's publishers (kept after they are destroyed: a sample
        #: still in flight on Zenoh must not come back as a second delivery).
        self.local_gids: set[bytes] = set()

    def route(self, keyexpr: str) -> Route:
        with self.lock:
            route = self._routes.get(keyexpr)
            if route is None:
                route = self._routes[keyexpr] = Route(keyexpr)
            return route

    def add_publisher(self, publisher: Publisher) -> Route:
        with self.lock:
            self.local_gids.add(publisher.gid)
            route = self.route(publisher.keyexpr)
            route.publishers = (*route.publishers, publisher)
            return route

    def remove_publisher(self, publisher: Publisher) -> None:
        with self.lock:
            route = self._routes.get(publisher.keyexpr)
            if route is not None:
                route.publishers = tuple(p for p in route.publishers if p is not publisher)
                self._forget_if_empty(route)

    def add_subscription(self, subscription: Subscription, *, replay: bool) -> None:
        """Route local publications to ``subscription``; with ``replay``, first hand it
        the cached publications of the route's TRANSIENT_LOCAL publishers, oldest first."""
        with self.lock:
            route = self.route(subscription.keyexpr)
            if replay:
                for publisher in route.publishers:
                    for payload, attachment in publisher.local_history():
                        subscription.deliver_payload(payload, attachment)
            route.subscriptions = (*route.subscriptions, subscription)

    def remove_subscription(self, subscription: Subscription) -> None:
        with self.lock:
            route = self._routes.get(subscription.keyexpr)
            if route is not None:
                route.subscriptions = tuple(s for s in route.subscriptions
                                            if s is not subscription)
                self._forget_if_empty(route)

    def _forget_if_empty(self, route: Route) -> None:
        if not route.publishers and not route.subscriptions:
            self._routes.pop(route.keyexpr, None)
