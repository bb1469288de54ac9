"""``scenario_node`` as a process on loopback (``docs/graph.md``): the test process is a
node of the same graph (the embedded runtime, real Zenoh through the module's router) that
publishes ``clock``, collects ``setpoint``/``disturbance``, publishes a controller's
``diagnostics`` and offers a controller's parameter services. Every wait is bounded; no
timing is asserted."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

from experiments.player import ScenarioPlayer
from experiments.scenario_file import load_scenario, resolve_scenario
from heli_contract.diagnostics import encode_status
from heli_nodes.messages import make_diagnostic_array, read_float_array, read_joint_state

TS_NS = 10_000_000  # the scenarios' Ts = 0.01 s

#: A short scenario with a strategy switch at 0.1 s (sample 10) for one of two controllers.
SWITCH: dict[str, Any] = {
    "name": "tiny_switch", "duration": 0.3, "Ts": 0.01,
    "events": [
        {"at": 0.05, "kind": "setpoint", "axis": "yaw", "value": 0.2},
        {"at": 0.1, "kind": "parameters", "controllers": ["epsac"],
         "values": {"strategy": "selfish", "N2": [12, 12]}},
        {"at": 0.2, "kind": "disturbance", "axis": "pitch", "value": 0.01, "duration": 0.05},
    ],
    "controllers": [{"name": "lqr", "type": "lqr"},
                    {"name": "epsac", "type": "epsac", "params": {"constraints": "constrained"}}],
    "windows": {"all": [0.0, 0.3]},
}
CHANGE_K = 10


@dataclass
class Probe:
    """The test's side of the graph: clock out, scenario messages in, a controller's
    diagnostics out and its parameter service (``fake_epsac``)."""

    ctx: Any
    executor: Any
    node: Any
    controller: Any
    clock_pub: Any
    diag_pub: Any
    setpoints: list[tuple[int, tuple[float, float], int]] = field(default_factory=list)
    disturbances: list[tuple[int, tuple[float, float], int]] = field(default_factory=list)
    clock_k: int = 0  # the last clock sample published (0 before the first)
    calls: list[dict[str, Any]] = field(default_factory=list)
    refuse: str | None = None

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 20.0,
                   what: str = "") -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"not within {timeout} s: {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def publish_clock(self, k: int) -> None:
        import node_runtime as rt

        msg = rt.get_message("rosgraph_msgs/msg/Clock")()
        msg.clock.sec, msg.clock.nanosec = divmod(k * TS_NS, 1_000_000_000)
        self.clock_k = k
        self.clock_pub.publish(msg)

    def answer(self, k: int, name: str = "fake_epsac") -> None:
        """A controller's diagnostics for sample ``k`` (status name = its node name)."""
        status = encode_status({"strategy": "solidary", "solver_status": "ok"}, name)
        self.diag_pub.publish(make_diagnostic_array(k * TS_NS, [status]))

    def highest(self, samples: list[tuple[int, tuple[float, float], int]]) -> int:
        return max((k for k, _, _ in samples), default=-1)


@pytest.fixture
def probe(harness, monkeypatch) -> Iterator[Probe]:
    import node_runtime as rt
    from node_runtime.embedded import Context

    assert rt.RUNTIME == "embedded"
    Node, QoSProfile, SetParametersResult = rt.Node, rt.QoSProfile, rt.SetParametersResult
    SingleThreadedExecutor, get_message = rt.SingleThreadedExecutor, rt.get_message
    DurabilityPolicy, ReliabilityPolicy = rt.DurabilityPolicy, rt.ReliabilityPolicy

    monkeypatch.setenv("ZENOH_SESSION_CONFIG_URI", str(harness.config))
    monkeypatch.setenv("ZENOH_ROUTER_CHECK_ATTEMPTS", "-1")
    monkeypatch.delenv("ZENOH_CONFIG_OVERRIDE", raising=False)
    ctx = Context()
    ctx.init(["probe"], domain_id=harness.domain_id, install_signal_handlers=False)
    try:
        node = Node("probe", context=ctx, start_parameter_services=False)
        controller = Node("fake_epsac", context=ctx)
        controller.declare_parameter("strategy", "solidary")
        controller.declare_parameter("N2", [10, 10])
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        executor.add_node(controller)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        p = Probe(ctx, executor, node, controller,
                  node.create_publisher(get_message("rosgraph_msgs/msg/Clock"), "clock", 10),
                  node.create_publisher(get_message("diagnostic_msgs/msg/DiagnosticArray"),
                                        "diagnostics", 10))

        def on_setpoint(msg: Any) -> None:
            sample = read_joint_state(msg, velocity=False)
            p.setpoints.append((sample.stamp_ns // TS_NS, tuple(sample.position.tolist()),
                                p.clock_k))
            assert sample.stamp_ns % TS_NS == 0

        def on_disturbance(msg: Any) -> None:
            sample = read_float_array(msg)
            assert sample.stamp_ns is not None and sample.stamp_ns % TS_NS == 0
            p.disturbances.append((sample.stamp_ns // TS_NS, tuple(sample.values.tolist()),
                                   p.clock_k))

        def on_set(params: list[Any]) -> Any:
            p.calls.append({"values": {q.name: q.value for q in params},
                            "setpoint_seen": p.highest(p.setpoints),
                            "clock": p.clock_k})
            if p.refuse is not None:
                return SetParametersResult(successful=False, reason=p.refuse)
            return SetParametersResult(successful=True, reason="")

        controller.add_on_set_parameters_callback(on_set)
        node.create_subscription(get_message("sensor_msgs/msg/JointState"), "setpoint",
                                 on_setpoint, reliable)
        node.create_subscription(get_message("std_msgs/msg/Float64MultiArray"), "disturbance",
                                 on_disturbance, reliable)
        yield p
    finally:
        ctx.try_shutdown()


def _start(procs, *params: str) -> Any:
    args: list[str] = ["--ros-args"]
    for param in params:
        args += ["-p", param]
    return procs.run("experiments", "scenario_node", *args)


def _exit_status(proc: Any, probe: Probe | None = None, timeout: float = 30.0) -> int:
    deadline = time.monotonic() + timeout
    while proc.popen.poll() is None:
        if time.monotonic() > deadline:
            raise AssertionError(f"scenario_node still running after {timeout} s:\n"
                                 + "\n".join(proc.lines[-20:]))
        if probe is not None:
            probe.executor.spin_once(timeout_sec=0.05)
        else:
            time.sleep(0.05)
    return proc.stop()


def _drive_lockstep(probe: Probe, n: int, lookahead: int, upto: int | None = None) -> None:
    """Publish the clock sample by sample; before each step wait for every sample the
    scenario may publish (``clock + lookahead``) and check it published no further."""
    last = n if upto is None else upto
    k = probe.clock_k
    while True:
        want = min(k + lookahead, n)
        probe.spin_until(lambda w=want: probe.highest(probe.setpoints) >= w
                         and probe.highest(probe.disturbances) >= w, what=f"samples to {want}")
        if k >= last:
            return
        k += 1
        probe.publish_clock(k)


def _check_values(probe: Probe, player: ScenarioPlayer, lookahead: int | None) -> None:
    n = player.n_steps
    for samples, expected in ((probe.setpoints, player.setpoint_at),
                              (probe.disturbances, player.disturbance_at)):
        stamps = [k for k, _, _ in samples]
        assert stamps == list(range(n + 1))            # every sample, once, in order
        for k, values, clock in samples:
            assert values == expected(k), k
            if lookahead is None:
                assert k <= clock, (k, clock)          # real time: not before its time
            else:
                assert k <= clock + lookahead, (k, clock)


def test_lockstep_publishes_every_sample_ahead_of_the_clock_and_exits_0(procs, probe):
    lookahead = 5
    proc = _start(procs, "scenario:=smoke", f"lookahead:={lookahead}", "wait_timeout:=30.0")
    player = ScenarioPlayer(resolve_scenario("smoke"))
    n = player.n_steps
    probe.spin_until(lambda: probe.highest(probe.setpoints) >= lookahead, what="first samples")
    probe.spin_for(0.3)  # no clock yet: nothing beyond 0..lookahead may come
    assert probe.highest(probe.setpoints) == probe.highest(probe.disturbances) == lookahead
    _drive_lockstep(probe, n, lookahead, upto=50)

    # A subscriber that appears mid-run (a restarted controller) gets the samples from
    # the clock's on again: what it needs to answer the current state.
    import node_runtime as rt

    late: list[int] = []
    probe.node.create_subscription(
        rt.get_message("sensor_msgs/msg/JointState"), "setpoint",
        lambda m: late.append(read_joint_state(m, velocity=False).stamp_ns // TS_NS),
        rt.QoSProfile(depth=100))
    probe.spin_until(lambda: len(late) >= lookahead + 1, what="samples for the late subscriber")
    assert late[:lookahead + 1] == list(range(50, 50 + lookahead + 1))
    # The first subscriber got them twice; from here on each sample once more.
    del probe.setpoints[-(lookahead + 1):]
    del probe.disturbances[-(lookahead + 1):]

    _drive_lockstep(probe, n, lookahead)
    assert _exit_status(proc, probe) == 0
    _check_values(probe, player, lookahead)
    assert proc.matching(r"run smoke__lqr over: samples 0\.\.200 published")


@pytest.fixture
def switch_file(tmp_path: Path) -> Path:
    path = tmp_path / "tiny_switch.yaml"
    path.write_text(yaml.safe_dump(SWITCH, sort_keys=False), encoding="utf-8")
    return path


def test_a_scheduled_change_waits_for_the_answer_before_it_and_precedes_its_sample(
        procs, probe, switch_file):
    lookahead = 4
    proc = _start(procs, f"scenario:={switch_file}", "controller:=epsac",
                  "controller_node:=/fake_epsac", f"lookahead:={lookahead}",
                  "wait_timeout:=30.0")
    player = ScenarioPlayer(load_scenario(switch_file))
    n = player.n_steps
    # Run the clock far past the change: the scenario stops at sample k-1.
    _drive_lockstep(probe, CHANGE_K - 1, lookahead)
    for k in range(CHANGE_K, CHANGE_K + 3):
        probe.publish_clock(k)
    probe.spin_for(0.5)
    assert probe.highest(probe.setpoints) == CHANGE_K - 1
    assert probe.calls == []
    # Diagnostics of another node, and the controller's answer to k-2: still nothing.
    probe.answer(CHANGE_K - 1, name="someone_else")
    probe.answer(CHANGE_K - 2)
    probe.spin_for(0.5)
    assert probe.calls == [] and probe.highest(probe.setpoints) == CHANGE_K - 1
    # The answer to k-1 releases the change; setpoint(k) comes after the reply.
    probe.answer(CHANGE_K - 1)
    probe.spin_until(lambda: probe.highest(probe.setpoints) >= CHANGE_K, what="setpoint(k)")
    assert probe.calls == [{"values": {"strategy": "selfish", "N2": [12, 12]},
                            "setpoint_seen": CHANGE_K - 1, "clock": CHANGE_K + 2}]
    _drive_lockstep(probe, n, lookahead)
    assert _exit_status(proc, probe) == 0
    _check_values(probe, player, lookahead)
    assert len(probe.calls) == 1
    assert proc.matching(r"t = 0\.1 s \(sample 10\): setting strategy = 'selfish', "
                         r"N2 = \[12, 12\] on /fake_epsac")


def test_a_refused_change_ends_the_scenario_with_the_reason(procs, probe, switch_file):
    probe.refuse = "strategy: not while I am flying"
    proc = _start(procs, f"scenario:={switch_file}", "controller:=epsac",
                  "controller_node:=fake_epsac", "lookahead:=3", "wait_timeout:=30.0")
    _drive_lockstep(probe, CHANGE_K - 1, 3)
    probe.answer(CHANGE_K - 1)
    assert _exit_status(proc, probe) == 1
    assert len(probe.calls) == 1
    assert probe.highest(probe.setpoints) == CHANGE_K - 1   # sample k never published
    line = ("scenario_node: the parameter change at t = 0.1 s (sample 10, strategy ="
            " 'selfish', N2 = [12, 12]) was refused by /fake_epsac: strategy: not while I am"
            " flying")
    assert line in proc.lines


def test_without_the_controller_service_it_exits_naming_it(procs, probe, switch_file):
    proc = _start(procs, f"scenario:={switch_file}", "controller:=epsac",
                  "controller_node:=/nobody", "wait_timeout:=1.0")
    deadline = time.monotonic() + 30
    while proc.popen.poll() is None and time.monotonic() < deadline:
        probe.publish_clock(0)   # the clock and the subscribers are there; the service not
        probe.spin_for(0.1)
    assert _exit_status(proc, probe) == 1
    assert proc.matching(r"^scenario_node: no service /nobody/set_parameters_atomically"
                         r" within 1 s")
    assert probe.calls == []


def test_without_the_simulator_it_exits_naming_what_it_waited_for(procs):
    proc = _start(procs, "scenario:=smoke", "wait_timeout:=1.0")
    assert _exit_status(proc) == 1
    assert proc.matching(r"^scenario_node: no subscriber of setpoint and disturbance within"
                         r" 1 s")


def test_without_a_clock_it_exits_naming_it(procs, probe):
    proc = _start(procs, "scenario:=smoke", "wait_timeout:=1.0")
    assert _exit_status(proc, probe) == 1
    assert proc.matching(r"^scenario_node: no message on /clock within 1 s")
    # It published only what lockstep allows before a clock: samples 0..lookahead.
    assert probe.highest(probe.setpoints) == 10


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_clock_that_stops_moving_ends_it_naming_the_clock(procs, probe, mode):
    proc = _start(procs, "scenario:=smoke", f"mode:={mode}", "wait_timeout:=1.0")
    probe.spin_until(lambda: probe.node.count_subscribers("clock") > 0, what="clock subscriber")
    for k in range(6):                     # the clock moves on, then stops at sample 5
        probe.publish_clock(k)
        probe.spin_until(lambda w=k: probe.highest(probe.setpoints) >= w, what=f"sample {k}")
    assert _exit_status(proc, probe) == 1
    assert proc.matching(r"^scenario_node: /clock has not moved for 1 s, at t = 0.05 s"
                         r" \(sample 5 of \d+\): is heli_sim_node still running\?$")


def test_real_time_publishes_each_sample_at_its_time_and_sets_parameters_then(
        procs, probe, switch_file):
    proc = _start(procs, f"scenario:={switch_file}", "controller:=epsac",
                  "controller_node:=/fake_epsac", "mode:=realtime", "wait_timeout:=30.0")
    player = ScenarioPlayer(load_scenario(switch_file))
    n = player.n_steps
    probe.spin_until(lambda: probe.node.count_subscribers("clock") > 0, what="clock subscriber")
    probe.spin_for(0.3)
    assert probe.setpoints == []          # nothing before the clock
    for k in range(0, n + 1, 3):          # a clock that moves in steps of 3 samples
        probe.publish_clock(k)
        probe.spin_until(lambda w=k: probe.highest(probe.setpoints) >= w, what=f"sample {k}")
    probe.publish_clock(n)
    assert _exit_status(proc, probe) == 0
    _check_values(probe, player, lookahead=None)
    assert [c["values"] for c in probe.calls] == [{"strategy": "selfish", "N2": [12, 12]}]
    assert probe.calls[0]["clock"] >= CHANGE_K


@pytest.mark.parametrize(("param", "line"), [
    ("mode:=fast", "scenario_node: cannot start: mode: must be one of lockstep, realtime,"
                   " got 'fast'"),
    ("scenario:=nope", "scenario_node: cannot start: scenario: nope: no such scenario file,"),
    ("controller:=zz", "scenario_node: cannot start: controller: 'zz' is not a controller of"
                       " scenario 'exp2_constrained' (controllers: solidary-clipping,"),
    ("lookahead:=100", "scenario_node: cannot start: -p lookahead:=100: Parameter"
                       " 'lookahead' out of range"),
])
def test_bad_parameters_are_one_line_at_start(procs, param, line):
    proc = _start(procs, param)
    assert _exit_status(proc) == 1
    assert any(text.startswith(line) for text in proc.lines), proc.lines
    assert not proc.matching("Traceback")
