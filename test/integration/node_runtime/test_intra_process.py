"""Intra-process delivery (real Zenoh sessions through an in-process router): publications
reach subscriptions of the same Context directly, a second Context of the same process is
remote and gets the Zenoh traffic (key expression, attachment, CDR bytes) it always got."""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest

import node_runtime.embedded as rt
from node_runtime.embedded import attachment as att
from node_runtime.embedded import publisher as publisher_module
from node_runtime.embedded.messages import get_message
from node_runtime.embedded.serialization import serialize_rosbags

String = get_message("std_msgs/msg/String")
JointState = get_message("sensor_msgs/msg/JointState")
Float64MultiArray = get_message("std_msgs/msg/Float64MultiArray")
QoSProfile = rt.QoSProfile
LATCHED = QoSProfile(depth=2, durability=rt.DurabilityPolicy.TRANSIENT_LOCAL)
LATE_JOINER = QoSProfile(depth=10, durability=rt.DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def serialize_calls(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Every CDR serialisation a publisher does (the types' names), counted."""
    calls: list[str] = []
    real = publisher_module.serialize

    def counting(msg: Any) -> bytes:
        calls.append(msg.__msgtype__)
        return real(msg)

    monkeypatch.setattr(publisher_module, "serialize", counting)
    return calls


def _node(ctx: rt.Context, name: str) -> tuple[rt.Node, rt.SingleThreadedExecutor]:
    node = rt.Node(name, context=ctx, start_parameter_services=False)
    executor = rt.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    return node, executor


def _spin_all(executors: list[rt.SingleThreadedExecutor], predicate: Any,
              timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        for executor in executors:
            executor.spin_once(timeout_sec=0.01)
    return True


def _joint_state(k: int) -> Any:
    msg = JointState()
    msg.header.stamp.sec = k
    msg.name = ["pitch", "yaw"]
    msg.position = [0.1 * k, -0.2]
    msg.velocity = [0.0, 1.0]
    return msg


def _wait_remote_seen(executors: list[rt.SingleThreadedExecutor], pub: Any, n: int) -> None:
    """Until ``pub``'s context sees ``n`` subscription tokens of its topic (its own too)."""
    assert _spin_all(executors, lambda: pub.get_subscription_count() >= n, 5.0)


def test_a_local_subscription_gets_its_own_copy_without_cdr(context, serialize_calls
                                                            ) -> None:
    node, executor = _node(context, "local_pair")
    got: list[Any] = []
    sub = node.create_subscription(JointState, "js", got.append, 10)
    pub = node.create_publisher(JointState, "js", 10)
    sent = _joint_state(3)
    pub.publish(sent)
    assert _spin_all([executor], lambda: len(got) == 1)
    assert got[0] == sent and got[0] is not sent
    assert got[0].position is not sent.position and got[0].header is not sent.header
    assert serialize_calls == []                         # no CDR: no one else listens
    assert sub.stats.received == 1 and sub.stats.delivered == 1
    info = sub.last_attachment
    assert info is not None and info.sequence_number == 1 and info.source_gid == pub.gid


def test_the_publisher_mutating_after_publish_is_not_seen(context) -> None:
    node, executor = _node(context, "isolation")
    first: list[Any] = []
    second: list[Any] = []
    node.create_subscription(JointState, "js", first.append, 10)
    node.create_subscription(JointState, "js", second.append, 10)
    pub = node.create_publisher(JointState, "js", 10)
    msg = _joint_state(1)
    pub.publish(msg)
    msg.position[0] = 99.0                               # in place, after publish
    msg.name.append("extra")
    msg.header.stamp.sec = 42
    msg.velocity = [5.0, 5.0]
    assert _spin_all([executor], lambda: len(first) == 1 and len(second) == 1)
    assert first[0] == _joint_state(1) and second[0] == _joint_state(1)
    first[0].position[1] = 7.0                           # subscribers do not share either
    assert second[0].position[1] == -0.2


def test_a_second_context_is_remote_and_gets_the_wire_bytes(context, remote,
                                                            serialize_calls) -> None:
    """Rule: the shortcut is taken only within one Context; another Context of the same
    process gets the Zenoh samples: key expression, 33-byte attachment, CDR bytes."""
    node, executor = _node(context, "talker")
    rnode, rexec = _node(remote, "remote_listener")
    local: list[Any] = []
    node.create_subscription(JointState, "js", local.append, 10)
    pub = node.create_publisher(JointState, "js", 10)
    wire: list[tuple[str, bytes, bytes]] = []
    raw = remote.session.declare_subscriber(
        pub.keyexpr, lambda s: wire.append((str(s.key_expr), s.payload.to_bytes(),
                                            s.attachment.to_bytes())))
    decoded: list[Any] = []
    rsub = rnode.create_subscription(JointState, "js", decoded.append, 10)
    _wait_remote_seen([executor, rexec], pub, 2)
    time.sleep(0.2)
    before = time.time_ns()
    for k in range(5):
        pub.publish(_joint_state(k))
    executors = [executor, rexec]
    assert _spin_all(executors, lambda: len(wire) == 5 and len(decoded) == 5
                     and len(local) == 5)
    for k, (key, payload, attachment) in enumerate(wire):
        assert key == pub.keyexpr
        assert payload == serialize_rosbags(_joint_state(k))   # rosbags: the reference
        info = att.decode(attachment)
        assert info.sequence_number == k + 1 and info.source_gid == pub.gid
        assert info.source_timestamp >= before
    assert decoded == [_joint_state(k) for k in range(5)]
    assert local == decoded                              # once each: no Zenoh duplicate
    assert serialize_calls == ["sensor_msgs/msg/JointState"] * 5
    assert rsub.last_attachment.sequence_number == 5
    _spin_all(executors, lambda: False, 0.3)             # nothing more arrives late
    assert len(local) == 5 and len(decoded) == 5
    raw.undeclare()


def test_no_put_without_remote_subscribers_and_everything_once_one_appears(
        context, remote, serialize_calls) -> None:
    node, executor = _node(context, "talker")
    local: list[int] = []
    node.create_subscription(JointState, "js", lambda m: local.append(m.header.stamp.sec),
                             QoSProfile(depth=100))
    pub = node.create_publisher(JointState, "js", 10)
    for k in range(3):
        pub.publish(_joint_state(k))
    assert _spin_all([executor], lambda: len(local) == 3)
    assert serialize_calls == []                         # only local: nothing on Zenoh
    rnode, rexec = _node(remote, "late_listener")
    heard: list[int] = []
    rnode.create_subscription(JointState, "js", lambda m: heard.append(m.header.stamp.sec),
                              QoSProfile(depth=100))
    _wait_remote_seen([executor, rexec], pub, 2)
    time.sleep(0.2)                                      # its Zenoh subscriber is known too
    for k in range(3, 53):
        pub.publish(_joint_state(k))
    assert _spin_all([executor, rexec], lambda: len(heard) == 50 and len(local) == 53)
    assert heard == list(range(3, 53))                   # everything from then on, in order
    assert local == list(range(53))                      # once each, in order


def test_order_per_publisher_is_kept_on_both_paths(context, remote) -> None:
    node, executor = _node(context, "two_talkers")
    rnode, rexec = _node(remote, "listener")
    deep = QoSProfile(depth=1000)
    local: list[tuple[str, int]] = []
    heard: list[tuple[str, int]] = []

    def keep(into: list[tuple[str, int]]) -> Any:
        return lambda m: into.append((m.name[0], m.header.stamp.sec))

    node.create_subscription(JointState, "js", keep(local), deep)
    rnode.create_subscription(JointState, "js", keep(heard), deep)
    pubs = {"a": node.create_publisher(JointState, "js", deep),
            "b": rt.Node("other", context=context, start_parameter_services=False)
            .create_publisher(JointState, "js", deep)}
    _wait_remote_seen([executor, rexec], pubs["a"], 2)
    time.sleep(0.2)
    for k in range(200):
        for label, pub in pubs.items():
            msg = _joint_state(k)
            msg.name = [label, "yaw"]
            pub.publish(msg)
    assert _spin_all([executor, rexec], lambda: len(local) == 400 and len(heard) == 400,
                     10.0)
    for seen in (local, heard):
        for label in pubs:
            assert [k for name, k in seen if name == label] == list(range(200))


def test_publishing_from_another_thread_keeps_order_and_loses_nothing(context) -> None:
    node, executor = _node(context, "threaded")
    got: list[int] = []
    node.create_subscription(JointState, "js", lambda m: got.append(m.header.stamp.sec),
                             QoSProfile(depth=10, history=rt.HistoryPolicy.KEEP_ALL))
    pub = node.create_publisher(JointState, "js", 10)
    worker = threading.Thread(target=lambda: [pub.publish(_joint_state(k))
                                              for k in range(500)])
    worker.start()
    ok = _spin_all([executor], lambda: len(got) == 500, 10.0)
    worker.join(5)
    assert ok and got == list(range(500))


def test_keep_last_depth_applies_on_the_local_path(context) -> None:
    node, executor = _node(context, "depth")
    got: list[str] = []
    sub = node.create_subscription(String, "chatter", lambda m: got.append(m.data), 3)
    pub = node.create_publisher(String, "chatter", 10)
    executor.remove_node(node)                           # not spun: samples wait
    for i in range(10):
        pub.publish(String(data=str(i)))
    assert sub.stats.received == 10 and sub.queued() == 3
    assert sub.stats.dropped_overflow == 7
    executor.add_node(node)
    assert _spin_all([executor], lambda: len(got) == 3)
    assert got == ["7", "8", "9"]


def test_transient_local_late_joiner_on_the_local_path(context, remote) -> None:
    node, executor = _node(context, "latched")
    pub = node.create_publisher(String, "latched", LATCHED)
    for text in ("a", "b", "c"):
        pub.publish(String(data=text))
    late: list[str] = []
    volatile: list[str] = []
    sub = node.create_subscription(String, "latched", lambda m: late.append(m.data),
                                   LATE_JOINER)
    node.create_subscription(String, "latched", lambda m: volatile.append(m.data), 10)
    assert _spin_all([executor], lambda: late == ["b", "c"])     # the publisher's depth 2
    rnode, rexec = _node(remote, "remote_late")
    remote_late: list[str] = []
    rnode.create_subscription(String, "latched", lambda m: remote_late.append(m.data),
                              LATE_JOINER)
    assert _spin_all([executor, rexec], lambda: remote_late == ["b", "c"], 10.0)
    _spin_all([executor, rexec], lambda: False, 1.0)    # Zenoh's history query is done
    assert late == ["b", "c"]                           # not again through Zenoh
    assert volatile == []                               # volatile: no history
    pub.publish(String(data="d"))
    assert _spin_all([executor, rexec], lambda: late[-1:] == ["d"] and
                     remote_late[-1:] == ["d"])
    _spin_all([executor, rexec], lambda: False, 0.3)
    assert late == ["b", "c", "d"] and remote_late == ["b", "c", "d"]
    assert sub.stats.dropped_malformed == 0


def test_raw_subscriptions_bytes_and_types_on_the_local_path(context, serialize_calls
                                                             ) -> None:
    node, executor = _node(context, "raw")
    raw: list[bytes] = []
    decoded: list[Any] = []
    other_type: list[Any] = []
    node.create_subscription(String, "chatter", raw.append, 10, raw=True)
    node.create_subscription(String, "chatter", decoded.append, 10)
    node.create_subscription(Float64MultiArray, "chatter", other_type.append, 10)
    pub = node.create_publisher(String, "chatter", 10)
    pub.publish(String(data="one"))
    pub.publish(serialize_rosbags(String(data="two")))   # bytes already in CDR
    assert _spin_all([executor], lambda: len(raw) == 2 and len(decoded) == 2)
    assert raw == [serialize_rosbags(String(data="one")), serialize_rosbags(String(data="two"))]
    assert [m.data for m in decoded] == ["one", "two"]
    assert serialize_calls == ["std_msgs/msg/String"]   # once, for the raw subscription
    _spin_all([executor], lambda: False, 0.2)
    assert other_type == []                             # matched by type as well


def test_a_destroyed_subscription_gets_nothing_more(context) -> None:
    node, executor = _node(context, "gone")
    got: list[str] = []
    sub = node.create_subscription(String, "chatter", lambda m: got.append(m.data), 10)
    pub = node.create_publisher(String, "chatter", 10)
    pub.publish(String(data="before"))
    assert _spin_all([executor], lambda: got == ["before"])
    sub.destroy()
    pub.publish(String(data="after"))
    _spin_all([executor], lambda: False, 0.2)
    assert got == ["before"] and sub.stats.received == 1


def test_a_best_effort_subscription_is_served_as_well(context) -> None:
    node, executor = _node(context, "effort")
    got: list[str] = []
    node.create_subscription(String, "chatter", lambda m: got.append(m.data),
                             QoSProfile(depth=5, reliability=rt.ReliabilityPolicy.BEST_EFFORT))
    pub = node.create_publisher(String, "chatter", 10)
    for text in ("x", "y"):
        pub.publish(String(data=text))
    assert _spin_all([executor], lambda: got == ["x", "y"])
