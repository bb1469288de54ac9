"""CDR payloads whose sequence or string lengths exceed the bytes that follow (up to
2^32-1): every decoder refuses them from the count, before allocating for it -- the
bags' bulk layout walker (experiments.cdr), rosbags' deserialiser and the embedded
runtime's generated codecs (node_runtime.embedded.cdr, what a subscriber runs on every
message from the wire)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from experiments.bag_common import typestore
from experiments.cdr import layout_float64_multiarray, layout_joint_state
from node_runtime.embedded.cdr import CdrError
from node_runtime.embedded.messages import get_message
from node_runtime.embedded.serialization import deserialize

JS = "sensor_msgs/msg/JointState"
F64 = "std_msgs/msg/Float64MultiArray"


def _payloads() -> dict[str, tuple[str, bytes, int]]:
    """name -> (type, valid payload, offset of the count to damage)."""
    ts = typestore()
    T = ts.types
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=2),
                                      frame_id="")
    js = ts.serialize_cdr(T[JS](header=header, name=["pitch", "yaw"], position=np.zeros(2),
                                velocity=np.zeros(2), effort=np.zeros(0)), JS)
    layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    f64 = ts.serialize_cdr(T[F64](layout=layout, data=np.ones(2)), F64)
    names_at = 20  # header(4) stamp(8) frame_id: length(4) NUL(1) padding(3)
    position_at = names_at + 4 + (4 + 8) + (4 + 4)  # count, "pitch\0" + pad, "yaw\0"
    return {
        "JointState.name": (JS, js, names_at),
        "JointState.name[0] (string)": (JS, js, names_at + 4),
        "JointState.position": (JS, js, position_at),
        "Float64MultiArray.layout.dim": (F64, f64, 4),
        "Float64MultiArray.data": (F64, f64, 12),
    }


CASES = sorted(_payloads())


@pytest.mark.parametrize("count", [0xFFFFFFFF, 1 << 28])
@pytest.mark.parametrize("name", CASES)
def test_a_count_past_the_payload_is_refused_by_every_decoder(name, count):
    msgtype, valid, at = _payloads()[name]
    bad = bytearray(valid)
    (before,) = struct.unpack_from("<I", bad, at)
    assert 0 <= before < 16  # the count (or length) being damaged
    struct.pack_into("<I", bad, at, count)
    bad = bytes(bad)
    walker = layout_joint_state if msgtype == JS else layout_float64_multiarray
    walker(valid)
    with pytest.raises(ValueError, match=rf"invalid sequence length {count}|unpack"):
        walker(bad)
    with pytest.raises(Exception, match=rf"{count}|[Ii]nvalid|[Tt]runcated") as err:
        typestore().deserialize_cdr(bad, msgtype)
    assert not isinstance(err.value, MemoryError)
    deserialize(get_message(msgtype), valid)
    with pytest.raises(CdrError, match=rf"invalid (sequence length|string \(length) {count}"):
        deserialize(get_message(msgtype), bad)
