"""recorder_node, a real process on loopback, recording what the test process publishes at
about 100 Hz: the bag holds exactly what was sent, logged at the sample stamps, opens in
rosbags and mcap-ros2-support and feeds the metrics; SIGKILL loses at most the last
flush interval (measured in stamps) and `heli-experiments bag reindex` repairs the bag;
run.yaml follows the nodes' parameters, a `ros2z param set` included."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import yaml

from heli_contract.diagnostics import encode_status
from heli_contract.topics import CONTROL_QOS, TOPICS, bag_name
from heli_nodes.messages import make_diagnostic_array, make_float_array, make_joint_state
from heli_nodes.qos import qos_profile
from heli_sim.node_parameters import DEFAULT_PARAMETERS
from node_runtime.embedded.messages import get_message
from node_runtime.embedded.serialization import serialize

CLI = [sys.executable, "-m", "experiments.cli"]
TS_NS = 10_000_000


def _publishers(node: Any, topics: list[str]) -> dict[str, Any]:
    """Reliable publishers, clock's too: a best-effort clock may lose messages on a busy
    machine, and the test counts every message (the recorder's best-effort clock
    subscription takes a reliable publisher's messages as well)."""
    return {t: node.create_publisher(get_message(TOPICS[t].type), t, qos_profile(CONTROL_QOS))
            for t in topics}


def _sample(k: int) -> dict[str, Any]:
    """Every contract message of sample ``k``, stamped ``t_k``."""
    ns = k * TS_NS
    clock = get_message("rosgraph_msgs/msg/Clock")()
    clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
    status = encode_status({"solver_status": "ok", "requested_v_mp": 1.0 + k,
                            "requested_v_my": -1.0, "solve_time_s": 1e-5}, "test_controller")
    return {"clock": clock,
            "setpoint": make_joint_state(ns, [0.2 if k >= 50 else 0.0, 0.0]),
            "disturbance": make_float_array(ns, [0.0, 0.01 * (k % 7)]),
            "joint_states": make_joint_state(ns, [0.001 * k, -0.002 * k], [0.1, 0.2]),
            "motor_voltages": make_float_array(ns, [1.0 + k, -1.0]),
            "diagnostics": make_diagnostic_array(ns, [status])}


def _publish(live: Any, pubs: dict[str, Any], samples: range) -> dict[str, list[bytes]]:
    """Publish ``samples`` at about 100 Hz (spinning in between); the bytes sent per bag
    topic."""
    sent: dict[str, list[bytes]] = defaultdict(list)
    start = time.monotonic()
    for i, k in enumerate(samples):
        for topic, msg in _sample(k).items():
            if topic in pubs:
                pubs[topic].publish(msg)
                sent[bag_name(topic)].append(serialize(msg))
        live.spin_for(max(0.0, start + (i + 1) * 0.01 - time.monotonic()))
    return sent


def _on_file(bag: Path, scratch: Path, read: Any) -> dict[str, list[tuple[int, bytes]]]:
    """What the recorder's MCAP file holds now (a copy of it, reindexed: the running
    recorder's file is left alone)."""
    import shutil

    from experiments.bag_reindex import reindex_bag

    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir(parents=True)
    shutil.copy(bag / f"{bag.name}.mcap", scratch / f"{bag.name}.mcap")
    reindex_bag(scratch)
    return read(scratch)


def _start(procs: Any, live: Any, bag: Path, topics: list[str], *args: str) -> tuple[Any, Any]:
    """A recorder process and the test's publishers, matched with its subscriptions."""
    rec = procs.run("experiments", "recorder_node", "--ros-args", "-p", f"output:={bag}",
                    *args)
    rec.wait_for(r"recording \d+ topics to", timeout=30)
    pubs = _publishers(live.node("publisher"), topics)
    live.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 20,
                    "the recorder's subscriptions")
    return rec, pubs


def test_the_bag_holds_what_was_published_and_sigint_finishes_it(procs, live, tmp_path,
                                                                 bag_messages):
    bag = tmp_path / "graph_run"
    rec, pubs = _start(procs, live, bag, list(TOPICS))
    sent = _publish(live, pubs, range(150))
    live.nodes[-1].declare_parameter("done", True)  # a parameter event, recorded too
    # SIGINT finishes the bag with what the recorder has received: wait until the file
    # shows it has everything (a busy machine may have it lag behind the publisher)

    def on_file() -> bool:
        held = _on_file(bag, tmp_path / "copy", bag_messages)
        return len(held.get("/joint_states", [])) == 150 and "/parameter_events" in held

    live.spin_until(on_file, 60, "every joint_states and the parameter event in the file")
    assert rec.stop(signal.SIGINT, timeout=30) == 0
    rec.wait_for(r"finished .*graph_run: \d+ messages")
    assert sorted(p.name for p in bag.iterdir()) == ["graph_run.mcap", "metadata.yaml",
                                                     "run.yaml"]
    recorded = bag_messages(bag)
    for topic, payloads in sent.items():
        assert [d for _, d in recorded[topic]] == payloads, topic
        assert [t for t, _ in recorded[topic]] == [k * TS_NS for k in range(150)], topic
    assert "/parameter_events" in recorded
    # the other reader: mcap-ros2-support decodes every message
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with (bag / "graph_run.mcap").open("rb") as f:
        decoded = [(ch.topic, ros) for _, ch, _, ros in make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    positions = [list(ros.position) for topic, ros in decoded if topic == "/joint_states"]
    assert positions == [[0.001 * k, -0.002 * k] for k in range(150)]
    metrics = subprocess.run([*CLI, "metrics", str(bag)], capture_output=True, text=True,
                             timeout=120, check=False)
    assert metrics.returncode == 0, metrics.stderr
    assert "graph_run" in metrics.stdout


def test_sigkill_loses_at_most_the_last_flush_interval_and_reindex_repairs(procs, live,
                                                                           tmp_path,
                                                                           bag_messages):
    bag = tmp_path / "killed"
    flush = 0.5
    rec, pubs = _start(procs, live, bag, ["clock", "setpoint", "joint_states",
                                          "motor_voltages"], "-p", f"flush_interval:={flush}")
    sent = _publish(live, pubs, range(200))  # 2 s of stamps
    # The bound holds for a recorder that keeps up with the publisher: go on publishing
    # until the file shows it does (its last stamp within 0.75 s of the last one sent),
    # then 0.5 s more, and kill it while those are in its open chunk.
    k = 200

    def caught_up() -> bool:
        nonlocal k
        extra = _publish(live, pubs, range(k, k + 25))
        for topic, payloads in extra.items():
            sent[topic].extend(payloads)
        k += 25
        js = _on_file(bag, tmp_path / "copy", bag_messages).get("/joint_states", [])
        return bool(js) and js[-1][0] >= (k - 1 - 75) * TS_NS

    live.spin_until(caught_up, 60, "the recorder keeping up")
    for topic, payloads in _publish(live, pubs, range(k, k + 50)).items():
        sent[topic].extend(payloads)
    total = k + 50
    rec.kill()  # SIGKILL while the messages of the last moments are in the open chunk
    refused = subprocess.run([*CLI, "metrics", str(bag)], capture_output=True, text=True,
                             timeout=120, check=False)
    assert refused.returncode == 1
    assert f"make it whole with `heli-experiments bag reindex {bag}`" in refused.stderr
    repaired = subprocess.run([*CLI, "bag", "reindex", str(bag)], capture_output=True,
                              text=True, timeout=120, check=False)
    assert repaired.returncode == 0, repaired.stderr
    recorded = bag_messages(bag)
    stamps = [t for t, _ in recorded["/joint_states"]]
    kept = len(stamps)
    assert [d for _, d in recorded["/joint_states"]] == sent["/joint_states"][:kept]  # a prefix
    last_sent = (total - 1) * TS_NS
    window = (last_sent - (stamps[-1] if stamps else -TS_NS)) / 1e9
    print(f"\nSIGKILL: {total - kept} of {total} joint_states lost, the last {window:.2f} s of"
          f" stamps ({repaired.stdout.strip()})")
    in_last = sum(j * TS_NS > last_sent - (1.0 + flush) * 1e9 for j in range(total))
    assert total - kept <= in_last  # no more than the last 1 s + one flush interval
    metrics = subprocess.run([*CLI, "metrics", str(bag)], capture_output=True, text=True,
                             timeout=120, check=False)
    assert metrics.returncode == 0, metrics.stderr


def test_a_stamp_beyond_a_bags_log_time_is_logged_at_the_clock_and_recording_goes_on(
        procs, live, tmp_path, bag_messages):
    bag = tmp_path / "huge_stamp"
    rec, pubs = _start(procs, live, bag, ["clock", "joint_states", "motor_voltages"])
    sent = _publish(live, pubs, range(50))
    huge = make_float_array(0, [1.0, 2.0])
    huge.layout.dim[0].label = f"stamp_ns={10**30}"  # digits, but no int64 ns
    pubs["motor_voltages"].publish(huge)
    for topic, payloads in _publish(live, pubs, range(50, 100)).items():
        sent[topic].extend(payloads)

    def on_file() -> bool:
        return len(_on_file(bag, tmp_path / "copy", bag_messages).get("/joint_states", [])) \
            == 100

    live.spin_until(on_file, 60, "every joint_states in the file")
    assert rec.stop(signal.SIGINT, timeout=30) == 0
    rec.wait_for(r"finished .*huge_stamp: \d+ messages")
    recorded = bag_messages(bag)
    assert [d for _, d in recorded["/joint_states"]] == sent["/joint_states"]
    voltages = recorded["/motor_voltages"]
    assert len(voltages) == 101
    (logged,) = [t for t, d in voltages if d == serialize(huge)]
    # Logged at the latest clock the recorder had when it came: clock and motor_voltages
    # are separate topics with no order between them, so clock 49 or a neighbour: a
    # published clock, never the message's own stamp.
    assert logged % TS_NS == 0 and 0 <= logged <= 99 * TS_NS, logged


def _run_yaml(bag: Path) -> dict[str, Any]:
    try:
        return yaml.safe_load((bag / "run.yaml").read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}


def test_run_yaml_is_made_from_the_nodes_parameters_and_follows_a_change(procs, live,
                                                                         tmp_path):
    ctrl = live.node("fake_epsac")
    for name, value in (("strategy", "solidary"), ("constraints", "clipping"),
                        ("N2", [10, 10]), ("mode", "lockstep")):
        ctrl.declare_parameter(name, value)
    sim = live.node("fake_sim")
    for name, value in DEFAULT_PARAMETERS.items():
        sim.declare_parameter(name, value)
    bag = tmp_path / "params"
    rec = procs.run("experiments", "recorder_node", "--ros-args", "-p", f"output:={bag}",
                    "-p", "scenario:=exp2_constrained", "-p", "discovery_period:=0.2")
    rec.wait_for(r"recording \d+ topics", timeout=30)
    live.spin_until(lambda: _run_yaml(bag).get("controller") and _run_yaml(bag).get("plant"),
                    30, "run.yaml with the controller and the plant")
    doc = _run_yaml(bag)
    assert doc["format"] == "heli-experiments/run/1" and doc["run"] == "params"
    assert doc["graph"]["controller"] == "/fake_epsac"
    assert doc["graph"]["simulator"] == "/fake_sim"
    declared = doc["graph"]["nodes"]["/fake_epsac"]
    assert {k: declared[k] for k in ("strategy", "constraints", "N2", "mode")} == {
        "strategy": "solidary", "constraints": "clipping", "N2": [10, 10], "mode": "lockstep"}
    assert doc["controller"]["type"] == "epsac"
    assert doc["controller"]["config"]["strategy"] == "solidary"
    assert doc["controller_name"] == "solidary-clipping"  # exp2's controller with that config
    assert doc["scenario_name"] == "exp2_constrained"
    assert doc["plant"]["parameter_set"] == "identified"
    assert doc["parameter_changes"] == []
    setter = procs.spawn("-m", "node_runtime.cli", "param", "set", "/fake_epsac", "strategy",
                         "selfish")
    live.spin_until(lambda: setter.popen.poll() is not None, 30, "ros2z param set")
    assert setter.popen.returncode == 0, setter.lines
    live.spin_until(lambda: _run_yaml(bag).get("parameter_changes"), 30,
                    "run.yaml with the change")
    doc = _run_yaml(bag)
    [change] = doc["parameter_changes"]
    assert change["kind"] == "parameters" and change["node"] == "/fake_epsac"
    assert change["values"] == {"strategy": "selfish"}
    assert doc["graph"]["nodes"]["/fake_epsac"]["strategy"] == "selfish"
    assert doc["controller"]["config"]["strategy"] == "solidary"  # the run's start
    assert rec.stop(signal.SIGINT, timeout=30) == 0
    assert _run_yaml(bag)["parameter_changes"] == doc["parameter_changes"]
