"""heli_nodes.messages: the contract's messages to and from arrays, stamps, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_nodes.messages import (
    STAMP_LABEL_PREFIX,
    MessageError,
    make_float_array,
    make_joint_state,
    read_float_array,
    read_joint_state,
    stamp_label,
)
from node_runtime.embedded.serialization import deserialize, serialize


def test_joint_state_round_trip_through_cdr():
    msg = make_joint_state(12_340_000_000, [0.1, -0.2], [0.3, 0.4])
    back = deserialize(type(msg), serialize(msg))
    sample = read_joint_state(back)
    assert sample.stamp_ns == 12_340_000_000
    np.testing.assert_array_equal(sample.position, [0.1, -0.2])
    np.testing.assert_array_equal(sample.velocity, [0.3, 0.4])


def test_setpoint_needs_no_velocity():
    sample = read_joint_state(make_joint_state(0, [0.5, 0.6]), velocity=False)
    assert sample.velocity is None
    with pytest.raises(MessageError, match="velocity: expected 2 values, got 0"):
        read_joint_state(make_joint_state(0, [0.5, 0.6]))


def test_float_array_carries_its_stamp_in_the_layout_label():
    msg = make_float_array(10_000_000, [18.0, -7.5])
    assert msg.layout.dim[0].label == f"{STAMP_LABEL_PREFIX}10000000" == stamp_label(10**7)
    assert (msg.layout.dim[0].size, msg.layout.dim[0].stride, msg.layout.data_offset) == (2, 2, 0)
    back = deserialize(type(msg), serialize(msg))
    sample = read_float_array(back)
    assert sample.stamp_ns == 10_000_000
    np.testing.assert_array_equal(sample.values, [18.0, -7.5])
    unstamped = read_float_array(make_float_array(None, [1.0, 2.0]))
    assert unstamped.stamp_ns is None and list(make_float_array(None, [1, 2]).layout.dim) == []


@pytest.mark.parametrize(("change", "reason"), [
    (lambda m: setattr(m, "name", ["yaw", "pitch"]), r"name: expected \['pitch', 'yaw'\]"),
    (lambda m: setattr(m, "name", ["pitch"]), "name: expected"),
    (lambda m: setattr(m, "position", [0.1]), "position: expected 2 values, got 1"),
    (lambda m: setattr(m, "position", [0.1, 0.2, 0.3]), "position: expected 2 values, got 3"),
    (lambda m: setattr(m, "position", [math.nan, 0.0]), "position: values must be finite"),
    (lambda m: setattr(m, "velocity", [0.0, math.inf]), "velocity: values must be finite"),
])
def test_malformed_joint_states_are_refused_naming_the_field(change, reason):
    msg = make_joint_state(0, [0.0, 0.0], [0.0, 0.0])
    change(msg)
    with pytest.raises(MessageError, match=reason):
        read_joint_state(msg)


@pytest.mark.parametrize(("data", "label", "reason"), [
    ([1.0], None, "data: expected 2 values, got 1"),
    ([1.0, 2.0, 3.0], None, "data: expected 2 values, got 3"),
    ([math.nan, 1.0], None, "data: values must be finite"),
    ([1.0, -math.inf], None, "data: values must be finite"),
    ([1.0, 2.0], "stamp_ns=abc", "is not an integer"),
    ([1.0, 2.0], "stamp_ns=-5", "must not be negative"),
])
def test_malformed_float_arrays_are_refused_naming_the_field(data, label, reason):
    msg = make_float_array(0 if label else None, [0.0, 0.0])
    msg.data = data
    if label:
        msg.layout.dim[0].label = label
    with pytest.raises(MessageError, match=reason):
        read_float_array(msg)


def test_a_foreign_layout_label_is_no_stamp():
    msg = make_float_array(5, [1.0, 2.0])
    msg.layout.dim[0].label = "voltages"
    assert read_float_array(msg).stamp_ns is None


def test_diagnostic_array_from_status_fields_round_trips():
    from heli_contract.diagnostics import encode_status, status_numbers
    from heli_nodes.messages import make_diagnostic_array

    fields = encode_status({"solver_status": "solved", "requested_v_mp": 18.25,
                            "requested_v_my": -7.5, "solve_time_s": 2e-5, "fallbacks": 1},
                           "epsac")
    msg = make_diagnostic_array(20_000_000, [fields])
    back = deserialize(type(msg), serialize(msg))
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (0, 20_000_000)
    (status,) = back.status
    assert status.level == bytes([1]) and status.name == "epsac"
    assert status.message == "solved" and status.hardware_id == fields.hardware_id
    values = [(kv.key, kv.value) for kv in status.values]
    assert values == list(fields.values)
    assert status_numbers(values) == {"requested_v_mp": 18.25, "requested_v_my": -7.5,
                                      "solve_time_s": 2e-5}


def test_parameter_specs_follow_the_table():
    from heli_contract.parameters import ParameterInfo, defaults, parameter_map
    from heli_nodes.parameters import parameter_specs

    table = (ParameterInfo("gain", 2.0, "a gain, V/rad", range=(0.0, 10.0)),
             ParameterInfo("mode", "lockstep", "lockstep | realtime", read_only=True))
    specs = parameter_specs(table)
    assert [(s.name, s.default, s.range, s.read_only) for s in specs] == [
        ("gain", 2.0, (0.0, 10.0), False), ("mode", "lockstep", None, True)]
    assert defaults(table) == {"gain": 2.0, "mode": "lockstep"}
    with pytest.raises(ValueError, match="gain: parameter listed twice"):
        parameter_map(table + table[:1])


def test_qos_profiles_of_the_contract():
    import node_runtime as rt
    from heli_contract.topics import CLOCK_QOS, CONTROL_QOS
    from heli_nodes.qos import qos_profile

    control = qos_profile(CONTROL_QOS)
    assert control.depth == CONTROL_QOS.depth
    assert control.reliability == rt.ReliabilityPolicy.RELIABLE
    assert control.durability == rt.DurabilityPolicy.VOLATILE
    assert qos_profile(CLOCK_QOS).reliability == rt.ReliabilityPolicy.BEST_EFFORT


def test_reused_messages_equal_fresh_ones_sample_after_sample():
    """Each ``Reused*`` call gives the message its ``make_*`` function would build,
    whatever the previous call was (one object, updated in place or rebuilt)."""
    from heli_contract.diagnostics import encode_status
    from heli_nodes.messages import (
        ReusedDiagnosticArray,
        ReusedFloatArray,
        ReusedJointState,
        make_diagnostic_array,
    )

    joint, floats, diag = ReusedJointState(), ReusedFloatArray(), ReusedDiagnosticArray()
    calls = [(10, [0.1, 0.2], [0.3, 0.4]), (20, [-0.5, 0.6], [0.7, -0.8]),
             (30, [1.0, 2.0], None), (40, [3.0, 4.0], None), (50, [0.0, 0.1], [0.2, 0.3])]
    for ns, position, velocity in calls:
        msg = joint(ns, position, velocity)
        assert msg == make_joint_state(ns, position, velocity)
        assert serialize(msg) == serialize(make_joint_state(ns, position, velocity))
    for ns, values in [(10, [1.0, 2.0]), (20, [3.0, -4.0]), (None, [5.0, 6.0]),
                       (30, [7.0, 8.0])]:
        assert floats(ns, values) == make_float_array(ns, values)
    first = {"solver_status": "solved", "requested_v_mp": 18.25, "fallbacks": 0}
    steps = [(10, first, "epsac"),
             (20, {**first, "requested_v_mp": -1.5, "fallbacks": 2}, "epsac"),  # WARN
             (30, {**first, "solver_status": "clipped"}, "epsac"),
             (40, {"fallbacks": 0, "solver_status": "solved", "requested_v_mp": 1.0},
              "epsac"),                                                  # keys reordered
             (50, {**first, "extra": 1}, "epsac"),                       # one key more
             (60, first, "lqr")]                                         # another name
    held = []
    for ns, diagnostics, node in steps:
        fields = encode_status(diagnostics, node)
        msg = diag(ns, fields)
        fresh = make_diagnostic_array(ns, [fields])
        assert msg == fresh and serialize(msg) == serialize(fresh)
        held.append(serialize(msg))
    assert len(set(held)) == len(steps)


def test_a_reused_diagnostics_encoding_equals_a_fresh_status_sample_after_sample():
    """``ReusedDiagnosticArray.encode`` gives the message of ``encode_status`` however the
    values move: equal ones kept, changed ones formatted again, including values that are
    equal but read differently (0.0 and -0.0, 1 and True), NaN, numpy and None values,
    a warning, and changes of keys or node name."""
    import math

    import numpy as np

    from heli_contract.diagnostics import encode_status
    from heli_nodes.messages import ReusedDiagnosticArray, make_diagnostic_array

    base = {"solver_status": "solved", "v": 18.25, "z": 0.0, "flag": 1, "step": 7,
            "fallbacks": 0, "arr": np.array([1.0, 2.0]), "none": None}
    steps = [
        (10, base, "epsac", ""),
        (20, base, "epsac", ""),                                          # all equal
        (30, {**base, "z": -0.0, "flag": True}, "epsac", ""),              # equal, other text
        (40, {**base, "v": math.nan, "flag": False}, "epsac", ""),
        (50, {**base, "v": math.nan, "arr": np.array([3.0, 2.0])}, "epsac", "dropped"),
        (60, {**base, "fallbacks": 2, "step": 8, "none": 1.5}, "epsac", ""),  # WARN
        (70, {**base, "solver_status": "clipped", "z": np.float64(0.5)}, "epsac", ""),
        (80, {"step": 9, **base}, "epsac", ""),                            # keys reordered
        (90, base, "lqr", ""),                                            # another name
        (100, base, "lqr", ""),
    ]
    reused = ReusedDiagnosticArray()
    for ns, diagnostics, node, warning in steps:
        msg = reused.encode(ns, diagnostics, node, warning)
        fresh = make_diagnostic_array(ns, [encode_status(diagnostics, node, warning)])
        assert msg == fresh and serialize(msg) == serialize(fresh), ns
    fields = encode_status({**base, "v": 1.0}, "lqr")          # a call by fields between
    assert reused(110, fields) == make_diagnostic_array(110, [fields])
    msg = reused.encode(120, base, "lqr")
    assert msg == make_diagnostic_array(120, [encode_status(base, "lqr")])

