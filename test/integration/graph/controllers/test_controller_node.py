"""``epsac_node`` and ``lqr_node`` as processes (``ros2z run``), driven by the test process
as a node: lockstep answers equal an in-process controller fed the same samples, run-time
parameter changes and their refusals, bad messages, repeated states, real time.

Every node runs in its own process through the module's router; every wait is bounded.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from heli_contract.controller import make_controller
from heli_contract.diagnostics import LEVEL_OK, LEVEL_WARN
from heli_sim import HeliPlant, parameter_set

pytestmark = pytest.mark.slow

TS_NS = 10_000_000  # the sample stamps of Ts = 0.01 s, as the driver stamps them
EXECUTABLES = {"epsac": ("epsac_controller", "epsac_node"),
               "lqr": ("lqr_controller", "lqr_node")}


def t_ns(k: int) -> int:
    return k * TS_NS


def setpoint_at(k: int) -> list[float]:
    """A staircase of setpoints that drives the inputs into saturation now and then."""
    return [0.0 if k < 10 else 0.25, 0.0 if k < 40 else (0.4 if k < 90 else -0.2)]


def start(procs: Any, controller: str, *overrides: str) -> Any:
    """The controller node as a process: ``ros2z run PKG EXE --ros-args -p ...``."""
    args = ["--ros-args", *[a for o in overrides for a in ("-p", o)]] if overrides else []
    proc = procs.run(*EXECUTABLES[controller], *args)
    proc.wait_for(r"controller in \w+ mode", timeout=30)
    return proc


class Loop:
    """The plant and an in-process twin of the node's controller, stepped with the
    node's answers: the in-process closed loop the node must reproduce."""

    def __init__(self, driver: Any, controller: str, fields: dict[str, Any]):
        self.driver = driver
        self.twin = make_controller(controller, fields)
        self.plant = HeliPlant(parameter_set("identified"))
        self.k = 0
        self.diffs: list[float] = []
        self.statuses: list[Any] = []
        self.samples: list[tuple[np.ndarray, np.ndarray, list[float]]] = []
        self.latencies: list[float] = []  # s from publishing a sample to its answer

    def measurement(self) -> tuple[np.ndarray, np.ndarray]:
        return self.plant.measure(), self.plant.state[2:]

    def twin_step(self, position: np.ndarray, velocity: np.ndarray,
                  setpoint: Sequence[float]) -> np.ndarray:
        if self.twin.measurement == "state":
            return self.twin.step(np.concatenate([position, velocity]), setpoint)
        return self.twin.step(position, setpoint)

    def run(self, samples: int) -> None:
        """``samples`` lockstep samples: node answer == twin to 1e-12, plant stepped."""
        for _ in range(samples):
            position, velocity = self.measurement()
            setpoint = setpoint_at(self.k)
            self.samples.append((position, velocity, setpoint))
            sent = time.perf_counter()
            command, status = self.driver.answer(self.k, position, velocity, setpoint)
            self.latencies.append(time.perf_counter() - sent)
            expected = self.twin_step(position, velocity, setpoint)
            self.diffs.append(float(np.max(np.abs(command - expected))))
            assert np.max(np.abs(command - expected)) <= 1e-12, (self.k, command, expected)
            self.statuses.append(status)
            self.plant.step(command)
            self.k += 1


def param_set(procs: Any, name: str, value: str, node: str = "/epsac") -> Any:
    return procs.ros2z("--timeout", "10", "param", "set", node, name, value)


def param_get(procs: Any, name: str, node: str = "/epsac") -> str:
    out = procs.ros2z("--timeout", "10", "param", "get", node, name)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


# ---------------------------------------------------------------------- --help
@pytest.mark.parametrize("controller", sorted(EXECUTABLES))
def test_help_lists_the_parameter_table(procs, controller):
    from epsac_controller.node import EpsacNode
    from lqr_controller.node import LqrNode

    table = {"epsac": EpsacNode, "lqr": LqrNode}[controller].TABLE
    proc = procs.run(*EXECUTABLES[controller], "--help")
    assert proc.popen.wait(30) == 0
    proc.stop()
    text = "\n".join(proc.lines)
    assert f"Parameters of node '{controller}'" in text
    listed = {line.split()[0] for line in text.splitlines()[text.splitlines().index(
        next(li for li in text.splitlines() if li.startswith("Parameters of node"))) + 2:]
        if line.strip()}
    assert {row.name for row in table} | {"use_sim_time"} == listed
    for row in table:
        if row.read_only:
            assert re.search(rf"^\s+{re.escape(row.name)}\s.*read-only", text, re.M), row.name


# ---------------------------------------------------------------------- lockstep
@pytest.mark.parametrize(("controller", "fields"), [
    ("epsac", {"strategy": "solidary", "constraints": "clipping"}),
    ("epsac", {"strategy": "selfish", "constraints": "clipping"}),
    ("epsac", {"strategy": "solidary", "constraints": "constrained"}),
    ("epsac", {"strategy": "selfish", "constraints": "constrained", "Nu": [1, 2]}),
    ("lqr", {"anti_windup": True}),
])
def test_lockstep_commands_equal_the_in_process_controller(procs, driver, controller, fields):
    overrides = [f"{k}:={v}".replace("'", "") for k, v in fields.items()]
    start(procs, controller, *overrides)
    driver.wait_connected()
    loop = Loop(driver, controller, fields)
    loop.run(150)
    ms = np.array(loop.latencies) * 1e3
    print(f"{controller} {fields}: 150 samples, largest |node - in-process| = "
          f"{max(loop.diffs):.3g} V; setpoint + state -> command round trip median "
          f"{np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms")
    last = loop.statuses[-1].values
    assert last["controller"] == controller and last["mode"] == "lockstep"
    assert int(last["answered"]) == 150 and int(last["step"]) == 150
    if controller == "epsac":
        assert (last["strategy"], last["constraints"]) == (fields["strategy"],
                                                            fields["constraints"])
    saturated = [int(s.values["active_constraints"]) for s in loop.statuses]
    assert max(saturated) > 0, "the run never reached an input limit"


def test_setpoint_after_its_state_is_waited_for(procs, driver):
    """joint_states(k) before setpoint(k): answered only once the setpoint arrives."""
    start(procs, "epsac")
    driver.wait_connected()
    loop = Loop(driver, "epsac", {})
    loop.run(3)
    position, velocity = loop.measurement()
    driver.publish_state(3, position, velocity)
    assert not driver.spin_until(lambda: t_ns(3) in driver.commands, 1.0)
    driver.publish_setpoint(3, [0.1, 0.1])
    command, _ = driver.wait_answer(3)
    np.testing.assert_allclose(command, loop.twin_step(position, velocity, [0.1, 0.1]),
                               rtol=0, atol=1e-12)


# ---------------------------------------------------------------------- parameters
def test_strategy_switch_mid_run_is_bumpless_and_announced(procs, driver):
    fields = {"Nu": [1, 2]}  # with unequal control horizons selfish differs from solidary
    start(procs, "epsac", "Nu:=[1, 2]")
    driver.wait_connected()
    loop = Loop(driver, "epsac", fields)
    loop.run(60)
    out = param_set(procs, "strategy", "selfish")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Set parameter successful" in out.stdout
    assert driver.spin_until(lambda: any(
        p.name == "strategy" and p.value.string_value == "selfish"
        for e in driver.events if e.node == "/epsac" for p in e.changed_parameters), 10)
    assert param_get(procs, "strategy").endswith("selfish")
    loop.twin.reconfigure(strategy="selfish")  # at the same sample as the node
    switch_at = loop.k
    loop.run(60)
    strategies = [s.values["strategy"] for s in loop.statuses]
    assert set(strategies[:switch_at]) == {"solidary"}
    assert set(strategies[switch_at:]) == {"selfish"}
    assert int(loop.statuses[-1].values["parameter_changes"]) == 1
    # the switch changed the law: a never-switched twin fed the same samples differs
    unswitched = make_controller("epsac", fields)
    differ = 0.0
    for k, (position, _, setpoint) in enumerate(loop.samples):
        command = unswitched.step(position, setpoint)
        if k >= switch_at:
            differ = max(differ, float(np.max(np.abs(command - driver.commands[t_ns(k)][0]))))
    print(f"strategy switch at sample {switch_at}: largest change of a later command "
          f"{differ:.3g} V")
    assert differ > 1e-6, "the strategy switch did not change any command"


REFUSALS = [
    ("strategy", "greedy", "strategy: must be one of 'solidary', 'selfish', got 'greedy'"),
    ("N2", "[2, 10]", "N2[0]: must be >= N1[0] = 3, got 2"),
    ("Nu", "[20, 1]", "Nu[0]: must be <= N2 (the longest prediction horizon, 10), got 20"),
    ("u_max", "[.nan, 10.0]", "u_max[0]: must be finite, got nan"),
    ("u_min", "[25.0, -10.0]", "u_min[0]: must be < u_max[0] = 20.0, got 25.0"),
    ("y_min", "[0.5, -.inf]", "y_min[0]: must be < y_max[0] = 0.4, got 0.5"),
    ("N2", "[10.0, 10.0]", "DOUBLE_ARRAY"),       # wrong type: the descriptor's check
    ("strategy", "1", "INTEGER"),
    ("qp_eps", "0.0", "qp_eps: must be > 0, got 0.0"),
    ("nash_max_iter", "0", "out of range"),
    ("Ts", "0.02", "read-only"),
]


def test_refused_parameters_are_answered_with_reasons_while_the_loop_runs(procs, driver):
    fields = {"N1": [3, 1], "y_max": [0.4, math.inf]}
    start(procs, "epsac", "N1:=[3, 1]", "y_max:=[0.4, .inf]")
    driver.wait_connected()
    loop = Loop(driver, "epsac", fields)
    loop.run(5)
    for name, value, reason in REFUSALS:
        before = param_get(procs, name)
        out = param_set(procs, name, value)
        assert out.returncode != 0, (name, value, out.stdout)
        assert "Set parameter failed" in out.stderr + out.stdout
        assert reason in out.stderr + out.stdout, (name, value, out.stderr + out.stdout)
        assert param_get(procs, name) == before
        loop.run(3)  # the loop goes on, equal to the unchanged controller
    last = loop.statuses[-1].values
    assert int(last["parameter_changes"]) == 0
    assert int(last["parameter_refusals"]) == 7  # the type/range/read-only checks come first


# ---------------------------------------------------------------------- bad messages
def _bad_states(position: np.ndarray, velocity: np.ndarray) -> list[tuple[str, Any]]:
    from heli_nodes.messages import make_joint_state

    def msg(k: int, pos: Sequence[float], vel: Sequence[float], names=None) -> Any:
        m = make_joint_state(t_ns(k), [0.0, 0.0], [0.0, 0.0])
        m.position, m.velocity = [float(v) for v in pos], [float(v) for v in vel]
        if names is not None:
            m.name = names
        return m

    p, v = list(position), list(velocity)
    return [
        ("position: values must be finite", lambda k: msg(k, [math.nan, p[1]], v)),
        ("velocity: values must be finite", lambda k: msg(k, p, [v[0], math.inf])),
        ("position: expected 2 values, got 3", lambda k: msg(k, [*p, 0.0], v)),
        ("velocity: expected 2 values, got 1", lambda k: msg(k, p, v[:1])),
        ("name: expected ['pitch', 'yaw']", lambda k: msg(k, p, v, ["yaw", "pitch"])),
    ]


def test_bad_joint_states_are_counted_dropped_and_reported(procs, driver):
    proc = start(procs, "epsac", "log_throttle:=3600.0")
    driver.wait_connected()
    loop = Loop(driver, "epsac", {})
    loop.run(3)
    assert loop.statuses[-1].level == LEVEL_OK
    for count, (reason, bad) in enumerate(_bad_states(*loop.measurement()), start=1):
        driver.state_pub.publish(bad(loop.k))
        loop.run(1)  # the next good message is answered (equal to the twin: no step)
        status = loop.statuses[-1]
        assert status.level == LEVEL_WARN, status
        assert int(status.values["dropped_joint_states"]) == count
        assert reason in status.values["last_drop"] and reason in status.message
    assert int(loop.statuses[-1].values["answered"]) == loop.k
    proc.wait_for("dropped a joint_states message: position: values must be finite")
    assert len(proc.matching("dropped a joint_states message")) == 1  # one per log_throttle
    assert proc.popen.poll() is None


def test_bad_setpoints_are_counted_dropped_and_reported(procs, driver):
    from heli_nodes.messages import make_joint_state

    start(procs, "lqr")
    driver.wait_connected()
    loop = Loop(driver, "lqr", {})
    loop.run(3)

    def bad(change):
        def make(k: int) -> Any:
            m = make_joint_state(t_ns(k), setpoint_at(k))
            change(m)
            return m
        return make

    cases = [
        ("position: values must be finite",
         bad(lambda m: setattr(m, "position", [math.nan, 0.0]))),
        ("position: values must be finite",
         bad(lambda m: setattr(m, "position", [0.0, -math.inf]))),
        ("position: expected 2 values, got 1", bad(lambda m: setattr(m, "position", [0.1]))),
        ("name: expected ['pitch', 'yaw']", bad(lambda m: setattr(m, "name", ["yaw", "pitch"]))),
    ]
    for count, (reason, make) in enumerate(cases, start=1):
        k = loop.k
        position, velocity = loop.measurement()
        driver.setpoint_pub.publish(make(k))
        driver.publish_state(k, position, velocity)  # waits: no good setpoint(k) yet
        assert not driver.spin_until(lambda k=k: t_ns(k) in driver.commands, 0.5)
        driver.publish_setpoint(k, setpoint_at(k))
        command, status = driver.wait_answer(k)
        expected = loop.twin_step(position, velocity, setpoint_at(k))
        assert np.max(np.abs(command - expected)) <= 1e-12
        loop.plant.step(command)
        loop.k += 1
        assert status.level == LEVEL_WARN
        assert int(status.values["dropped_setpoint"]) == count
        assert reason in status.values["last_drop"]


def test_repeated_joint_states_get_the_cached_answer_without_a_step(procs, driver):
    start(procs, "epsac", "constraints:=constrained")
    driver.wait_connected()
    loop = Loop(driver, "epsac", {"constraints": "constrained"})
    loop.run(20)
    k = loop.k - 1
    position, velocity, _ = loop.samples[-1]
    driver.publish_state(k, position, velocity)  # joint_states(k) again
    command, status = driver.wait_answer(k, count=2)
    np.testing.assert_array_equal(command, driver.commands[t_ns(k)][0])
    assert status.stamp_ns == t_ns(k)
    assert int(status.values["reanswers"]) == 1
    assert status.values["step"] == loop.statuses[-1].values["step"] == "20"
    assert int(status.values["answered"]) == 20
    loop.run(10)  # no second step: the node stays equal to the twin stepped once per sample
    assert loop.statuses[-1].values["step"] == "30"


def test_without_a_diagnostics_subscriber_the_loop_goes_on_and_counts(procs, driver):
    """No one subscribed to ``diagnostics``: the node answers every sample (it neither
    makes nor sends the diagnostics then). A subscriber that joins gets them, with the
    counters and the controller's step counting every sample answered meanwhile."""
    node = start(procs, "epsac")
    driver.wait_connected()
    loop = Loop(driver, "epsac", {})
    loop.run(5)
    driver.listen_to_diagnostics(False)
    for _ in range(20):
        position, velocity = loop.measurement()
        setpoint = setpoint_at(loop.k)
        driver.publish_setpoint(loop.k, setpoint)
        driver.publish_state(loop.k, position, velocity)
        assert driver.spin_until(lambda: t_ns(loop.k) in driver.commands, 10.0)
        command = driver.commands[t_ns(loop.k)][0]
        expected = loop.twin_step(position, velocity, setpoint)
        assert np.max(np.abs(command - expected)) <= 1e-12
        loop.plant.step(command)
        loop.k += 1
    assert not any(k >= t_ns(5) for k in driver.statuses)
    driver.listen_to_diagnostics(True)
    loop.run(5)  # answered again while the node learns of the subscriber (reanswers)
    last = loop.statuses[-1].values
    assert (int(last["answered"]), int(last["step"])) == (30, 30)
    assert last["last_drop"] == "" and int(last["dropped_joint_states"]) == 0
    assert not node.matching(r"raised|Traceback"), node.lines[-20:]


# ---------------------------------------------------------------------- real time
def test_realtime_answers_at_once_with_the_newest_setpoint(procs, driver):
    start(procs, "epsac", "mode:=realtime")
    driver.wait_connected()
    twin = make_controller("epsac", {})
    plant = HeliPlant(parameter_set("identified"), x0=[0.05, -0.1, 0.0, 0.0])
    first = plant.measure()
    used = []
    for k in range(40):
        if k == 10:
            driver.publish_setpoint(k, [0.2, 0.3])  # its stamp does not matter in real time
        position, velocity = plant.measure(), plant.state[2:]
        command, status = driver.answer(k, position, velocity)
        setpoint = [float(status.values["setpoint_pitch"]), float(status.values["setpoint_yaw"])]
        used.append(setpoint)
        assert status.values["mode"] == "realtime"
        assert np.max(np.abs(command - twin.step(position, setpoint))) <= 1e-12
        plant.step(command)
    # before the first setpoint the node holds the first measured angles, then follows it
    assert used[0] == used[9] == [float(first[0]), float(first[1])]
    assert used[-1] == [0.2, 0.3]
    switched = next(k for k, s in enumerate(used) if s == [0.2, 0.3])
    assert all(s == [0.2, 0.3] for s in used[switched:])
    print(f"real time: the setpoint published before sample 10 was used from sample {switched}")


# ---------------------------------------------------------------------- start-up
@pytest.mark.parametrize(("controller", "overrides", "reason"), [
    ("epsac", ["N2:=[0, 10]"], "N2[0]: must be >= 1, got 0"),
    ("epsac", ["mode:=fast"], "mode: must be one of 'lockstep', 'realtime', got 'fast'"),
    ("lqr", ["a_matrix:=[0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -2.0]",
             "b_matrix:=[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]",
             "c_matrix:=[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]", "q_diag:=[1.0, 1.0, 1.0, 1.0, 1.0]"],
     "lqr: the configuration does not fit the graph's joints [pitch, yaw] and motors "
     "[V_mp, V_my]: x: expected shape (3,), got (4,)"),
])
def test_a_refused_configuration_stops_the_start_with_one_line(procs, controller, overrides,
                                                               reason):
    args = [a for o in overrides for a in ("-p", o)]
    proc = procs.run(*EXECUTABLES[controller], "--ros-args", *args)
    assert proc.popen.wait(60) == 1
    proc.stop()
    errors = [line for line in proc.lines if "cannot start" in line]
    assert len(errors) == 1, proc.lines
    assert errors[0].startswith(f"{EXECUTABLES[controller][1]}: cannot start: ")
    assert reason in errors[0], errors[0]
