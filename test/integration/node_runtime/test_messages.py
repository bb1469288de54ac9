"""Message classes: rclpy-like construction, defaults and checks; CDR identical to rosbags';
RIHS01 type hashes equal to published values."""

from __future__ import annotations

import array
import copy

import numpy as np
import pytest

from node_runtime.embedded.messages import FieldValueError, get_message, get_service
from node_runtime.embedded.serialization import deserialize, serialize
from node_runtime.typestore import (
    register_message_definition,
    register_service_definition,
    type_hash,
    typestore,
)

JointState = get_message("sensor_msgs/msg/JointState")


def test_default_construction_and_assignment_like_rclpy() -> None:
    msg = JointState()
    assert msg.name == [] and msg.position == array.array("d")
    assert msg.header.stamp.sec == 0 and msg.header.frame_id == ""
    msg.name = ["pitch", "yaw"]
    msg.position = [0.1, 0.2]
    assert isinstance(msg.position, array.array) and msg.position.typecode == "d"
    assert list(msg.position) == [0.1, 0.2]
    msg.header.stamp.sec = 5
    assert msg.header.stamp.sec == 5
    other = JointState(name=["pitch", "yaw"], position=[0.1, 0.2])
    other.header.stamp.sec = 5
    assert other == msg
    other.position = [0.1, 0.3]
    assert other != msg
    assert JointState().header is not JointState().header  # nested defaults are fresh


@pytest.mark.parametrize(("field", "value"), [
    ("position", [1, 2]),                  # ints for float64[]: refused, as rclpy
    ("position", np.array([1.0, 2.0])),    # numpy for a sequence: refused, as rclpy
    ("position", "ab"),
    ("name", "pitch"),                     # a str is not a sequence of str
    ("name", [1]),
    ("header", 3),
])
def test_invalid_assignments_are_refused_naming_the_field(field: str, value: object) -> None:
    msg = JointState()
    before = copy.deepcopy(msg)
    with pytest.raises(AssertionError, match=f"'{field}'"):
        setattr(msg, field, value)
    assert msg == before  # nothing half-applied
    with pytest.raises(FieldValueError):
        setattr(msg, field, value)


def test_integer_ranges_and_unknown_constructor_arguments() -> None:
    Time = get_message("builtin_interfaces/msg/Time")
    with pytest.raises(AssertionError, match="nanosec"):
        Time(nanosec=-1)
    with pytest.raises(AssertionError, match="sec"):
        Time(sec=2**31)
    with pytest.raises(AssertionError, match="bogus"):
        Time(bogus=1)
    with pytest.raises(AttributeError):
        Time().bogus = 1  # __slots__: no stray attributes


def test_constants_and_byte_fields_use_rclpy_types() -> None:
    Status = get_message("diagnostic_msgs/msg/DiagnosticStatus")
    assert Status.OK == b"\x00" and Status.ERROR == b"\x02"
    status = Status(level=Status.WARN, name="epsac")
    assert status.level == b"\x01"
    with pytest.raises(AssertionError, match="level"):
        status.level = 1
    ParameterType = get_message("rcl_interfaces/msg/ParameterType")
    assert ParameterType.PARAMETER_DOUBLE == 3
    ListRequest = get_service("rcl_interfaces/srv/ListParameters").Request
    assert ListRequest.DEPTH_RECURSIVE == 0


def _rosbags_joint_state() -> object:
    store = typestore()
    T = store.types
    return T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=1, nanosec=2), frame_id="base"),
        name=["pitch", "yaw"], position=np.array([0.1, -0.2]), velocity=np.array([]),
        effort=np.array([3.0, 4.0]))


def test_cdr_is_identical_to_rosbags() -> None:
    msg = JointState(name=["pitch", "yaw"], position=[0.1, -0.2], effort=[3.0, 4.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 1, 2, "base"
    ours = serialize(msg)
    theirs = bytes(typestore().serialize_cdr(_rosbags_joint_state(),
                                             "sensor_msgs/msg/JointState"))
    assert ours == theirs
    assert deserialize(JointState, theirs) == msg


def test_cdr_of_a_string_is_the_known_bytes() -> None:
    String = get_message("std_msgs/msg/String")
    data = serialize(String(data="hello"))
    # encapsulation CDR_LE, length 6 (with the NUL), "hello\0"
    assert data == bytes.fromhex("00010000" "06000000") + b"hello\x00"
    assert deserialize(String, data).data == "hello"


@pytest.mark.parametrize("name", [
    "std_msgs/msg/Float64MultiArray", "diagnostic_msgs/msg/DiagnosticArray",
    "rosgraph_msgs/msg/Clock", "rcl_interfaces/msg/ParameterEvent", "std_msgs/msg/Empty",
    "rcl_interfaces/msg/ParameterValue",
])
def test_round_trip_of_the_project_types(name: str) -> None:
    cls = get_message(name)
    msg = cls()
    if name == "std_msgs/msg/Float64MultiArray":
        Dim = get_message("std_msgs/msg/MultiArrayDimension")
        msg.layout.dim = [Dim(label="u", size=2, stride=2)]
        msg.data = [1.5, -2.5]
    elif name == "diagnostic_msgs/msg/DiagnosticArray":
        Status = get_message("diagnostic_msgs/msg/DiagnosticStatus")
        KeyValue = get_message("diagnostic_msgs/msg/KeyValue")
        msg.status = [Status(level=Status.ERROR, name="qp",
                             values=[KeyValue(key="iters", value="12")])]
    elif name == "rcl_interfaces/msg/ParameterValue":
        msg.type = 5
        msg.byte_array_value = b"\x00\xff"
        msg.bool_array_value = [True, False]
        msg.integer_array_value = [-1, 2**40]
        msg.string_array_value = ["a", "b"]
    back = deserialize(cls, serialize(msg))
    assert back == msg


@pytest.mark.parametrize("data", [b"", b"\x00\x01\x00\x00", b"\x07\x07\x00\x00abcd",
                                  bytes.fromhex("00010000ffffff7f") + b"x"])
def test_malformed_cdr_raises(data: bytes) -> None:
    with pytest.raises(Exception):  # noqa: B017 - rosbags raises several types
        deserialize(JointState, data)


def test_type_hashes_equal_published_values() -> None:
    # std_msgs/String and example_interfaces/AddTwoInts: printed in rmw_zenoh's design doc.
    assert type_hash("std_msgs/msg/String") == \
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    assert type_hash("example_interfaces/srv/AddTwoInts") == \
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"


def test_char_fields_are_uint8_as_in_ros2_idl() -> None:
    """rosbags keeps .msg ``char``; ROS 2 maps it to uint8. Without the correction the
    service hash above would differ (every service embeds ServiceEventInfo.client_gid)."""
    _, fields = typestore().fielddefs["service_msgs/msg/ServiceEventInfo"]
    gid = dict(fields)["client_gid"]
    assert gid[1][0][1][0] == "uint8"
    Info = get_message("service_msgs/msg/ServiceEventInfo")
    assert Info().client_gid.dtype == np.uint8 and Info().client_gid.shape == (16,)


def test_registering_new_definitions() -> None:
    register_message_definition("node_runtime_test/msg/Pair", "float64 a\nstring b\n")
    Pair = get_message("node_runtime_test/msg/Pair")
    assert deserialize(Pair, serialize(Pair(a=1.0, b="x"))) == Pair(a=1.0, b="x")
    register_service_definition("node_runtime_test/srv/Echo", "string in\n---\nstring out\n")
    Echo = get_service("node_runtime_test/srv/Echo")
    assert Echo.Response(out="y").out == "y"
    assert type_hash("node_runtime_test/srv/Echo").startswith("RIHS01_")
    with pytest.raises(LookupError):
        get_message("nope_msgs/msg/Nothing")
    with pytest.raises(ValueError):
        register_service_definition("bad/srv/X", "int32 a\n")


def test_sequence_containers_behave_like_rclpys() -> None:
    import pickle

    msg = JointState(position=[1.0, 2.0])
    assert isinstance(msg.position, array.array) and repr(msg.position) == \
        "array('d', [1.0, 2.0])"
    msg.position.append(3.0)
    assert list(msg.position) == [1.0, 2.0, 3.0]
    assert pickle.loads(pickle.dumps(msg.position)) == msg.position
    plain = array.array("d", [4.0])
    msg.position = plain                       # a plain array.array is accepted
    assert list(msg.position) == [4.0]
    with pytest.raises(AssertionError, match="type code"):
        msg.position = array.array("f", [1.0])
    assert copy.deepcopy(msg) == msg
    Bools = get_message("rcl_interfaces/msg/ParameterValue")
    value = Bools(bool_array_value=[True, False])
    assert value.bool_array_value == [True, False]
    with pytest.raises(AssertionError, match="bool_array_value"):
        value.bool_array_value = [1]
