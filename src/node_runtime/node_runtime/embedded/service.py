"""Service servers (``rclpy.service.Service``) as rmw_zenoh maps them.

A complete Zenoh queryable on the service's key expression. Queries wait, undecoded, until
the executor runs the callback; the reply goes to the service's key expression with the
request's sequence number and client GID and a fresh timestamp. It is sent by the
Context's reply thread (:mod:`.send_queue`: a reply waits while the client takes no data),
in the order the callbacks ran. Malformed or oversized requests are counted (``stats``)
and dropped.
"""

from __future__ import annotations

import collections
import functools
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from . import attachment as att
from .endpoint import Endpoint, callback_handler
from .liveliness import EntityKind
from .messages import ServiceType
from .qos import QoSProfile
from .serialization import deserialize, prepare, serialize

if TYPE_CHECKING:
    from .node import Node

__all__ = ["Service", "service_type_name"]


def _reply(query: Any, keyexpr: str, payload: bytes, attachment: bytes) -> None:
    """Send one reply and finish the query (the reply thread runs this)."""
    try:
        query.reply(keyexpr, payload, attachment=attachment)
    finally:
        query.drop()


def service_type_name(srv_type: Any) -> str:
    """``pkg/srv/Name`` of a service class; TypeError for anything else."""
    name = getattr(srv_type, "__msgtype__", None)
    if not isinstance(name, str) or "/srv/" not in name:
        raise TypeError(f"{srv_type!r} is not a service type (get_service('pkg/srv/Name'))")
    return name


class Service(Endpoint):
    """``rclpy.service.Service``: a complete Zenoh queryable."""

    kind = EntityKind.SERVICE

    def __init__(self, node: Node, srv_type: type[ServiceType], name: str,
                 callback: Callable[[Any, Any], Any], qos: QoSProfile) -> None:
        self.srv_type = srv_type
        self.callback = callback
        super().__init__(node, service_type_name(srv_type), name, qos)
        prepare(srv_type.Request)
        prepare(srv_type.Response)
        self._inbox: collections.deque[tuple[Any, bytes, bytes | None]] = collections.deque()
        self._qable = self._context.session.declare_queryable(
            self._keyexpr, callback_handler(self._on_query), complete=True)
        self._declare_token()

    @property
    def service_name(self) -> str:
        return self._name

    def _on_query(self, query: Any) -> None:  # Zenoh thread
        if self._destroyed:
            return
        payload = query.payload
        if not self._receive(payload):
            query.drop()
            return
        attachment = query.attachment
        self._inbox.append((query, payload.to_bytes(),
                            None if attachment is None else attachment.to_bytes()))
        self._node.wake(self)

    def queued(self) -> int:
        return len(self._inbox)

    def execute_one(self) -> bool:  # executor thread
        try:
            query, payload, attachment = self._inbox.popleft()
        except IndexError:
            return False
        try:
            try:
                request = deserialize(self.srv_type.Request, payload)
                info = att.decode(attachment) if attachment is not None else None
                if info is None:
                    raise ValueError("request without attachment")
            except Exception as exc:
                self.stats.dropped_malformed += 1
                self._node.get_logger().warning(
                    f"dropped a malformed request on service {self._name}: {exc}",
                    throttle_duration_sec=5.0)
                return False
            self.stats.delivered += 1
            ok, response = self._node.run_callback(
                self.callback, (request, self.srv_type.Response()),
                what=f"service callback of {self._name}")
            if not ok:
                self.stats.callback_errors += 1
                return True
            if not isinstance(response, self.srv_type.Response):
                self.stats.callback_errors += 1
                self._node.get_logger().error(
                    f"service callback of {self._name} returned {type(response).__name__}, "
                    f"not {self._type_name} Response; no reply sent")
                return True
            reply = serialize(response)
            reply_attachment = att.encode(info.sequence_number, time.time_ns(),
                                          info.source_gid)
            if self._context.replies.submit(functools.partial(
                    _reply, query, self._keyexpr, reply, reply_attachment)):
                query = None  # the reply thread drops it
            return True
        finally:
            if query is not None:
                query.drop()

    def destroy(self) -> None:
        """Undeclare the queryable and token; queries still queued are dropped unanswered."""
        if not self._destroyed:
            super().destroy()
            while self._inbox:
                self._inbox.popleft()[0].drop()

    def _zenoh_entity(self) -> Any:
        return self._qable
