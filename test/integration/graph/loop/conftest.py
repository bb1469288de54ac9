"""Fixtures of the whole-loop tests: the loop started as processes (one per node, or the
composition executable ``heli_loop``), and the test process as a node of the same graph.

:class:`LoopProbe` subscribes ``joint_states``, ``diagnostics`` and ``/parameter_events``
on the real middleware (the embedded runtime in this process, through the harness's
router) and spins on a thread of its own, so the test's waits are plain bounded polls.
The in-process reference runs come from :func:`experiments.runner.run_controller`.
"""

from __future__ import annotations

import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from experiments.graph_parameters import loop_parameters, parameter_file_text
from experiments.runner import RunResult, run_controller
from experiments.scenario_file import resolve_scenario
from heli_nodes.messages import read_joint_state, stamp_ns

#: ``(package, executable)`` of each controller node, by node name.
CONTROLLER_EXECUTABLES = {"epsac": ("epsac_controller", "epsac_node"),
                          "lqr": ("lqr_controller", "lqr_node")}


@dataclass(frozen=True)
class Status:
    """One received ``DiagnosticStatus``."""

    stamp_ns: int
    name: str
    level: int
    message: str
    values: dict[str, str]


@dataclass(frozen=True)
class ParameterChange:
    """One changed parameter of a ``/parameter_events`` message (``changed_parameters``:
    not the declarations at start-up)."""

    node: str
    name: str
    value: Any


def _parameter_value(value: Any) -> Any:
    """The Python value of an ``rcl_interfaces/ParameterValue`` (the scalar kinds)."""
    return {1: value.bool_value, 2: value.integer_value, 3: value.double_value,
            4: value.string_value}.get(value.type)


class LoopProbe:
    """A node of the test process watching the loop; spins on its own thread."""

    def __init__(self, config: Path, domain_id: int) -> None:
        import node_runtime as rt
        from node_runtime.embedded import Context
        from node_runtime.msg import DiagnosticArray, JointState

        assert rt.RUNTIME == "embedded"
        self.context = Context()
        self.context.init(["loop_probe"], domain_id=domain_id, install_signal_handlers=False)
        self.node = rt.Node("loop_probe", context=self.context)
        deep = rt.QoSProfile(depth=100_000, reliability=rt.ReliabilityPolicy.RELIABLE,
                             durability=rt.DurabilityPolicy.VOLATILE)
        self._lock = threading.Lock()
        self._states: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.state_messages = 0
        self._statuses: list[Status] = []
        self._changes: list[ParameterChange] = []
        self.node.create_subscription(JointState, "joint_states", self._on_state, deep)
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._on_diagnostics,
                                      deep)
        self.node.create_subscription(rt.get_message("rcl_interfaces/msg/ParameterEvent"),
                                      "/parameter_events", self._on_parameter_event,
                                      rt.qos_profile_parameter_events)
        self.executor = rt.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    # -- callbacks (the probe's thread) ------------------------------------------------
    def _on_state(self, msg: Any) -> None:
        sample = read_joint_state(msg)
        assert sample.velocity is not None
        with self._lock:
            self.state_messages += 1
            self._states.setdefault(sample.stamp_ns, (sample.position, sample.velocity))

    def _on_diagnostics(self, msg: Any) -> None:
        ns = stamp_ns(msg.header.stamp)
        with self._lock:
            self._statuses += [Status(ns, str(s.name), int(s.level[0]), str(s.message),
                                      {kv.key: kv.value for kv in s.values})
                               for s in msg.status]

    def _on_parameter_event(self, msg: Any) -> None:
        with self._lock:
            self._changes += [ParameterChange(str(msg.node), str(p.name),
                                              _parameter_value(p.value))
                              for p in msg.changed_parameters]

    # -- what was received (the test's thread) -----------------------------------------
    def states(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """``joint_states`` by stamp (ns): the first ``(position, velocity)`` received."""
        with self._lock:
            return dict(self._states)

    def last_stamp(self) -> int:
        with self._lock:
            return max(self._states, default=-1)

    def statuses(self, name: str | None = None) -> list[Status]:
        """Every status received (of the node ``name`` only, when given), in order."""
        with self._lock:
            return [s for s in self._statuses if name is None or s.name == name]

    def sim_status(self) -> Status | None:
        """The simulator's latest status."""
        found = self.statuses("heli_sim")
        return found[-1] if found else None

    def parameter_changes(self, node: str) -> list[ParameterChange]:
        with self._lock:
            return [c for c in self._changes if c.node == node]

    def subscriptions(self, topic: str) -> dict[str, Any]:
        """``{node: QoS profile}`` of every subscription of ``topic`` in the graph (the
        profile its liveliness token carries, as ``ros2 topic info -v`` shows it)."""
        from node_runtime.embedded.liveliness import EntityKind

        return {t.node_fqn: t.qos_profile for t in
                self.context.graph.tokens(EntityKind.SUBSCRIPTION) if t.topic == topic}

    def wait(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Poll ``predicate`` until it holds; AssertionError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"not within {timeout} s: {what}")
            time.sleep(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


class LoopGraph:
    """One test's loop: the harness that starts processes, a directory for its files, the
    probe, and the in-process reference runs."""

    def __init__(self, h: Any, directory: Path, probe: LoopProbe) -> None:
        self.h = h
        self.dir = directory
        self.probe = probe

    def write_parameters(self, scenario: str, controller: str = "",
                         mode: str = "lockstep") -> tuple[Path, str]:
        """The loop's parameter file for one run (``loop_parameters``) and the
        controller node's name."""
        nodes = loop_parameters(scenario, controller, mode)
        path = self.dir / f"{Path(scenario).stem}-{controller or 'first'}-{mode}.yaml"
        path.write_text(parameter_file_text(nodes), encoding="utf-8")
        (node,) = (name for name in nodes if name in CONTROLLER_EXECUTABLES)
        return path, node

    def controller(self, params: Path, node: str, *ros_args: str) -> Any:
        """The controller node ``node`` (``ros2z run``) with the parameter file."""
        package, executable = CONTROLLER_EXECUTABLES[node]
        return self.h.run(package, executable, "--ros-args", "--params-file", str(params),
                          *ros_args)

    def sim(self, params: Path, *ros_args: str) -> Any:
        return self.h.run("heli_sim", "heli_sim_node", "--ros-args", "--params-file",
                          str(params), *ros_args)

    def scenario(self, params: Path, *ros_args: str) -> Any:
        return self.h.run("experiments", "scenario_node", "--ros-args", "--params-file",
                          str(params), *ros_args)

    def node_processes(self, params: Path, node: str, *,
                       sim_args: tuple[str, ...] = ()) -> dict[str, Any]:
        """The loop as one process per node, each started with ``ros2z run`` and the
        run's parameter file: ``{"controller", "sim", "scenario"}``."""
        return {"controller": self.controller(params, node),
                "sim": self.sim(params, *sim_args),
                "scenario": self.scenario(params)}

    def composition(self, scenario: str, controller: str = "", mode: str = "lockstep",
                    *ros_args: str) -> Any:
        """``ros2z run experiments heli_loop --scenario ... --ros-args ROS_ARGS``."""
        return self.h.run("experiments", "heli_loop", "--scenario", scenario,
                          "--controller", controller, "--mode", mode, "--ros-args",
                          *ros_args)

    @staticmethod
    def exit_status(proc: Any, timeout: float) -> int:
        """The process's exit status; AssertionError with its output if it runs on."""
        try:
            return proc.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{proc.args[-8:]} still running after {timeout} s; "
                                 "output:\n" + "\n".join(proc.lines[-30:])) from None

    @staticmethod
    def reference(scenario: str, controller: str) -> RunResult:
        """The in-process run of ``controller`` of ``scenario`` (``experiments.runner``)."""
        return _reference_run(scenario, controller)

    def difference(self, reference: RunResult) -> tuple[float, float]:
        """Largest ``|joint_states - reference|`` over every sample of the reference
        run: ``(position rad, velocity rad/s)``; AssertionError naming the samples not
        received."""
        states = self.probe.states()
        data = reference.data
        missing = [int(ns) for ns in data.stamps_ns if int(ns) not in states]
        assert not missing, (f"{len(missing)} of {len(data.stamps_ns)} samples not "
                             f"received, first {missing[:5]} ns")
        position = np.array([states[int(ns)][0] for ns in data.stamps_ns])
        velocity = np.array([states[int(ns)][1] for ns in data.stamps_ns])
        return (float(np.max(np.abs(position - data.position))),
                float(np.max(np.abs(velocity - data.velocity))))


@cache
def _reference_run(scenario: str, controller: str) -> RunResult:
    s = resolve_scenario(scenario)
    return run_controller(s, s.controller(controller))


def open_probe(h: Any, monkeypatch: pytest.MonkeyPatch) -> LoopProbe:
    """A :class:`LoopProbe` in the graph of the harness ``h``."""
    monkeypatch.setenv("ZENOH_SESSION_CONFIG_URI", str(h.config))
    monkeypatch.setenv("ZENOH_ROUTER_CHECK_ATTEMPTS", "-1")
    monkeypatch.delenv("ZENOH_CONFIG_OVERRIDE", raising=False)
    return LoopProbe(h.config, h.domain_id)


@pytest.fixture
def graph(procs: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[LoopGraph]:
    """A :class:`LoopGraph` in the module's graph (its router); processes it starts are
    killed when the test ends."""
    probe = open_probe(procs, monkeypatch)
    try:
        yield LoopGraph(procs, tmp_path, probe)
    finally:
        probe.close()


@pytest.fixture
def private_graph(make_harness: Any, tmp_path: Path,
                  monkeypatch: pytest.MonkeyPatch) -> Iterator[LoopGraph]:
    """A :class:`LoopGraph` with a router of its own (started), which the test may stop
    and start again."""
    h = make_harness(150 + int(time.time()) % 50)
    h.router.start()
    probe = open_probe(h, monkeypatch)
    try:
        yield LoopGraph(h, tmp_path, probe)
    finally:
        probe.close()
