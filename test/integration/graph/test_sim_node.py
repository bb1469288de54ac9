"""heli_sim_node as a process (``ros2z run heli_sim heli_sim_node``), with this test
process as its controller and scenario: an embedded-runtime node on the module's router
(the real middleware), publishing stamped commands and disturbances and collecting
``joint_states``, ``clock`` and ``diagnostics`` (docs/graph.md).

Every wait is bounded; nothing asserts a duration (figures are printed)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from heli_nodes.messages import (
    make_float_array,
    read_joint_state,
    stamp_ns,
)
from heli_sim import HeliPlant, PlantConfig, parameter_set, trim

TS_NS = 10_000_000
SIM = "/heli_sim"


class Peer:
    """The controller and scenario side of the loop, in this process."""

    def __init__(self, harness: Any, monkeypatch: pytest.MonkeyPatch) -> None:
        import node_runtime.embedded as rt
        from node_runtime.msg import Clock, DiagnosticArray, Float64MultiArray, JointState

        for key in ("ZENOH_SESSION_CONFIG_URI", "ZENOH_ROUTER_CHECK_ATTEMPTS"):
            monkeypatch.setenv(key, harness.env[key])
        monkeypatch.delenv("ZENOH_CONFIG_OVERRIDE", raising=False)
        self.context = rt.Context()
        self.context.init(["peer"], domain_id=harness.domain_id, install_signal_handlers=False)
        self.node = rt.Node("sim_test_peer", context=self.context)
        self.executor = rt.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.states: list[tuple[float, Any]] = []  # (wall time received, JointSample)
        self.clock_ns: list[int] = []
        self.diagnostics: list[dict[str, str]] = []
        self.levels: list[int] = []
        self.on_state: Callable[[Any], None] | None = None
        self.command_pub = self.node.create_publisher(Float64MultiArray, "motor_voltages", 10)
        self.disturbance_pub = self.node.create_publisher(Float64MultiArray, "disturbance", 10)
        self.node.create_subscription(JointState, "joint_states", self._state, 10)
        self.node.create_subscription(Clock, "clock", self._clock, 10)
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._diagnostics, 10)

    def _state(self, msg: Any) -> None:
        sample = read_joint_state(msg)
        self.states.append((time.monotonic(), sample))
        if self.on_state is not None:
            self.on_state(sample)

    def _clock(self, msg: Any) -> None:
        self.clock_ns.append(stamp_ns(msg.clock))

    def _diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.name == "heli_sim":
                self.diagnostics.append({kv.key: kv.value for kv in status.values})
                self.levels.append(status.level[0])

    def command(self, k: int | None, values: Any) -> None:
        self.command_pub.publish(make_float_array(None if k is None else k * TS_NS, values))

    def disturbance(self, k: int | None, values: Any) -> None:
        self.disturbance_pub.publish(make_float_array(None if k is None else k * TS_NS, values))

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"not within {timeout} s: {what}; last diagnostics "
                                     f"{self.diagnostics[-1:]}")
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_sim(self, timeout: float = 30.0) -> None:
        """Until the simulator subscribes to commands and disturbances."""
        self.spin_until(lambda: self.command_pub.get_subscription_count() > 0
                        and self.disturbance_pub.get_subscription_count() > 0,
                        timeout, "heli_sim_node subscribing to motor_voltages, disturbance")

    def fresh_diagnostics(self, predicate: Callable[[dict[str, str]], bool], timeout: float,
                          what: str) -> dict[str, str]:
        """The first diagnostics received from now on that satisfy ``predicate``."""
        start = len(self.diagnostics)
        found: list[dict[str, str]] = []

        def seen() -> bool:
            found[:] = [d for d in self.diagnostics[start:] if predicate(d)]
            return bool(found)

        self.spin_until(seen, timeout, what)
        return found[0]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def peer(procs: Any, monkeypatch: pytest.MonkeyPatch) -> Iterator[Peer]:
    p = Peer(procs, monkeypatch)
    try:
        yield p
    finally:
        p.close()


def start_sim(procs: Any, *params: str) -> Any:
    args = ["--ros-args", "-p", "startup_timeout:=60.0"]
    for p in params:
        args += ["-p", p]
    return procs.run("heli_sim", "heli_sim_node", *args)


def num(d: dict[str, str], key: str) -> float:
    return float(d[key])


def latency_text(d: dict[str, str]) -> str:
    """The simulator's reported state->command latency, for the printed figures."""
    return (f"latency p50 {num(d, 'latency_p50_s') * 1e3:.3f} ms, p99 "
            f"{num(d, 'latency_p99_s') * 1e3:.3f} ms")


def test_help_lists_the_parameters_and_exits_0(procs: Any) -> None:
    proc = procs.run("heli_sim", "heli_sim_node", "--help")
    assert proc.popen.wait(30) == 0
    proc.stop()
    text = "\n".join(proc.lines)
    for name in ("parameter_set", "mode", "lockstep_timeout", "lockstep_resend",
                 "watchdog_timeout", "safe_voltages", "publish_clock", "startup_timeout"):
        assert f"\n  {name} " in text, name
    assert "read-only" in text


def test_a_refused_parameter_stops_the_start_naming_it(procs: Any) -> None:
    proc = procs.run("heli_sim", "heli_sim_node", "--ros-args", "-p", "mode:=fast")
    assert proc.popen.wait(30) == 1
    proc.stop()
    assert proc.lines[-1] == ("heli_sim_node: cannot start: -p mode:=fast: mode: must be one "
                              "of 'lockstep', 'realtime', got 'fast'")


def test_lockstep_joint_states_equal_the_plant_stepped_in_process(procs: Any,
                                                                 peer: Peer) -> None:
    """Commands and torques by sample, answered as a controller and a scenario would:
    the joint_states equal a HeliPlant stepped with the same inputs (1e-12)."""
    n, lookahead = 300, 5
    rng = np.random.default_rng(11)
    p = parameter_set("identified")
    volts = (trim(p) + rng.normal(0.0, 1.0, (n, 2))).tolist()
    taus = rng.normal(0.0, 0.02, (n + lookahead + 1, 2)).tolist()
    sim = start_sim(procs, "lockstep_timeout:=30.0", "watchdog_timeout:=60.0")
    peer.wait_for_sim()
    answered: set[int] = set()

    def answer(sample: Any) -> None:
        k = sample.stamp_ns // TS_NS
        if k >= n:
            return
        if k in answered:  # a resend: our messages may have been lost, send them again
            peer.disturbance(k, taus[k])
        answered.add(k)
        peer.command(k, volts[k])
        peer.disturbance(k + lookahead + 1, taus[k + lookahead + 1])

    peer.on_state = answer
    for k in range(lookahead + 1):
        peer.disturbance(k, taus[k])
    peer.spin_until(lambda: any(s.stamp_ns == n * TS_NS for _, s in peer.states), 120.0,
                    f"joint_states({n})")
    peer.on_state = None
    first = {}
    for when, s in peer.states:
        first.setdefault(s.stamp_ns // TS_NS, (when, s))
    assert sorted(first) == list(range(n + 1))
    plant = HeliPlant(p, PlantConfig())
    for k in range(n + 1):
        s = first[k][1]
        np.testing.assert_allclose(s.position, plant.measure(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.velocity, plant.state[2:], rtol=0, atol=1e-12)
        if k < n:
            plant.step(volts[k], taus[k])
    wall = first[n][0] - first[0][0]
    # clock and joint_states are separate topics with no order between them: wait for
    # clock(n) rather than assume it came before joint_states(n).
    peer.spin_until(lambda: bool(peer.clock_ns) and peer.clock_ns[-1] == n * TS_NS, 10.0,
                    f"clock({n})")
    assert peer.clock_ns == sorted(peer.clock_ns)
    d = peer.fresh_diagnostics(lambda d: d["sample"] == str(n), 10.0, "final diagnostics")
    assert d["mode"] == "lockstep" and d["timeouts"] == "0" and d["steps"] == str(n)
    print(f"\nlockstep: {n} samples in {wall:.3f} s of wall time, {n * 0.01 / wall:.1f}x real "
          f"time, state->command {latency_text(d)}, resends {d['resends']}")
    assert sim.stop() == 0


def test_lockstep_waits_resends_and_times_out_with_the_held_command(procs: Any,
                                                                     peer: Peer) -> None:
    sim = start_sim(procs, "lockstep_timeout:=1.5", "lockstep_resend:=0.1",
                    "watchdog_timeout:=60.0")
    peer.wait_for_sim()
    for k in range(4):
        peer.disturbance(k, [0.0, 0.01])
    peer.spin_until(lambda: bool(peer.states), 30.0, "joint_states(0)")
    peer.command(0, [15.0, -5.0])  # sample 0 answered, then the controller goes quiet
    peer.spin_until(lambda: any(s.stamp_ns == TS_NS for _, s in peer.states), 10.0,
                    "joint_states(1)")
    t1 = next(w for w, s in peer.states if s.stamp_ns == TS_NS)
    peer.spin_for(0.8)  # well inside the 1.5 s timeout: the simulator waits at sample 1
    stamps = [s.stamp_ns for w, s in peer.states if w >= t1]
    assert set(stamps) == {TS_NS} and len(stamps) >= 2, stamps  # waiting; resent
    peer.spin_until(lambda: any(s.stamp_ns == 2 * TS_NS for _, s in peer.states), 10.0,
                    "joint_states(2) after the timeout")
    d = peer.fresh_diagnostics(lambda d: d["sample"] == "2", 10.0, "diagnostics at sample 2")
    assert d["timeouts"] == "1" and int(d["resends"]) >= 1
    assert (num(d, "applied_v_mp"), num(d, "applied_v_my")) == (15.0, -5.0)
    assert d["applied_source"] == "held" and d["waiting_for"] == "motor_voltages"
    plant = HeliPlant(parameter_set("identified"), PlantConfig())
    plant.step([15.0, -5.0], [0.0, 0.01])
    plant.step([15.0, -5.0], [0.0, 0.01])  # the held command and disturbance
    s2 = next(s for _, s in peer.states if s.stamp_ns == 2 * TS_NS)
    np.testing.assert_allclose(s2.position, plant.measure(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s2.velocity, plant.state[2:], rtol=0, atol=1e-12)
    peer.command(2, [14.0, -4.0])  # the controller answers again: the loop resumes
    peer.spin_until(lambda: any(s.stamp_ns == 3 * TS_NS for _, s in peer.states), 10.0,
                    "joint_states(3) once sample 2 is answered")
    d = peer.fresh_diagnostics(lambda d: d["sample"] == "3", 10.0, "diagnostics at sample 3")
    assert d["applied_source"] == "command" and d["timeouts"] == "1"
    assert sim.stop() == 0
    assert sim.matching(r"lockstep timeout at sample 1: no motor_voltages within 1.5 s")


def test_realtime_runs_on_the_wall_clock_and_counts_late_samples(procs: Any,
                                                               peer: Peer) -> None:
    sim = start_sim(procs, "mode:=realtime", "watchdog_timeout:=60.0")
    peer.wait_for_sim()
    skipped: set[int] = set()

    def answer(sample: Any) -> None:
        k = sample.stamp_ns // TS_NS
        if k % 4 == 3:
            skipped.add(k)  # no answer: the tick of this sample is late
        else:
            peer.command(k, [15.0, -5.0])

    peer.on_state = answer
    peer.spin_until(lambda: len(peer.states) >= 150, 30.0, "150 samples in real time")
    peer.on_state = None
    d = peer.fresh_diagnostics(lambda d: int(d["steps"]) >= 150, 10.0, "diagnostics")
    steps, late = int(d["steps"]), int(d["late"])
    late_answers = int(d.get("dropped.motor_voltages.late", "0"))
    stepped_skips = len([k for k in skipped if k < steps])
    assert d["mode"] == "realtime" and int(d["sample"]) == steps
    assert late >= stepped_skips > 0
    # every tick was on time (its answer's latency recorded) or late; late answers that
    # came after their tick are recorded too, and the pending sample may be answered
    on_time = steps - late
    assert on_time + late_answers <= int(d["latency_count"]) <= on_time + late_answers + 1
    walls = [w for w, _ in peer.states]
    rate = (len(walls) - 1) / (walls[-1] - walls[0])
    assert sim.stop() == 0
    print(f"\nrealtime: {rate:.1f} samples/s of wall time (Ts = 0.01 s), {late} late of "
          f"{steps} ({stepped_skips} unanswered on purpose), {latency_text(d)}")


def test_watchdog_applies_the_safe_voltages_and_commands_resume(procs: Any,
                                                              peer: Peer) -> None:
    sim = start_sim(procs, "mode:=realtime", "watchdog_timeout:=0.2",
                    "safe_voltages:=[1.0, 2.0]")
    peer.wait_for_sim()
    live = [True]

    def answer(sample: Any) -> None:
        if live[0]:
            peer.command(sample.stamp_ns // TS_NS, [15.0, -5.0])

    peer.on_state = answer
    peer.fresh_diagnostics(lambda d: d["applied_source"] == "command"
                           and num(d, "applied_v_mp") == 15.0, 30.0, "commands applied")
    live[0] = False
    stopped = time.monotonic()
    d = peer.fresh_diagnostics(lambda d: d["watchdog_active"] == "true", 10.0,
                               "the watchdog expiring")
    seen = time.monotonic() - stopped
    assert (num(d, "applied_v_mp"), num(d, "applied_v_my")) == (1.0, 2.0)
    assert d["applied_source"] == "safe" and d["watchdog_activations"] == "1"
    assert peer.levels[-1] == 1  # WARN
    live[0] = True
    d = peer.fresh_diagnostics(lambda d: d["watchdog_active"] == "false"
                               and d["applied_source"] == "command", 10.0, "commands again")
    assert (num(d, "applied_v_mp"), num(d, "applied_v_my")) == (15.0, -5.0)
    print(f"\nwatchdog (0.2 s): safe voltages reported {seen:.3f} s after the last command "
          "was sent (diagnostics every 0.1 s)")
    assert sim.stop() == 0
    assert sim.matching(r"no command for 0.2 s: applying the safe voltages \[1.0, 2.0\] V")


def test_malformed_commands_and_disturbances_are_counted_dropped_and_held(
        procs: Any, peer: Peer) -> None:
    from node_runtime.msg import Float64MultiArray

    sim = start_sim(procs, "lockstep_timeout:=30.0")
    peer.wait_for_sim()
    peer.disturbance(0, [0.0, 0.0])
    peer.spin_until(lambda: bool(peer.states), 30.0, "joint_states(0)")

    def bad(data: list[float], label: str | None = "stamp_ns=0") -> Any:
        msg = make_float_array(0, [0.0, 0.0])
        msg.data = data
        if label is None:
            msg.layout.dim = []
        else:
            msg.layout.dim[0].label = label
        return msg

    for msg in (bad([math.nan, 1.0]), bad([1.0]), bad([1.0, 2.0, 3.0]),
                bad([1.0, 2.0], "stamp_ns=abc")):
        peer.command_pub.publish(msg)
    peer.command(None, [3.0, 3.0])  # unstamped: answers no sample in lockstep
    peer.disturbance_pub.publish(bad([0.0, math.inf], "stamp_ns=10000000"))
    empty = Float64MultiArray()
    peer.disturbance_pub.publish(empty)
    d = peer.fresh_diagnostics(lambda d: d.get("dropped") == "7", 10.0, "7 drops counted")
    assert d["dropped.motor_voltages.malformed"] == "4"
    assert d["dropped.motor_voltages.unstamped"] == "1"
    assert d["dropped.disturbance.malformed"] == "2"
    assert d["sample"] == "0" and d["waiting_for"] == "motor_voltages"
    assert 1 in peer.levels  # reported at WARN
    peer.command(0, [12.0, -4.0])  # a good command: the loop goes on
    peer.disturbance(1, [0.0, 0.0])
    peer.spin_until(lambda: any(s.stamp_ns == TS_NS for _, s in peer.states), 10.0,
                    "joint_states(1)")
    d = peer.fresh_diagnostics(lambda d: d["sample"] == "1", 10.0, "diagnostics at sample 1")
    assert (num(d, "applied_v_mp"), num(d, "applied_v_my")) == (12.0, -4.0)
    assert sim.stop() == 0
    assert sim.matching(r"motor_voltages dropped \(malformed: data: values must be finite"), \
        "\n".join(sim.lines)


def test_parameters_change_while_running_or_are_refused_with_the_reason(procs: Any,
                                                                       peer: Peer) -> None:
    sim = start_sim(procs, "mode:=realtime")
    peer.wait_for_sim()
    out = procs.ros2z("param", "set", SIM, "safe_voltages", "[2.0, 1.0]")
    assert out.returncode == 0, out.stderr
    peer.fresh_diagnostics(lambda d: d["watchdog_active"] == "true"
                           and num(d, "applied_v_mp") == 2.0, 10.0, "new safe voltages")
    refusals = [
        (("mode", "lockstep"), "read-only"),
        (("v_max", "[5.0]"), "v_max: expected a pair of numbers"),
        (("v_max", "[-5.0, 10.0]"), "v_max: V_mp upper limit -5.0 V is below v_min 0.0 V"),
        (("watchdog_timeout", "0.0"), "out of range"),
        (("safe_voltages", "[1.0, .nan]"), "safe_voltages: must be finite"),
    ]
    for (name, value), reason in refusals:
        out = procs.ros2z("param", "set", SIM, name, value)
        assert out.returncode == 1 and reason in out.stdout + out.stderr, (name, out)
    got = procs.ros2z("param", "get", SIM, "v_max")
    assert "[20.0, 10.0]" in got.stdout, got.stdout
    assert sim.stop() == 0
