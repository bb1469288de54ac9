"""Publishers, subscriptions, service servers and clients on Zenoh, as rmw_zenoh maps them.

* Publisher: a Zenoh publisher on the topic's key expression; every sample carries the
  33-byte attachment (sequence number from 1, ``time.time_ns()``, the publisher's GID).
  TRANSIENT_LOCAL uses zenoh-ext's AdvancedPublisher with a cache of ``depth`` samples and
  publisher detection (plus sporadic heartbeat miss detection when RELIABLE), as
  rmw_zenoh Jazzy >= 0.2.2 does. Congestion control DROP, BLOCK for RELIABLE+KEEP_ALL.
* Subscription: a Zenoh subscriber (AdvancedSubscriber with history, late-publisher
  detection and, when RELIABLE, heartbeat recovery for TRANSIENT_LOCAL). Samples are
  decoded on arrival and queue in a KEEP_LAST(depth) buffer until the executor runs the
  callback, like rmw's queue.
* Service: a complete queryable; the reply carries the request's sequence number and
  client GID with a fresh timestamp.
* Client: a querier (target ALL_COMPLETE, no consolidation); the request carries
  (sequence number, timestamp, client GID).

Malformed or oversized payloads are counted (``stats``) and dropped, never raised.
"""

from __future__ import annotations

import collections
import itertools
import threading
import time
from typing import Any

from . import attachment as att
from .executor import Future
from .keyexpr import dds_type_name, topic_keyexpr
from .liveliness import EntityKind, Token, entity_gid
from .messages import deserialize, prepare, serialize, type_hash
from .qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, adapt

__all__ = ["Client", "EndpointStats", "Publisher", "Service", "Subscription"]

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


def _callback_handler(fn: Any) -> Any:
    """A Zenoh callback run by zenoh-python's dispatch thread (``indirect``), so Zenoh's
    network threads never wait for the GIL while a long user callback runs."""
    import zenoh

    return zenoh.handlers.Callback(fn, indirect=True)


class _Endpoint:
    kind: EntityKind

    def __init__(self, node: Any, type_name: str, dds_name: str, name: str,
                 qos: QoSProfile) -> None:
        self._node = node
        self._context = node.context
        self.qos_profile = adapt(qos)
        self._name = name
        self._type_name = type_name
        self._type_hash = type_hash(type_name)
        self._keyexpr = topic_keyexpr(self._context.domain_id, name, dds_name,
                                      self._type_hash)
        self.entity_id = self._context.next_entity_id()
        self._token_info = Token.for_endpoint(
            domain_id=self._context.domain_id, zid=self._context.zid,
            node_id=node._node_id, entity_id=self.entity_id, kind=self.kind,
            namespace=node.get_namespace(), node_name=node.get_name(), topic=name,
            type_name=dds_name, type_hash=self._type_hash, qos=self.qos_profile,
            enclave=node._enclave)
        self.gid = entity_gid(self._token_info.keyexpr)
        self.stats = EndpointStats()
        self._token: Any = None
        self._destroyed = False

    @property
    def keyexpr(self) -> str:
        return self._keyexpr

    @property
    def liveliness_keyexpr(self) -> str:
        return self._token_info.keyexpr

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
        return sum(1 for t in self._context.graph.tokens(kind)
                   if t.topic == self._name and t.type_hash == self._type_hash)


class Publisher(_Endpoint):
    """``rclpy.publisher.Publisher``."""

    kind = EntityKind.PUBLISHER

    def __init__(self, node: Any, msg_type: type, topic: str, qos: QoSProfile) -> None:
        import zenoh
        from zenoh import ext

        self.msg_type = msg_type
        super().__init__(node, msg_type.__msgtype__, dds_type_name(msg_type.__msgtype__),
                         topic, qos)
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

    def publish(self, msg: Any) -> None:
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

    def destroy(self) -> None:
        if not self._destroyed:
            self._destroyed = True
            self._undeclare(self._pub)
            self._node._publishers.discard(self)


class Subscription(_Endpoint):
    """``rclpy.subscription.Subscription``: samples wait in a KEEP_LAST queue."""

    kind = EntityKind.SUBSCRIPTION

    def __init__(self, node: Any, msg_type: type, topic: str, callback: Any,
                 qos: QoSProfile, *, raw: bool = False) -> None:
        from zenoh import ext

        self.msg_type = msg_type
        self.callback = callback
        self.raw = raw
        super().__init__(node, msg_type.__msgtype__, dds_type_name(msg_type.__msgtype__),
                         topic, qos)
        prepare(msg_type)
        q = self.qos_profile
        self._inbox: collections.deque[tuple[Any, bytes | None]] = collections.deque(
            maxlen=None if q.history == HistoryPolicy.KEEP_ALL else q.depth)
        session = self._context.session
        handler = _callback_handler(self._on_sample)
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
        if self._destroyed:
            return
        self.stats.received += 1
        payload = sample.payload
        if len(payload) > MAX_PAYLOAD_BYTES:
            self.stats.dropped_oversized += 1
            return
        # Wake the spinning thread now: its OS wake-up overlaps the decoding below (it
        # cannot run Python before this callback returns anyway, the GIL is ours).
        self._node._wake()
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
        self._node._notify(self)

    def _execute_one(self) -> bool:  # executor thread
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
        ok, _ = self._node._run_callback(self.callback, (msg,),
                                         what=f"subscription callback on {self._name}")
        if not ok:
            self.stats.callback_errors += 1
        return True

    def get_publisher_count(self) -> int:
        return self._count_matching(EntityKind.PUBLISHER)

    def destroy(self) -> None:
        if not self._destroyed:
            self._destroyed = True
            self._undeclare(self._sub)
            self._node._subscriptions.discard(self)


def _service_type_name(srv_type: Any) -> str:
    name = getattr(srv_type, "__msgtype__", None)
    if not isinstance(name, str) or "/srv/" not in name:
        raise TypeError(f"{srv_type!r} is not a service type (get_service('pkg/srv/Name'))")
    return name


class Service(_Endpoint):
    """``rclpy.service.Service``: a complete Zenoh queryable."""

    kind = EntityKind.SERVICE

    def __init__(self, node: Any, srv_type: Any, name: str, callback: Any,
                 qos: QoSProfile) -> None:
        self.srv_type = srv_type
        self.callback = callback
        type_name = _service_type_name(srv_type)
        super().__init__(node, type_name, dds_type_name(type_name), name, qos)
        prepare(srv_type.Request)
        prepare(srv_type.Response)
        self._inbox: collections.deque[tuple[Any, bytes, bytes | None]] = collections.deque()
        self._qable = self._context.session.declare_queryable(
            self._keyexpr, _callback_handler(self._on_query), complete=True)
        self._declare_token()

    @property
    def service_name(self) -> str:
        return self._name

    def _on_query(self, query: Any) -> None:  # Zenoh thread
        if self._destroyed:
            return
        self.stats.received += 1
        payload = query.payload
        if payload is None or len(payload) > MAX_PAYLOAD_BYTES:
            self.stats.dropped_oversized += payload is not None
            self.stats.dropped_malformed += payload is None
            query.drop()
            return
        attachment = query.attachment
        self._inbox.append((query, payload.to_bytes(),
                            None if attachment is None else attachment.to_bytes()))
        self._node._notify(self)

    def _execute_one(self) -> bool:  # executor thread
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
            ok, response = self._node._run_callback(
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
            query.reply(self._keyexpr, serialize(response),
                        attachment=att.encode(info.sequence_number, time.time_ns(),
                                              info.source_gid))
            return True
        finally:
            query.drop()

    def destroy(self) -> None:
        if not self._destroyed:
            self._destroyed = True
            self._undeclare(self._qable)
            while self._inbox:
                self._inbox.popleft()[0].drop()
            self._node._services.discard(self)


class Client(_Endpoint):
    """``rclpy.client.Client``: requests are Zenoh queries through a querier."""

    kind = EntityKind.CLIENT

    def __init__(self, node: Any, srv_type: Any, name: str, qos: QoSProfile,
                 *, timeout_sec: float | None = None) -> None:
        import zenoh

        self.srv_type = srv_type
        type_name = _service_type_name(srv_type)
        super().__init__(node, type_name, dds_type_name(type_name), name, qos)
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

    def call_async(self, request: Any) -> Future:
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
        if self._node._has_executor():
            self._inbox.append((future, response, error))
            self._node._notify(self)
        else:
            self._complete(future, response, error)

    @staticmethod
    def _complete(future: Future, response: Any, error: BaseException | None) -> None:
        if error is not None:
            future.set_exception(error)
        else:
            future.set_result(response)

    def _execute_one(self) -> bool:
        try:
            future, response, error = self._inbox.popleft()
        except IndexError:
            return False
        self.stats.delivered += 1
        self._node._run_callback(self._complete, (future, response, error),
                                 what=f"response of {self._name}")
        return True

    def call(self, request: Any, timeout_sec: float | None = None) -> Any:
        """Blocking call. Works without a spinning executor (unlike rclpy, which needs one
        in another thread); raises TimeoutError when no reply arrives in time."""
        future = self.call_async(request)
        deadline = None if timeout_sec is None else time.monotonic() + timeout_sec
        while not future.done():
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                raise TimeoutError(f"service {self._name}: no reply in {timeout_sec} s")
            if self._node._has_executor() and self._inbox:
                self._execute_one()
            future._wait(0.05 if remaining is None else min(remaining, 0.05))
        return future.result()

    def destroy(self) -> None:
        if not self._destroyed:
            self._destroyed = True
            self._undeclare(self._querier)
            self._node._clients.discard(self)
