"""Wire format against rmw_zenoh's design doc (ros2/rmw_zenoh/docs/design.md, Jazzy):
key expressions, liveliness tokens, QoS strings, attachment bytes -- first from the
builders, then as a live node actually puts them on Zenoh."""

from __future__ import annotations

import struct
import threading
import time

import pytest
import zenoh

from node_runtime.embedded import Node, QoSProfile
from node_runtime.embedded import attachment as att
from node_runtime.embedded.clock import Duration
from node_runtime.embedded.keyexpr import dds_type_name, ros_type_name, topic_keyexpr
from node_runtime.embedded.liveliness import (
    EntityKind,
    Token,
    entity_gid,
    mangle,
    names_and_types,
)
from node_runtime.embedded.messages import get_message, get_service
from node_runtime.embedded.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    ReliabilityPolicy,
    qos_from_keyexpr,
    qos_profile_sensor_data,
    qos_profile_services_default,
    qos_to_keyexpr,
)
from node_runtime.typestore import type_hash

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"


# -- data key expressions (design doc, "Topic and Service name mapping") -------------------

def test_topic_keyexpr_matches_the_design_doc_examples() -> None:
    dds = dds_type_name("std_msgs/msg/String")
    assert dds == "std_msgs::msg::dds_::String_"
    assert topic_keyexpr(0, "/chatter", dds, type_hash("std_msgs/msg/String")) == \
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert topic_keyexpr(0, "/robot1/chatter", dds, STRING_HASH) == \
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    srv = dds_type_name("example_interfaces/srv/AddTwoInts")
    assert topic_keyexpr(2, "/add_two_ints", srv, type_hash(
        "example_interfaces/srv/AddTwoInts")) == \
        f"2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}"


def test_dds_type_names_round_trip_and_reject_other_strings() -> None:
    assert ros_type_name("sensor_msgs::msg::dds_::JointState_") == "sensor_msgs/msg/JointState"
    for bad in ("std_msgs/String", "a::b::c", "std_msgs::msg::String_", "x::msg::dds_::_"):
        with pytest.raises(ValueError):
            ros_type_name(bad) if "::" in bad else dds_type_name(bad)


# -- QoS chunk ------------------------------------------------------------------------------

@pytest.mark.parametrize(("qos", "text"), [
    (QoSProfile(depth=7), "::,7:,:,:,,"),                      # the design doc's talker
    (QoSProfile(depth=10), "::,10:,:,:,,"),                    # its listener
    (qos_profile_services_default, "::,10:,:,:,,"),            # its service/client
    (qos_profile_sensor_data, "2::,5:,:,:,,"),
    (QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL), ":1:,1:,:,:,,"),
    (QoSProfile(depth=42), "::,:,:,:,,"),                      # rmw_zenoh's default depth
    (QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=10), "::2,10:,:,:,,"),
    (QoSProfile(depth=10, deadline=Duration(seconds=1.5)), "::,10:1,500000000:,:,,"),
    (QoSProfile(depth=0, reliability=ReliabilityPolicy.SYSTEM_DEFAULT), "::,:,:,:,,"),
])
def test_qos_keyexpr_encoding(qos: QoSProfile, text: str) -> None:
    assert qos_to_keyexpr(qos) == text
    back = qos_from_keyexpr(text)
    assert qos_to_keyexpr(back) == text


@pytest.mark.parametrize("bad", ["", "1:2", "x::,1:,:,:,,", "::,1:,:,:,", "::,-1:,:,:,,"])
def test_malformed_qos_chunks_are_refused(bad: str) -> None:
    with pytest.raises(ValueError):
        qos_from_keyexpr(bad)


def test_qos_profiles_are_checked_like_rclpy() -> None:
    with pytest.raises(ValueError, match="depth"):
        QoSProfile()                                    # keep-last needs a depth
    assert QoSProfile(history=HistoryPolicy.KEEP_ALL).depth == 0
    with pytest.raises(ValueError):
        QoSProfile(depth=-1)
    with pytest.raises(ValueError):
        QoSProfile(depth=1, reliability=7)


# -- liveliness tokens (design doc, "Graph Cache") -----------------------------------------

ZID = "aac3178e146ba6f1fc6e6a4085e77f21"


def test_node_token_matches_the_design_doc_example() -> None:
    token = Token(2, ZID, 0, 0, EntityKind.NODE, "/", "listener")
    assert token.keyexpr == f"@ros2_lv/2/{ZID}/0/0/NN/%/%/listener"
    assert Token.parse(token.keyexpr) == token


@pytest.mark.parametrize(("kind", "node", "topic", "type_name", "qos", "expected"), [
    (EntityKind.SUBSCRIPTION, "listener", "/chatter", "std_msgs/msg/String",
     QoSProfile(depth=10),
     f"@ros2_lv/2/{ZID}/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
     f"{STRING_HASH}/::,10:,:,:,,"),
    (EntityKind.PUBLISHER, "talker", "/chatter", "std_msgs/msg/String", QoSProfile(depth=7),
     f"@ros2_lv/2/{ZID}/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
     f"{STRING_HASH}/::,7:,:,:,,"),
    (EntityKind.SERVICE, "add_two_ints_server", "/add_two_ints",
     "example_interfaces/srv/AddTwoInts", qos_profile_services_default,
     f"@ros2_lv/2/{ZID}/0/10/SS/%/%/add_two_ints_server/%add_two_ints/"
     f"example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}/::,10:,:,:,,"),
    (EntityKind.CLIENT, "add_two_ints_client", "/add_two_ints",
     "example_interfaces/srv/AddTwoInts", qos_profile_services_default,
     f"@ros2_lv/2/{ZID}/0/10/SC/%/%/add_two_ints_client/%add_two_ints/"
     f"example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}/::,10:,:,:,,"),
])
def test_endpoint_tokens_match_the_design_doc_examples(kind, node, topic, type_name, qos,
                                                       expected) -> None:
    token = Token.for_endpoint(domain_id=2, zid=ZID, node_id=0, entity_id=10, kind=kind,
                               namespace="/", node_name=node, topic=topic,
                               type_name=dds_type_name(type_name),
                               type_hash=type_hash(type_name), qos=qos)
    assert token.keyexpr == expected
    parsed = Token.parse(expected)
    assert parsed == token
    assert parsed.node_fqn == f"/{node}"


def test_names_and_types_from_tokens() -> None:
    def token(kind, topic, dds_type):
        return Token.for_endpoint(domain_id=0, zid=ZID, node_id=0, entity_id=1, kind=kind,
                                  namespace="/", node_name="n", topic=topic,
                                  type_name=dds_type, type_hash=STRING_HASH,
                                  qos=QoSProfile(depth=10))
    tokens = [token(EntityKind.PUBLISHER, "/chatter", "std_msgs::msg::dds_::String_"),
              token(EntityKind.SUBSCRIPTION, "/chatter", "foreign_type"),
              token(EntityKind.SERVICE, "/add", "example_interfaces::srv::dds_::AddTwoInts_"),
              Token(0, ZID, 0, 0, EntityKind.NODE, "/", "n")]
    assert names_and_types(tokens, (EntityKind.PUBLISHER, EntityKind.SUBSCRIPTION)) == \
        {"/chatter": {"std_msgs/msg/String", "foreign_type"}}
    assert names_and_types(tokens, (EntityKind.SERVICE,)) == \
        {"/add": {"example_interfaces/srv/AddTwoInts"}}


def test_namespaces_and_enclaves_are_mangled() -> None:
    token = Token.for_endpoint(domain_id=0, zid=ZID, node_id=3, entity_id=4,
                               kind=EntityKind.PUBLISHER, namespace="/robot1/arm",
                               node_name="talker", topic="/robot1/arm/chatter",
                               type_name="std_msgs::msg::dds_::String_", type_hash=STRING_HASH,
                               qos=QoSProfile(depth=10), enclave="/secure")
    assert token.keyexpr.startswith(f"@ros2_lv/0/{ZID}/3/4/MP/%secure/%robot1%arm/talker/"
                                    "%robot1%arm%chatter/")
    assert Token.parse(token.keyexpr).namespace == "/robot1/arm"
    assert mangle("/a/b") == "%a%b"


@pytest.mark.parametrize("bad", [
    "@ros2_lv/0/zid/0/0/NN/%/%",                 # too short
    "@other/0/zid/0/0/NN/%/%/n",                 # wrong admin space
    "@ros2_lv/0/zid/0/0/XX/%/%/n",               # unknown kind
    "@ros2_lv/x/zid/0/0/NN/%/%/n",               # non-numeric domain
    "@ros2_lv/0/zid/0/1/MP/%/%/n",               # endpoint without topic/type/qos
    "@ros2_lv/0/zid/0/1/MP/%/%/n/%t/T/H/bogus",  # malformed qos
])
def test_malformed_tokens_are_refused(bad: str) -> None:
    with pytest.raises(ValueError):
        Token.parse(bad)


# -- attachment (design doc, "Publishers"/"Service Clients"/"Service Servers") ------------

def test_attachment_layout_is_33_bytes_as_documented() -> None:
    gid = bytes(range(16))
    data = att.encode(1, 1_700_000_000_123_456_789, gid)
    assert len(data) == 33
    assert data[:8] == struct.pack("<q", 1)                     # int64 LE sequence number
    assert data[8:16] == struct.pack("<q", 1_700_000_000_123_456_789)  # int64 LE ns
    assert data[16] == 16                                       # GID length (LEB128)
    assert data[17:] == gid
    # 0x17979cfe3d85cd15 ns, little endian, then 0x10, then the GID bytes:
    assert data.hex() == ("0100000000000000" "15cd853dfe9c9717" "10"
                          "000102030405060708090a0b0c0d0e0f")
    decoded = att.decode(data)
    assert (decoded.sequence_number, decoded.source_timestamp, decoded.source_gid) == \
        (1, 1_700_000_000_123_456_789, gid)


@pytest.mark.parametrize("bad", [b"", bytes(16), bytes(17), bytes(16) + b"\x0f" + bytes(15),
                                 bytes(16) + b"\x10" + bytes(15), bytes(16) + b"\x10" + bytes(17)])
def test_malformed_attachments_are_refused(bad: bytes) -> None:
    with pytest.raises(ValueError):
        att.decode(bad)


def test_gid_must_have_16_bytes() -> None:
    with pytest.raises(ValueError):
        att.encode(1, 0, bytes(15))


# -- a live node: what it really declares and puts ------------------------------------------

def test_live_node_declares_the_expected_tokens_and_attachments(context, spin) -> None:
    from node_runtime.embedded import SingleThreadedExecutor

    String = get_message("std_msgs/msg/String")
    node = Node("wire_talker", namespace="/robot1", context=context)
    pub = node.create_publisher(String, "chatter", 7)
    dom, zid = context.domain_id, context.zid
    assert node.liveliness_keyexpr == \
        f"@ros2_lv/{dom}/{zid}/{node._node_id}/{node._node_id}/NN/%/%robot1/wire_talker"
    assert pub.keyexpr == f"{dom}/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert pub.liveliness_keyexpr == (
        f"@ros2_lv/{dom}/{zid}/{node._node_id}/{pub.entity_id}/MP/%/%robot1/wire_talker/"
        f"%robot1%chatter/std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,")
    assert pub.gid == entity_gid(pub.liveliness_keyexpr)

    # What is really on Zenoh: tokens via liveliness queries, samples via a raw subscriber.
    replies: list[str] = []

    def query_tokens() -> bool:
        found: list[str] = []
        done = threading.Event()
        context.session.liveliness().get(
            f"@ros2_lv/{dom}/{zid}/**",
            zenoh.handlers.Callback(lambda r: found.append(str(r.ok.key_expr)), done.set))
        done.wait(2.0)
        replies[:] = found
        return node.liveliness_keyexpr in found and pub.liveliness_keyexpr in found

    samples: list[tuple[str, bytes, bytes]] = []
    raw = context.session.declare_subscriber(
        f"{dom}/robot1/chatter/**",
        lambda s: samples.append((str(s.key_expr), s.payload.to_bytes(),
                                  s.attachment.to_bytes())))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    assert spin(executor, query_tokens, 5.0), replies
    param_services = {f"/robot1/wire_talker/{s}" for s in (
        "get_parameters", "get_parameter_types", "set_parameters",
        "set_parameters_atomically", "describe_parameters", "list_parameters")}
    seen_services = {Token.parse(k).topic for k in replies if "/SS/" in k}
    assert param_services <= seen_services

    before = time.time_ns()
    for text in ("a", "b"):
        pub.publish(String(data=text))
    assert spin(executor, lambda: len(samples) == 2, 3.0)
    after = time.time_ns()
    for i, (key, payload, attachment) in enumerate(samples, start=1):
        assert key == pub.keyexpr
        assert payload == bytes.fromhex("00010000" "02000000") + (b"a" if i == 1 else b"b") \
            + b"\x00"
        decoded = att.decode(attachment)
        assert decoded.sequence_number == i               # starts at 1, like rmw_zenoh
        assert before <= decoded.source_timestamp <= after
        assert decoded.source_gid == pub.gid
    raw.undeclare()
    node.destroy_node()


def test_service_reply_echoes_sequence_number_and_client_gid(context) -> None:
    """A raw Zenoh query shaped like rmw_zenoh's request gets rmw_zenoh's reply."""
    from node_runtime.embedded import SingleThreadedExecutor

    srv_type = get_service("example_interfaces/srv/AddTwoInts")
    node = Node("adder", context=context)
    service = node.create_service(srv_type, "add_two_ints",
                                  lambda req, res: (setattr(res, "sum", req.a + req.b), res)[1])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    from node_runtime.embedded.serialization import deserialize, serialize

    client_gid = bytes(range(100, 116))
    replies: list[tuple[bytes, bytes]] = []
    done = threading.Event()
    before = time.time_ns()
    context.session.get(
        service.keyexpr,
        zenoh.handlers.Callback(
            lambda r: replies.append((r.ok.payload.to_bytes(), r.ok.attachment.to_bytes())),
            done.set),
        target=zenoh.QueryTarget.ALL_COMPLETE,
        payload=serialize(srv_type.Request(a=2, b=40)),
        attachment=att.encode(77, before, client_gid))
    deadline = time.monotonic() + 5
    while not done.is_set() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert done.is_set() and len(replies) == 1
    payload, attachment = replies[0]
    assert deserialize(srv_type.Response, payload).sum == 42
    info = att.decode(attachment)
    assert info.sequence_number == 77 and info.source_gid == client_gid
    assert info.source_timestamp >= before
    node.destroy_node()
