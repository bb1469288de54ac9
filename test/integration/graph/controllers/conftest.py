"""Fixtures of the controller nodes' tests: the test process as a node of the harness's
graph.

:class:`ControllerDriver` plays the simulator and the scenario towards one controller
node: it publishes stamped ``setpoint`` and ``joint_states`` and collects the
``motor_voltages``, ``diagnostics`` and ``parameter_events`` that come back, on the real
middleware (the embedded runtime in this process, through the module's router).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from heli_nodes.messages import make_joint_state, read_float_array, stamp_ns
from heli_nodes.qos import qos_profile

TS_NS = 10_000_000  # the paper's Ts = 0.01 s, as sample stamps


def t_ns(k: int) -> int:
    """The stamp of sample ``k``."""
    return k * TS_NS


@dataclass
class Status:
    """One received ``diagnostics`` status."""

    stamp_ns: int
    level: int
    message: str
    values: dict[str, str]


class ControllerDriver:
    """A node of the test process facing one controller node."""

    def __init__(self, domain_id: int) -> None:
        import node_runtime as rt
        from heli_contract.topics import CONTROL_QOS
        from node_runtime.embedded import Context
        from node_runtime.msg import DiagnosticArray, Float64MultiArray, JointState

        self.rt = rt
        self.context = Context()
        self.context.init(["driver"], domain_id=domain_id, install_signal_handlers=False)
        self.node = rt.Node("controller_driver", context=self.context)
        qos = qos_profile(CONTROL_QOS)
        self.setpoint_pub = self.node.create_publisher(JointState, "setpoint", qos)
        self.state_pub = self.node.create_publisher(JointState, "joint_states", qos)
        self.commands: dict[int, list[np.ndarray]] = {}
        self.statuses: dict[int, list[Status]] = {}
        self.events: list[Any] = []
        self.node.create_subscription(Float64MultiArray, "motor_voltages", self._on_command,
                                      qos)
        self._diagnostics_args = (DiagnosticArray, "diagnostics", self._on_status, qos)
        self.status_sub: Any = self.node.create_subscription(*self._diagnostics_args)
        ParameterEvent = rt.get_message("rcl_interfaces/msg/ParameterEvent")
        self.node.create_subscription(ParameterEvent, "/parameter_events", self.events.append,
                                      rt.qos_profile_parameter_events)
        self.executor = rt.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_command(self, msg: Any) -> None:
        sample = read_float_array(msg)
        assert sample.stamp_ns is not None, "motor_voltages without a stamp"
        self.commands.setdefault(sample.stamp_ns, []).append(sample.values)

    def _on_status(self, msg: Any) -> None:
        for status in msg.status:
            self.statuses.setdefault(stamp_ns(msg.header.stamp), []).append(Status(
                stamp_ns(msg.header.stamp), status.level[0], status.message,
                {kv.key: kv.value for kv in status.values}))

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def wait_connected(self, timeout: float = 20.0) -> None:
        """Until the controller node subscribes our topics and publishes its own."""
        node = self.node
        ok = self.spin_until(lambda: (
            self.setpoint_pub.get_subscription_count() >= 1
            and self.state_pub.get_subscription_count() >= 1
            and node.count_publishers("motor_voltages") >= 1
            and node.count_publishers("diagnostics") >= 1), timeout)
        assert ok, "the controller node did not join the graph"

    def listen_to_diagnostics(self, on: bool) -> None:
        """Subscribe to ``diagnostics`` again (``on``) or drop the subscription."""
        if on and self.status_sub is None:
            self.status_sub = self.node.create_subscription(*self._diagnostics_args)
        elif not on and self.status_sub is not None:
            self.node.destroy_subscription(self.status_sub)
            self.status_sub = None

    def publish_setpoint(self, k: int, setpoint: Sequence[float]) -> None:
        self.setpoint_pub.publish(make_joint_state(t_ns(k), setpoint))

    def publish_state(self, k: int, position: Sequence[float],
                      velocity: Sequence[float]) -> None:
        self.state_pub.publish(make_joint_state(t_ns(k), position, velocity))

    def answer(self, k: int, position: Sequence[float], velocity: Sequence[float],
               setpoint: Sequence[float] | None = None, *, timeout: float = 10.0,
               resend: float = 1.0) -> tuple[np.ndarray, Status]:
        """Publish ``setpoint(k)`` (when given) and ``joint_states(k)``; the command and
        status stamped ``t_k`` that answer them (``joint_states(k)`` published again every
        ``resend`` s, as the simulator does)."""
        if setpoint is not None:
            self.publish_setpoint(k, setpoint)
        self.publish_state(k, position, velocity)
        return self.wait_answer(k, lambda: self.publish_state(k, position, velocity),
                                timeout=timeout, resend=resend)

    def wait_answer(self, k: int, again: Callable[[], None] | None = None, *,
                    count: int = 1, timeout: float = 10.0,
                    resend: float = 1.0) -> tuple[np.ndarray, Status]:
        """The ``count``-th command and status stamped ``t_k`` (``again()`` every
        ``resend`` s until they come)."""
        stamp = t_ns(k)
        deadline = time.monotonic() + timeout

        def arrived() -> bool:
            return (len(self.commands.get(stamp, ())) >= count
                    and len(self.statuses.get(stamp, ())) >= count)

        while not self.spin_until(arrived, resend):
            assert time.monotonic() < deadline, f"no answer to sample {k} within {timeout} s"
            if again is not None:
                again()
        return self.commands[stamp][count - 1], self.statuses[stamp][count - 1]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def driver(procs: Any, monkeypatch: pytest.MonkeyPatch) -> Iterator[ControllerDriver]:
    """A :class:`ControllerDriver` in the module's graph (its router, its domain)."""
    monkeypatch.setenv("ZENOH_SESSION_CONFIG_URI", str(procs.config))
    monkeypatch.setenv("ZENOH_ROUTER_CHECK_ATTEMPTS", "-1")
    monkeypatch.delenv("ZENOH_CONFIG_OVERRIDE", raising=False)
    d = ControllerDriver(procs.domain_id)
    try:
        yield d
    finally:
        d.close()
