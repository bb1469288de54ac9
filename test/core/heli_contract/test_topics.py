"""The graph contract as data: relative names, bag names, QoS, units."""

from __future__ import annotations

import re

from heli_contract.topics import (
    BAG_TOPIC_TYPES,
    CLOCK,
    CLOCK_QOS,
    CONTROL_QOS,
    DISTURBANCE,
    JOINT_NAMES,
    JOINT_STATES,
    LOOKAHEAD_QOS,
    SETPOINT,
    TOPICS,
    bag_name,
)

#: A relative ROS 2 topic name (no leading slash, no ~, tokens of [A-Za-z0-9_]).
RELATIVE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$")
UNITS = {"", "rad", "rad/s", "V", "N·m", "s"}


def test_names_are_relative_and_bags_resolve_them_in_the_root_namespace() -> None:
    assert list(TOPICS) == ["joint_states", "motor_voltages", "setpoint", "disturbance",
                            "diagnostics", "clock"]
    for name, topic in TOPICS.items():
        assert topic.name == name and RELATIVE_NAME.match(name), name
        assert topic.bag_name == bag_name(name) == "/" + name
        assert re.match(r"^\w+/msg/\w+$", topic.type), topic.type
    assert list(BAG_TOPIC_TYPES) == ["/" + n for n in TOPICS]
    assert BAG_TOPIC_TYPES["/joint_states"] == "sensor_msgs/msg/JointState"


def test_qos_is_reliable_volatile_keep_last_except_the_clock() -> None:
    assert (CONTROL_QOS.reliability, CONTROL_QOS.durability, CONTROL_QOS.history,
            CONTROL_QOS.depth) == ("reliable", "volatile", "keep_last", 10)
    assert (CLOCK_QOS.reliability, CLOCK_QOS.durability, CLOCK_QOS.depth) == (
        "best_effort", "volatile", 1)
    assert CLOCK.qos is CLOCK_QOS
    assert all(t.qos is CONTROL_QOS for t in TOPICS.values()
               if t not in (CLOCK, SETPOINT, DISTURBANCE))
    # The scenario's topics keep 100 samples (lockstep lookahead), otherwise the same.
    assert SETPOINT.qos is DISTURBANCE.qos is LOOKAHEAD_QOS
    assert (LOOKAHEAD_QOS.reliability, LOOKAHEAD_QOS.durability, LOOKAHEAD_QOS.history,
            LOOKAHEAD_QOS.depth) == ("reliable", "volatile", "keep_last", 100)


def test_fields_have_si_units_and_two_vectors_name_their_entries() -> None:
    for topic in TOPICS.values():
        assert topic.fields, topic.name
        for field in topic.fields:
            assert field.unit in UNITS, (topic.name, field)
    position = {f.name: f for f in JOINT_STATES.fields}
    assert position["name"].entries == JOINT_NAMES == ("pitch", "yaw")
    assert (position["position"].unit, position["velocity"].unit) == ("rad", "rad/s")
    assert {f.name: f.unit for f in TOPICS["motor_voltages"].fields} == {"data": "V"}
    assert {f.name: f.unit for f in TOPICS["disturbance"].fields} == {"data": "N·m"}
