"""``heli_sim_node``: the helicopter plant as a node of the graph (``docs/graph.md``).

:class:`HeliSimNode` binds the step loop (:class:`heli_sim.sim_loop.SimLoop`, around
:class:`heli_sim.HeliPlant`, eqs (13)-(14)) to the graph's topics
(:mod:`heli_contract.topics`): it publishes ``clock`` (when ``publish_clock``) and
``joint_states`` for every sample, its own status on ``diagnostics`` every
``diagnostics_period`` s of wall time, and applies ``motor_voltages`` and
``disturbance``. In lockstep it steps from the subscription callback that completes a
sample (no polling on the loop's critical path), with a 10 ms wall-time timer for the
start-up, resends, timeouts and the watchdog; in real time a wall-time timer of period
``Ts`` steps it. When the scenario is over it keeps running (real time) or waits
(lockstep) until SIGINT.

Malformed or refused messages are counted, dropped and reported; nothing raises. The
node uses only ``node_runtime`` (rclpy under ROS 2), so it runs unchanged on both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import node_runtime as rt
from heli_contract.topics import (
    CLOCK,
    CLOCK_QOS,
    CONTROL_QOS,
    DIAGNOSTICS,
    DISTURBANCE,
    JOINT_STATES,
    MOTOR_VOLTAGES,
)
from heli_contract.validation import FieldError
from heli_nodes.messages import (
    MessageError,
    ReusedJointState,
    make_diagnostic_array,
    read_float_array,
)
from heli_nodes.parameters import parameter_specs
from heli_nodes.qos import qos_profile
from heli_sim.node_parameters import (
    PARAMETERS,
    loop_settings_from_parameters,
    plant_config_from_parameters,
    plant_from_parameters,
)
from heli_sim.plant import HeliPlant
from heli_sim.sim_loop import (
    AHEAD,
    FUTURE,
    LOCKSTEP,
    MALFORMED,
    OFF_GRID,
    UNSTAMPED,
    Sample,
    SimLoop,
)
from heli_sim.sim_status import StatusReporter
from node_runtime.msg import Clock, DiagnosticArray, Float64MultiArray, JointState

__all__ = ["POLL_PERIOD", "HeliSimNode", "main"]

#: Wall s between the lockstep checks of start-up, resend, timeout and watchdog (their
#: resolution).
POLL_PERIOD = 0.01

#: Drop reasons worth a log line (throttled); the others (stale, duplicate, late) are
#: ordinary in the protocol and only counted.
_LOGGED = frozenset({MALFORMED, UNSTAMPED, OFF_GRID, FUTURE, AHEAD})

_NS = 1_000_000_000


class HeliSimNode(rt.Node):
    """Simulates the 2-DOF helicopter (eqs 13-14): publishes joint_states and clock,
    applies motor_voltages and disturbance, in lockstep or real time (docs/graph.md)."""

    NODE_NAME = "heli_sim"
    PARAMETERS = parameter_specs(PARAMETERS)

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        values = rt.declare_parameter_table(self, self.PARAMETERS)
        try:
            _, params, config, x0 = plant_from_parameters(values)
            settings = loop_settings_from_parameters(values)
        except FieldError as err:
            raise rt.InvalidParameterValueException(err.field, err.value, str(err)) from None
        self._values: dict[str, Any] = dict(values)
        self._plant = HeliPlant(params, config, x0=x0)
        self._loop = SimLoop(self._plant, settings, time.monotonic())
        self._lockstep = settings.mode == LOCKSTEP
        self._reporter = StatusReporter(self.get_name())
        self._drop_logged: dict[tuple[str, str], float] = {}
        self._publish_clock = bool(values["publish_clock"])
        self._activations = 0
        self._timeouts = 0
        control = qos_profile(CONTROL_QOS)
        self._clock_pub = self.create_publisher(Clock, CLOCK.name, qos_profile(CLOCK_QOS))
        self._state_pub = self.create_publisher(JointState, JOINT_STATES.name, control)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, control)
        self._clock_msg = Clock()  # both updated in place every sample (publish copies)
        self._state_msg = ReusedJointState()
        self._command_sub = self.create_subscription(
            Float64MultiArray, MOTOR_VOLTAGES.name, self._on_command, control)
        self._disturbance_sub = self.create_subscription(  # lookahead samples in flight
            Float64MultiArray, DISTURBANCE.name, self._on_disturbance,
            qos_profile(DISTURBANCE.qos))
        self._steady = rt.Clock(clock_type=rt.ClockType.STEADY_TIME)
        self._timer = self.create_timer(config.Ts if not self._lockstep else POLL_PERIOD,
                                        self._on_timer, clock=self._steady)
        self._diag_timer = self.create_timer(values["diagnostics_period"],
                                             self._on_diagnostics, clock=self._steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        wait = "a joint_states subscriber" + (" and disturbance(0)" if self._lockstep else "")
        self.get_logger().info(
            f"{settings.mode}, Ts {config.Ts} s, plant {values['parameter_set']}; sample 0 "
            f"once there is {wait} (at most {settings.startup_timeout} s)")

    @property
    def loop(self) -> SimLoop:
        """The step loop (its counters and latency are the diagnostics' figures)."""
        return self._loop

    # -- publishing ----------------------------------------------------------------

    def _send(self, sample: Sample) -> None:
        """Publish ``clock(t_k)`` (when enabled) and ``joint_states(k)``; the latency of
        sample ``k`` counts from the latter (:meth:`SimLoop.sent`)."""
        if self._publish_clock:
            msg = self._clock_msg
            msg.clock.sec, msg.clock.nanosec = divmod(sample.stamp_ns, _NS)
            self._clock_pub.publish(msg)
        state = self._state_msg(sample.stamp_ns, sample.position, sample.velocity)
        self._loop.sent(sample.k, time.monotonic())
        self._state_pub.publish(state)

    def _on_diagnostics(self) -> None:
        status = self._reporter.report(self._loop)
        self._diag_pub.publish(make_diagnostic_array(self._loop.stamp_ns, [status]))

    # -- subscriptions: the lockstep critical path -----------------------------------

    def _on_command(self, msg: Any) -> None:
        self._receive(msg, True)

    def _on_disturbance(self, msg: Any) -> None:
        self._receive(msg, False)

    def _receive(self, msg: Any, command: bool) -> None:
        """Check a ``motor_voltages`` (``command``) or ``disturbance`` message, offer it
        to the loop, and in lockstep step at once when it completes the sample."""
        now = time.monotonic()
        loop = self._loop
        topic = MOTOR_VOLTAGES.name if command else DISTURBANCE.name
        try:
            sample = read_float_array(msg)
        except MessageError as err:
            self._dropped(topic, loop.drop_malformed(topic), err)
            return
        reason = (loop.offer_command(sample.stamp_ns, sample.values, now) if command
                  else loop.offer_disturbance(sample.stamp_ns, sample.values))
        if reason is None:
            if self._lockstep and loop.ready:
                self._send(loop.step(now))
        elif reason in _LOGGED:
            self._dropped(topic, reason, sample.stamp_ns)

    def _dropped(self, topic: str, reason: str, detail: object) -> None:
        """Log a drop, at most once a second per topic and reason (a logger's own
        throttle is per call site, so one topic's drops would hide another's)."""
        now = time.monotonic()
        if now - self._drop_logged.get((topic, reason), -math.inf) < 1.0:
            return
        self._drop_logged[(topic, reason)] = now
        what = f"stamp {detail} ns" if isinstance(detail, int) or detail is None else detail
        self.get_logger().warning(
            f"{topic} dropped ({reason}: {what}) at sample {self._loop.k}; counted in "
            "diagnostics")

    # -- timers ----------------------------------------------------------------------

    def _on_timer(self) -> None:
        """Start-up; then lockstep resend/timeout/watchdog, or the real-time tick."""
        now = time.monotonic()
        loop = self._loop
        if not loop.started:
            if loop.may_start(now, self._state_pub.get_subscription_count() > 0):
                self._send(loop.start(now))
                self.get_logger().info("sample 0 published")
            return
        missing = loop.waiting_for
        sample = loop.poll(now) if self._lockstep else loop.tick(now)
        if sample is not None:
            self._send(sample)
        counters = loop.counters
        if counters.watchdog_activations != self._activations:
            self._activations = counters.watchdog_activations
            self.get_logger().warning(
                f"no command for {loop.settings.watchdog_timeout} s: applying the safe "
                f"voltages {list(loop.settings.safe_voltages)} V until commands come again")
        if counters.timeouts != self._timeouts:
            self._timeouts = counters.timeouts
            self.get_logger().warning(
                f"lockstep timeout at sample {loop.k - 1}: no {' or '.join(missing)} within "
                f"{loop.settings.lockstep_timeout} s, stepped with the held values "
                f"({counters.timeouts} so far)", throttle_duration_sec=1.0)

    # -- parameters ------------------------------------------------------------------

    def _on_set_parameters(self, params: Sequence[Any]) -> Any:
        """Validate every change together, then apply all (the plant from its next step,
        the loop from its next decision) or none."""
        proposed = dict(self._values)
        for p in params:
            if p.name in proposed:
                proposed[p.name] = p.value
        try:
            config = plant_config_from_parameters(proposed)
            settings = loop_settings_from_parameters(proposed)
            self._plant.reconfigure(config)  # last check; raises before changing anything
        except FieldError as err:
            return rt.SetParametersResult(successful=False, reason=str(err))
        self._loop.reconfigure(settings)
        self._publish_clock = bool(proposed["publish_clock"])
        if proposed["diagnostics_period"] != self._values["diagnostics_period"]:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(proposed["diagnostics_period"],
                                                 self._on_diagnostics, clock=self._steady)
        self._values = proposed
        return rt.SetParametersResult(successful=True, reason="")


def main(args: list[str] | None = None) -> int:
    """``ros2 run heli_sim heli_sim_node`` (here ``ros2z run``)."""
    return rt.run_node(HeliSimNode, args)
