"""The generated CDR codecs (node_runtime.embedded.cdr) against rosbags' own, for every type
of the Jazzy store (and the registered services): the same bytes out, the same messages
in, the same payloads refused. On the same random messages: the generated deep copies of
intra-process delivery (node_runtime.embedded.message_copy)."""

from __future__ import annotations

import array
import random
import struct

import numpy as np
import pytest

from node_runtime.embedded import cdr
from node_runtime.embedded.fields import BoolList, NumericSequence
from node_runtime.embedded.message_copy import copy_message
from node_runtime.embedded.messages import Message, get_message
from node_runtime.embedded.serialization import (
    deserialize,
    deserialize_rosbags,
    serialize,
    serialize_rosbags,
)
from node_runtime.typestore import typestore

_INT = {"int8": 8, "int16": 16, "int32": 32, "int64": 64}
_UINT = {"uint8": 8, "uint16": 16, "uint32": 32, "uint64": 64}
_TEXT = ["", "a", "pitch", "é€", "x" * 9, "line\nbreak"]
ALL_TYPES = sorted(typestore().fielddefs)


def _scalar(rng: random.Random, base: str, bound: int = 0):
    if base == "bool":
        return rng.random() < 0.5
    if base == "byte":
        return bytes([rng.randrange(256)])
    if base in _INT:
        n = _INT[base]
        return rng.randrange(-(2 ** (n - 1)), 2 ** (n - 1))
    if base in _UINT:
        return rng.randrange(2 ** _UINT[base])
    if base == "float32":
        return float(np.float32(rng.uniform(-1e6, 1e6)))
    if base == "float64":
        return rng.uniform(-1e9, 1e9)
    text = rng.choice(_TEXT)
    return text[:bound] if bound else text


def random_message(cls, rng: random.Random, depth: int = 0):
    """A message of ``cls`` with random values in every field (through the checked
    setters, so what rclpy code could build)."""
    msg = cls()
    for f in cls.__msgfields__:
        if f.kind == "msg":
            value = random_message(get_message(f.nested), rng, depth + 1)
        elif f.kind == "prim":
            value = _scalar(rng, f.base, f.bound)
        else:
            n = f.length if f.kind == "array" else rng.randrange(
                0, (min(f.length, 3) if f.length else 3) + 1) if depth < 3 else 0
            if f.nested is not None:
                value = [random_message(get_message(f.nested), rng, depth + 1)
                         for _ in range(n)]
            else:
                value = [_scalar(rng, f.base, f.bound) for _ in range(n)]
                if f.kind == "array" and f.base in cdr._TYPECODES:
                    value = np.array(value, dtype=f.base)
        setattr(msg, f.name, value)
    return msg


@pytest.mark.parametrize("name", ALL_TYPES)
def test_every_type_encodes_and_decodes_as_rosbags(name: str) -> None:
    cls = get_message(name)
    rng = random.Random(name)
    for msg in [cls(), *(random_message(cls, rng) for _ in range(4))]:
        ours = serialize(msg)
        assert ours == serialize_rosbags(msg), name
        assert deserialize(cls, ours) == msg
        assert deserialize_rosbags(cls, ours) == msg


def _outcome(fn, cls, data: bytes):
    try:
        return ("ok", serialize_rosbags(fn(cls, data)))
    except Exception:
        return ("refused",)


@pytest.mark.parametrize("name", ALL_TYPES)
def test_damaged_payloads_are_refused_exactly_when_rosbags_refuses(name: str) -> None:
    cls = get_message(name)
    rng = random.Random("damage " + name)
    data = serialize(random_message(cls, rng))
    cases = [data[:i] for i in range(len(data))]  # every truncation
    cases += [data + bytes(k) for k in (1, 3, 4, 8)]  # trailing bytes (<= 3 allowed)
    for _ in range(40):  # random byte changes after the header
        damaged = bytearray(data)
        if len(damaged) > 4:
            damaged[rng.randrange(4, len(damaged))] = rng.choice([0, 1, 0x7F, 0xFF,
                                                                  rng.randrange(256)])
        cases.append(bytes(damaged))
    for case in cases:
        assert _outcome(deserialize, cls, case) == _outcome(deserialize_rosbags, cls, case), \
            (name, case.hex())


def test_refusals_are_value_errors_naming_the_type() -> None:
    JointState = get_message("sensor_msgs/msg/JointState")
    data = serialize(JointState(name=["pitch"]))
    with pytest.raises(ValueError, match="sensor_msgs/msg/JointState"):
        deserialize(JointState, data[:-3])
    huge = bytearray(data)
    # encapsulation 0:4, stamp 4:12, frame_id "" as length 1 + NUL 12:17, padding, then the
    # name count at 20:24
    assert data[12:16] == struct.pack("<I", 1) and data[20:24] == struct.pack("<I", 1)
    huge[20:24] = struct.pack("<I", 2**31)  # name count far beyond the payload
    with pytest.raises(cdr.CdrError, match="sequence length"):
        deserialize(JointState, bytes(huge))


def test_decoded_values_have_rclpy_types() -> None:
    JointState = get_message("sensor_msgs/msg/JointState")
    Imu = get_message("sensor_msgs/msg/Imu")
    ParameterValue = get_message("rcl_interfaces/msg/ParameterValue")
    js = deserialize(JointState, serialize(JointState(name=["a"], position=[1.5])))
    assert type(js.position) is NumericSequence and js.position.typecode == "d"
    imu = deserialize(Imu, serialize(Imu()))
    assert imu.orientation_covariance.dtype == np.float64
    assert imu.orientation_covariance.flags.writeable
    pv = deserialize(ParameterValue, serialize(ParameterValue(
        byte_array_value=b"\x01\x02", bool_array_value=[True])))
    assert pv.byte_array_value == [b"\x01", b"\x02"]
    assert type(pv.bool_array_value) is BoolList and pv.bool_array_value == [True]


def test_big_endian_payloads_go_through_rosbags() -> None:
    String = get_message("std_msgs/msg/String")
    big = bytes.fromhex("00000000" "00000006") + b"hello\x00"
    assert deserialize(String, big).data == "hello"


def test_an_array_grown_in_place_is_refused_not_truncated() -> None:
    Ping = get_message("diagnostic_msgs/msg/KeyValue")  # no fixed arrays: use a registered
    assert serialize(Ping(key="k", value="v")) == serialize_rosbags(Ping(key="k", value="v"))
    from node_runtime.typestore import register_message_definition

    register_message_definition("test_cdr/msg/Flags", "bool[3] flags\nstring[2] names\n")
    Flags = get_message("test_cdr/msg/Flags")
    msg = Flags()
    assert serialize(msg) == serialize_rosbags(msg)
    msg.flags.append(True)  # a list: rclpy would not serialise this either
    with pytest.raises(ValueError, match="flags"):
        serialize(msg)


def test_generated_source_is_readable() -> None:
    text = cdr.source("sensor_msgs/msg/JointState", typestore(), get_message,
                      NumericSequence, BoolList)
    assert "def encode(m):" in text and "def decode_le(b):" in text
    assert "numpy" not in text and "_np." not in text  # no numpy for sequences


def _shared_mutable_parts(a, b, path: str = "msg") -> list[str]:
    """Where ``a`` and ``b`` (equal messages) share a mutable object."""
    if isinstance(a, (Message, list, array.array, np.ndarray)) and a is b:
        return [path]
    if isinstance(a, Message):
        return [p for f in a.__msgfields__ for p in _shared_mutable_parts(
            getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")]
    if isinstance(a, list):
        return [p for i, (x, y) in enumerate(zip(a, b, strict=True))
                for p in _shared_mutable_parts(x, y, f"{path}[{i}]")]
    return []


@pytest.mark.parametrize("name", ALL_TYPES)
def test_every_type_copies_deeply(name: str) -> None:
    cls = get_message(name)
    rng = random.Random(f"copy {name}")
    for msg in [cls(), *(random_message(cls, rng) for _ in range(3))]:
        copied = copy_message(msg)
        assert type(copied) is cls and copied == msg
        assert serialize(copied) == serialize(msg)
        assert _shared_mutable_parts(msg, copied) == []
        for f in cls.__msgfields__:                   # the Python types stay rclpy's
            assert type(getattr(copied, f.name)) is type(getattr(msg, f.name)), f.name
