"""Service clients (``rclpy.client.Client``) as rmw_zenoh maps them.

Requests are Zenoh queries through a querier (target ALL_COMPLETE, no consolidation)
carrying the attachment (sequence number, timestamp, client GID); a reply is matched to
its request by the sequence number. With an executor, the response completes its future
on the spinning thread (queued like a sample); without one, on Zenoh's thread.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import TYPE_CHECKING, Any

from . import attachment as att
from .endpoint import Endpoint
from .liveliness import EntityKind
from .messages import Message, ServiceType
from .qos import QoSProfile
from .serialization import deserialize, prepare, serialize
from .service import service_type_name
from .task import Future

if TYPE_CHECKING:
    from .node import Node

__all__ = ["Client"]


class Client(Endpoint):
    """``rclpy.client.Client``: requests are Zenoh queries through a querier."""

    kind = EntityKind.CLIENT

    def __init__(self, node: Node, srv_type: type[ServiceType], name: str, qos: QoSProfile,
                 *, timeout_sec: float | None = None) -> None:
        import zenoh

        self.srv_type = srv_type
        super().__init__(node, service_type_name(srv_type), name, qos)
        prepare(srv_type.Request)
        prepare(srv_type.Response)
        kwargs: dict[str, Any] = {"target": zenoh.QueryTarget.ALL_COMPLETE,
                                  "consolidation": zenoh.ConsolidationMode.NONE}
        if timeout_sec is not None:
            kwargs["timeout"] = timeout_sec
        self._querier = self._context.session.declare_querier(self._keyexpr, **kwargs)
        self._seq = 1
        self._lock = threading.Lock()
        self._pending: dict[int, Future] = {}
        self._inbox: collections.deque[tuple[Future, Any, BaseException | None]] = \
            collections.deque()
        self._declare_token()

    @property
    def service_name(self) -> str:
        return self._name

    def service_is_ready(self) -> bool:
        return self._count_matching(EntityKind.SERVICE) > 0

    def wait_for_service(self, timeout_sec: float | None = None) -> bool:
        name, h = self._name, self._type_hash
        return self._context.graph.wait_for(
            lambda toks: any(t.kind is EntityKind.SERVICE and t.topic == name
                             and t.type_hash == h for t in toks), timeout_sec)

    def call_async(self, request: Message) -> Future:
        if not isinstance(request, self.srv_type.Request):
            raise TypeError(f"Expected {self._type_name} Request, got "
                            f"{type(request).__name__}")
        future = Future()
        with self._lock:
            seq = self._seq
            self._seq += 1
            self._pending[seq] = future
        replied = [False]

        def on_reply(reply: Any) -> None:  # Zenoh thread
            sample = reply.ok
            if sample is None:
                err = reply.err
                text = err.payload.to_string() if err is not None else "error reply"
                self._deliver(seq, None, RuntimeError(f"service {self._name}: {text}"))
                replied[0] = True
                return
            try:
                info = att.decode(sample.attachment.to_bytes()) if sample.attachment \
                    else None
                if info is not None and info.sequence_number != seq:
                    return  # a reply meant for another request
                response = deserialize(self.srv_type.Response, sample.payload.to_bytes())
            except Exception as exc:
                self.stats.dropped_malformed += 1
                self._deliver(seq, None, RuntimeError(
                    f"service {self._name}: malformed reply: {exc}"))
                replied[0] = True
                return
            replied[0] = True
            self._deliver(seq, response, None)

        def on_done() -> None:  # Zenoh thread: all replies in, or timed out
            if not replied[0]:
                self._deliver(seq, None, TimeoutError(
                    f"service {self._name}: no reply (no server, or it timed out)"))

        import zenoh

        # Direct (network-thread) callback: an indirect one would start a thread per call.
        self._querier.get(zenoh.handlers.Callback(on_reply, on_done, indirect=False),
                          payload=serialize(request),
                          attachment=att.encode(seq, time.time_ns(), self.gid))
        return future

    def _deliver(self, seq: int, response: Any, error: BaseException | None) -> None:
        with self._lock:
            future = self._pending.pop(seq, None)
        if future is None:
            return
        self.stats.received += 1
        if self._node.has_executor():
            self._inbox.append((future, response, error))
            self._node.wake(self)
        else:
            self._complete(future, response, error)

    @staticmethod
    def _complete(future: Future, response: Any, error: BaseException | None) -> None:
        if error is not None:
            future.set_exception(error)
        else:
            future.set_result(response)

    def queued(self) -> int:
        return len(self._inbox)

    def execute_one(self) -> bool:
        try:
            future, response, error = self._inbox.popleft()
        except IndexError:
            return False
        self.stats.delivered += 1
        self._node.run_callback(self._complete, (future, response, error),
                                what=f"response of {self._name}")
        return True

    def call(self, request: Message, timeout_sec: float | None = None) -> Any:
        """Blocking call. Works without a spinning executor (unlike rclpy, which needs one
        in another thread); raises TimeoutError when no reply arrives in time."""
        future = self.call_async(request)
        done = threading.Event()
        future.add_done_callback(lambda _future: done.set())
        deadline = None if timeout_sec is None else time.monotonic() + timeout_sec
        while not future.done():
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                raise TimeoutError(f"service {self._name}: no reply in {timeout_sec} s")
            if self._node.has_executor() and self._inbox:
                self.execute_one()
            done.wait(0.05 if remaining is None else min(remaining, 0.05))
        return future.result()

    def _zenoh_entity(self) -> Any:
        return self._querier
