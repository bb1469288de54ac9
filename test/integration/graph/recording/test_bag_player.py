"""bag_player, a real process on loopback, playing an in-process bag (the smoke scenario's
LQR run) to the test process: every message in order with its recorded bytes and clock;
topic selection, remapping and the start offset; lockstep waits for each answer."""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path
from typing import Any

from heli_contract.topics import CLOCK_QOS, CONTROL_QOS, TOPICS
from heli_nodes.messages import make_float_array, read_float_array, read_joint_state
from heli_nodes.qos import qos_profile
from node_runtime.embedded.messages import get_message


def _listen(node: Any, topics: dict[str, str]) -> dict[str, list[bytes]]:
    """Raw subscriptions on ``{topic: type}``; what each receives, in order."""
    got: dict[str, list[bytes]] = defaultdict(list)
    for topic, msgtype in topics.items():
        qos = qos_profile(CLOCK_QOS if topic == "clock" else CONTROL_QOS)
        qos.depth = 10_000
        node.create_subscription(get_message(msgtype), topic,
                                 lambda data, t=topic: got[t].append(data), qos, raw=True)
    return got


def _play(procs: Any, live: Any, bag: Path, *params: str) -> Any:
    """Start the player (waiting for one subscriber per topic) and spin until it ends."""
    args = [a for p in ("wait_for_subscribers:=1", *params) for a in ("-p", p)]
    player = procs.run("experiments", "bag_player", "--ros-args", "-p", f"bag:={bag}", *args)
    try:
        live.spin_until(lambda: player.popen.poll() is not None, 120, "the player's end")
    except AssertionError as err:
        raise AssertionError(f"{err}; its output:\n" + "\n".join(player.lines)) from None
    live.spin_for(0.2)
    assert player.popen.returncode == 0, "\n".join(player.lines)
    return player


def test_every_message_in_order_with_its_recorded_bytes_and_clock(procs, live, smoke_bag,
                                                                 bag_messages):
    recorded = bag_messages(smoke_bag)
    got = _listen(live.node("listener"), {t: TOPICS[t].type for t in TOPICS})
    player = _play(procs, live, smoke_bag, "rate:=8.0")
    for name in TOPICS:
        assert got[name] == [d for _, d in recorded["/" + name]], name
    player.wait_for(rf"played {sum(len(v) for k, v in recorded.items() if k != '/clock')}"
                    " messages")


def test_topic_selection_remap_and_start_offset(procs, live, smoke_bag, bag_messages):
    recorded = bag_messages(smoke_bag)
    got = _listen(live.node("listener"), {
        "replay/joint_states": TOPICS["joint_states"].type,
        "joint_states": TOPICS["joint_states"].type, "setpoint": TOPICS["setpoint"].type,
        "motor_voltages": TOPICS["motor_voltages"].type, "clock": TOPICS["clock"].type})
    _play(procs, live, smoke_bag, "rate:=8.0", "topics:=[joint_states, /setpoint]",
          "remap:=[joint_states:=replay/joint_states]", "start_offset:=1.5")
    start = 1_500_000_000
    assert got["replay/joint_states"] == [d for t, d in recorded["/joint_states"] if t >= start]
    assert got["setpoint"] == [d for t, d in recorded["/setpoint"] if t >= start]
    assert got["joint_states"] == [] and got["motor_voltages"] == []
    clock = get_message("rosgraph_msgs/msg/Clock")
    from node_runtime.embedded.serialization import deserialize

    stamps = [deserialize(clock, d).clock for d in got["clock"]]
    assert [s.sec * 1_000_000_000 + s.nanosec for s in stamps] == sorted(
        {t for topic in ("/joint_states", "/setpoint") for t, _ in recorded[topic] if t >= start})


def test_lockstep_publishes_each_sample_only_after_the_answer_to_the_last(procs, live,
                                                                          smoke_bag,
                                                                          bag_messages):
    recorded = bag_messages(smoke_bag)
    node = live.node("controller")
    answers = node.create_publisher(get_message(TOPICS["motor_voltages"].type),
                                    "motor_voltages", qos_profile(CONTROL_QOS))
    states: list[tuple[int, int]] = []  # (stamp, answers sent before it arrived)
    setpoints: dict[int, Any] = {}
    answered: list[int] = []
    pending: set[int] = set()

    def answer_ready() -> None:
        for ns in sorted(pending & set(setpoints)):  # a state and its setpoint: answer
            pending.discard(ns)
            answers.publish(make_float_array(ns, [1.0, 2.0]))
            answered.append(ns)

    def on_state(msg: Any) -> None:
        ns = read_joint_state(msg).stamp_ns
        states.append((ns, len(answered)))
        if ns not in answered:
            pending.add(ns)
        answer_ready()

    def on_setpoint(msg: Any) -> None:
        sample = read_joint_state(msg, velocity=False)
        setpoints[sample.stamp_ns] = sample.position
        answer_ready()

    qos = qos_profile(CONTROL_QOS)
    node.create_subscription(get_message(TOPICS["joint_states"].type), "joint_states",
                             on_state, qos)
    node.create_subscription(get_message(TOPICS["setpoint"].type), "setpoint", on_setpoint,
                             qos)
    stray = _listen(node, {t: TOPICS[t].type for t in ("motor_voltages", "diagnostics",
                                                         "disturbance", "clock")})
    player = _play(procs, live, smoke_bag, "mode:=lockstep", "lockstep_resend:=10.0",
                   "lockstep_timeout:=60.0")
    expected = [t for t, _ in recorded["/joint_states"]]
    firsts = [(ns, before) for i, (ns, before) in enumerate(states)
              if ns not in {s for s, _ in states[:i]}]
    assert [ns for ns, _ in firsts] == expected
    assert all(before == k for k, (_, before) in enumerate(firsts))  # k answers, then state k
    assert sorted(setpoints) == expected  # a setpoint stamped with every sample
    assert answered == expected
    assert all(read_float_array_stamp(d) in set(expected) for d in stray["motor_voltages"])
    assert stray["diagnostics"] == []  # the recorded controller's outputs are not played
    assert [read_float_array_stamp(d) for d in stray["disturbance"]] == expected
    assert len(stray["clock"]) == len(expected)
    line = player.wait_for(r"\d+ samples, \d+ answered")[0]
    samples, done = map(int, re.search(r"(\d+) samples, (\d+) answered", line).groups())
    assert samples == done == len(expected)


def read_float_array_stamp(data: bytes) -> int | None:
    from node_runtime.embedded.serialization import deserialize

    return read_float_array(deserialize(get_message(TOPICS["motor_voltages"].type),
                                        data)).stamp_ns
