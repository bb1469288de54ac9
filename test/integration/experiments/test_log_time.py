"""A recorded message's log time from its CDR bytes (experiments.log_time): the stamps of
the contract's messages as the nodes build them, nothing for messages without one."""

from __future__ import annotations

import struct

import pytest

from experiments.log_time import STAMPED_TYPES, sample_stamp_ns
from heli_contract.diagnostics import encode_status
from heli_nodes.messages import make_diagnostic_array, make_float_array, make_joint_state
from node_runtime.embedded.messages import get_message
from node_runtime.embedded.serialization import serialize

NS = 12_345_678_901


def test_the_contract_messages_give_their_sample_stamps():
    clock = get_message("rosgraph_msgs/msg/Clock")()
    clock.clock.sec, clock.clock.nanosec = divmod(NS, 1_000_000_000)
    status = encode_status({"solver_status": "ok"}, "epsac_controller")
    cases = {
        "sensor_msgs/msg/JointState": make_joint_state(NS, [0.1, 0.2], [0.0, 0.0]),
        "diagnostic_msgs/msg/DiagnosticArray": make_diagnostic_array(NS, [status]),
        "rosgraph_msgs/msg/Clock": clock,
        "std_msgs/msg/Float64MultiArray": make_float_array(NS, [1.0, 2.0]),
    }
    assert set(cases) == STAMPED_TYPES
    for msgtype, msg in cases.items():
        assert sample_stamp_ns(msgtype, serialize(msg)) == NS, msgtype


@pytest.mark.parametrize(("msgtype", "data"), [
    ("std_msgs/msg/Float64MultiArray", serialize(make_float_array(None, [1.0, 2.0]))),
    ("std_msgs/msg/String", serialize(get_message("std_msgs/msg/String")(data="x" * 40))),
    ("sensor_msgs/msg/JointState", b"\x00\x01\x00\x00"),  # too short
    ("rosgraph_msgs/msg/Clock", b"\x00\x01\x00\x00" + struct.pack("<iI", -1, 0)),
])
def test_messages_without_a_stamp_give_none(msgtype, data):
    assert sample_stamp_ns(msgtype, data) is None


def test_a_label_that_is_no_stamp_gives_none():
    msg = make_float_array(NS, [1.0, 2.0])
    msg.layout.dim[0].label = "stamp_ns=12x"
    assert sample_stamp_ns("std_msgs/msg/Float64MultiArray", serialize(msg)) is None
    msg.layout.dim[0].label = "rows"
    assert sample_stamp_ns("std_msgs/msg/Float64MultiArray", serialize(msg)) is None
