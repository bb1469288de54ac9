"""``scenario_node``: plays a scenario into the graph (``docs/graph.md``).

It binds :class:`~experiments.player.ScenarioPlayer` to the topics: ``setpoint`` and
``disturbance`` for every sample ``k``, stamped ``t_k`` (:mod:`heli_nodes.messages`), paced
by the sim time it sees on ``clock`` (:class:`~experiments.scenario_pacing.ScenarioPacer`).
The scenario's scheduled parameter changes for its controller go to the controller node's
``set_parameters_atomically`` service, as the in-process runner applies them (before the
controller computes their sample). In lockstep it publishes ``lookahead`` samples ahead of
the clock, stops before a change at sample ``k``, waits for the controller's
``diagnostics`` stamped ``t_{k-1}``, sets the parameters and goes on once the reply is
back; in real time it publishes each sample when the clock reaches it and sets the
parameters at their time.

The process ends when the scenario is over (status 0), or with one line naming the node
and the reason (status 1) when a change is refused or a node it needs does not appear
within ``wait_timeout``: the clock (its first message, and then its moving on), the
subscribers of its topics (lockstep), the controller's answer, parameter service or
reply. Run it with
``ros2 run experiments scenario_node`` (``ros2z run`` without ROS 2); ``--help`` lists its
parameters.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import node_runtime as rt
from experiments.parameter_changes import scheduled_changes
from experiments.player import ScenarioPlayer
from experiments.runner import run_name
from experiments.scenario import ScenarioError
from experiments.scenario_file import resolve_scenario
from experiments.scenario_node_parameters import (
    CONTROLLER_NODE_NAMES,
    SCENARIO_NODE_PARAMETERS,
)
from experiments.scenario_pacing import MODES, ScenarioPacer
from heli_contract.topics import CLOCK, DIAGNOSTICS, DISTURBANCE, SETPOINT
from heli_nodes.messages import ReusedFloatArray, ReusedJointState, stamp_ns
from heli_nodes.parameters import parameter_specs
from heli_nodes.qos import qos_profile

__all__ = ["ScenarioNode", "main"]

#: Wall-clock period of the checks (subscribers, timeouts), s.
_CHECK_PERIOD = 0.05
#: Wall time between the end of the scenario and the exit, s (lets the last messages go).
_LINGER = 0.1


class ScenarioNode(rt.Node):
    """Plays a scenario: setpoint and disturbance for every sample in sim time, and its
    scheduled parameter changes on the controller node."""

    NODE_NAME = "scenario_node"
    PARAMETERS = parameter_specs(SCENARIO_NODE_PARAMETERS)

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        p = rt.declare_parameter_table(self, self.PARAMETERS)
        if p["mode"] not in MODES:
            raise ValueError(f"mode: must be one of {', '.join(MODES)}, got {p['mode']!r}")
        try:
            self.scenario = resolve_scenario(p["scenario"])
        except ScenarioError as err:
            raise ValueError(f"scenario: {err}") from None
        names = [c.name for c in self.scenario.controllers]
        if p["controller"] and p["controller"] not in names:
            raise ValueError(f"controller: {p['controller']!r} is not a controller of scenario"
                             f" {self.scenario.name!r} (controllers: {', '.join(names)})")
        self.spec = self.scenario.controller(p["controller"] or names[0])
        self.run = run_name(self.scenario, self.spec)
        self.player = ScenarioPlayer(self.scenario)
        self.changes: Mapping[int, Mapping[str, Any]] = scheduled_changes(
            self.scenario, self.spec.name)
        self.mode: str = p["mode"]
        self.lookahead: int = p["lookahead"]
        self.wait_timeout: float = p["wait_timeout"]
        self.pacer = ScenarioPacer(self.player.n_steps, self.changes, self.lookahead,
                                   self.mode)
        self._ts_ns = round(self.scenario.Ts * 1e9)
        node_name = p["controller_node"] or CONTROLLER_NODE_NAMES.get(self.spec.type,
                                                                       self.spec.type)
        self.controller_node = self._qualified(node_name)

        self.setpoint_pub = self.create_publisher(
            rt.get_message(SETPOINT.type), SETPOINT.name, qos_profile(SETPOINT.qos))
        self.disturbance_pub = self.create_publisher(
            rt.get_message(DISTURBANCE.type), DISTURBANCE.name, qos_profile(DISTURBANCE.qos))
        self._setpoint_msg = ReusedJointState()  # updated in place per sample (publish copies)
        self._disturbance_msg = ReusedFloatArray()
        self.create_subscription(rt.get_message(CLOCK.type), CLOCK.name, self._on_clock,
                                 qos_profile(CLOCK.qos))
        self.client: Any = None
        self.service_name = f"{self.controller_node}/set_parameters_atomically"
        if self.changes:
            self.create_subscription(rt.get_message(DIAGNOSTICS.type), DIAGNOSTICS.name,
                                     self._on_diagnostics, qos_profile(DIAGNOSTICS.qos))
            self.client = self.create_client(
                rt.get_service("rcl_interfaces/srv/SetParametersAtomically"),
                self.service_name)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._started = time.monotonic()
        self._matched = (0, 0)  # subscribers of setpoint, disturbance when last checked
        self._subscribed = False  # both topics have had a subscriber
        self._service_seen = False
        self._waiting: tuple[str, float] | None = None  # what it waits for, since when
        self._clock_moved_at: float | None = None  # wall time the clock last moved on
        self._request: tuple[int, Any, float] | None = None  # (k, future, sent at)
        self._ending = False
        self._timer = self.create_timer(_CHECK_PERIOD, self._check,
                                        clock=rt.Clock(clock_type=rt.ClockType.STEADY_TIME))
        changes = ", ".join(f"{k * self.scenario.Ts:g} s" for k in self.changes) or "none"
        self.get_logger().info(
            f"run {self.run}: {self.player.n_steps + 1} samples of Ts = {self.scenario.Ts:g} s"
            f" in {self.mode}" + (f" (lookahead {self.lookahead})" if self.mode == "lockstep"
                                  else "") + f"; parameter changes on {self.controller_node}:"
            f" {changes}")

    # -- names -------------------------------------------------------------------------
    def _qualified(self, name: str) -> str:
        """``name`` as a fully qualified node name (relative: in this node's namespace)."""
        if name.startswith("/"):
            return name
        namespace = self.get_namespace().rstrip("/")
        return f"{namespace}/{name}"

    def _is_controller(self, status_name: str) -> bool:
        """Whether a ``DiagnosticStatus.name`` is the controller node's (its fully
        qualified or its plain name)."""
        fqn = self.controller_node
        return status_name in (fqn, fqn.lstrip("/"), fqn.rsplit("/", 1)[-1])

    # -- callbacks ---------------------------------------------------------------------
    def _on_set_parameters(self, params: Sequence[Any]) -> Any:
        for param in params:
            if param.name == "lookahead":
                self.lookahead = self.pacer.lookahead = int(param.value)
            elif param.name == "wait_timeout":
                self.wait_timeout = float(param.value)
        return rt.SetParametersResult(successful=True, reason="")

    def _sample_of(self, ns: int) -> int:
        return math.floor(ns / self._ts_ns + 1e-6)

    def _on_clock(self, msg: Any) -> None:
        k = self._sample_of(stamp_ns(msg.clock))
        if self.pacer.clock_k is None or k > self.pacer.clock_k:
            self._clock_moved_at = time.monotonic()
            self._progress()
        self.pacer.on_clock(k)
        self._pump()

    def _on_diagnostics(self, msg: Any) -> None:
        if any(self._is_controller(str(status.name)) for status in msg.status):
            self.pacer.on_answer(self._sample_of(stamp_ns(msg.header.stamp)))
            self._pump()

    def _check(self) -> None:
        """Wall-clock checks: subscribers matched (a new one gets the samples it needs
        again), the service, and every bounded wait."""
        if self._ending:
            return
        matched = (self.setpoint_pub.get_subscription_count(),
                   self.disturbance_pub.get_subscription_count())
        grew = matched[0] > self._matched[0] or matched[1] > self._matched[1]
        self._matched = matched
        self._subscribed = self._subscribed or (matched[0] > 0 and matched[1] > 0)
        if grew and self.pacer.lockstep:
            for k in self.pacer.resend_window():
                self._publish(k)
        if self.client is not None and not self._service_seen:
            self._service_seen = self.client.service_is_ready()
        self._check_waits()
        self._pump()

    # -- the schedule ------------------------------------------------------------------
    def _ready(self) -> bool:
        """Lockstep: publish nothing before both topics have had a subscriber (volatile
        topics: a message before the match would be lost; one who comes later gets the
        samples it needs again, :meth:`_check`)."""
        return not self.pacer.lockstep or self._subscribed

    def _pump(self) -> None:
        if self._ending:
            return
        self._send_due_change()  # real time: before the change's sample is published
        if self._ready():
            for k in self.pacer.to_publish():
                self._publish(k)
        self._send_due_change()  # lockstep: publishing stopped before it
        if self.pacer.finished:
            self._finish()

    def _send_due_change(self) -> None:
        due = self.pacer.change_due()
        if due is not None and self._request is None and self.client.service_is_ready():
            self._service_seen = True
            self._send_change(due)

    def _publish(self, k: int) -> None:
        ns = k * self._ts_ns
        self.setpoint_pub.publish(self._setpoint_msg(ns, self.player.setpoint_at(k)))
        self.disturbance_pub.publish(self._disturbance_msg(ns, self.player.disturbance_at(k)))

    def _send_change(self, k: int) -> None:
        srv = rt.get_service("rcl_interfaces/srv/SetParametersAtomically")
        request = srv.Request()
        request.parameters = [rt.Parameter(name, value=value).to_parameter_msg()
                              for name, value in self.changes[k].items()]
        future = self.client.call_async(request)
        self.pacer.requested(k)
        self._request = (k, future, time.monotonic())
        future.add_done_callback(lambda _f: self._pump_reply())
        self.get_logger().info(
            f"t = {k * self.scenario.Ts:g} s (sample {k}): setting {self._values_text(k)}"
            f" on {self.controller_node}")

    def _values_text(self, k: int) -> str:
        return ", ".join(f"{name} = {value!r}" for name, value in self.changes[k].items())

    def _pump_reply(self) -> None:
        if self._request is None or self._ending:
            return
        k, future, _ = self._request
        if not future.done():
            return
        self._request = None
        at = f"the parameter change at t = {k * self.scenario.Ts:g} s (sample {k},"\
             f" {self._values_text(k)})"
        error = future.exception()
        if error is not None:
            self._fail(f"{at}: no answer from {self.controller_node}: {error}")
            return
        result = future.result().result
        if not result.successful:
            self._fail(f"{at} was refused by {self.controller_node}: {result.reason}")
            return
        self.pacer.applied_change(k)
        self._progress()
        self._pump()

    # -- bounded waits -----------------------------------------------------------------
    def _progress(self) -> None:
        """Something it waits for moved: the wait for it, and for the clock, starts
        again."""
        self._waiting = None
        if self._clock_moved_at is not None:
            self._clock_moved_at = time.monotonic()

    def _check_waits(self) -> None:
        now = time.monotonic()
        if now - self._started < self.wait_timeout:
            pass
        elif self.pacer.lockstep and not self._ready():
            missing = [t.name for t, n in zip((SETPOINT, DISTURBANCE), self._matched,
                                              strict=True) if n == 0]
            self._fail(f"no subscriber of {' and '.join(missing)} within"
                       f" {self.wait_timeout:g} s (are the controller and heli_sim_node"
                       " running, in this namespace and ROS domain?)")
            return
        elif self.pacer.clock_k is None:
            self._fail(f"no message on {self.resolve_topic_name(CLOCK.name)} within"
                       f" {self.wait_timeout:g} s (is heli_sim_node running with"
                       " publish_clock true?)")
            return
        elif self.client is not None and not self._service_seen:
            self._fail(f"no service {self.service_name} within {self.wait_timeout:g} s:"
                       f" the scenario's parameter changes need the controller node"
                       f" {self.controller_node} (set controller_node to its name)")
            return
        if self._request is not None:
            k, _, sent = self._request
            if now - sent > self.wait_timeout:
                self._fail(f"no reply from {self.service_name} within"
                           f" {self.wait_timeout:g} s to the parameter change at"
                           f" t = {k * self.scenario.Ts:g} s")
            return
        awaited = self.pacer.waiting_for_answer()
        due = self.pacer.change_due()
        if awaited is not None:
            what = f"no diagnostics from {self.controller_node} stamped" \
                   f" t = {awaited * self.scenario.Ts:g} s (its answer to sample {awaited}," \
                   f" before the parameter change at sample {awaited + 1})"
        elif due is not None:  # due, but the service is gone (a restarting controller)
            what = f"no service {self.service_name} for the parameter change at" \
                   f" t = {due * self.scenario.Ts:g} s"
        else:
            self._waiting = None
            moved, reached = self._clock_moved_at, self.pacer.clock_k
            if moved is not None and reached is not None and \
                    now - moved > self.wait_timeout:
                self._fail(f"{self.resolve_topic_name(CLOCK.name)} has not moved for"
                           f" {self.wait_timeout:g} s, at t = {reached * self.scenario.Ts:g}"
                           f" s (sample {reached} of {self.player.n_steps}): is"
                           " heli_sim_node still running?")
            return
        if self._waiting is None or self._waiting[0] != what:
            self._waiting = (what, now)
        elif now - self._waiting[1] > self.wait_timeout:
            self._fail(f"{what} within {self.wait_timeout:g} s of the last progress")

    # -- the end -----------------------------------------------------------------------
    def _finish(self) -> None:
        self._ending = True
        self.get_logger().info(
            f"run {self.run} over: samples 0..{self.player.n_steps} published, sim time"
            f" {self.scenario.duration:g} s reached, {len(self.pacer.applied)} parameter"
            " change(s) applied")
        self._end(0)

    def _fail(self, reason: str) -> None:
        self._ending = True
        self.get_logger().error(reason)
        self._end(f"{self.NODE_NAME}: {reason}")

    def _end(self, status: int | str) -> None:
        """Leave ``spin`` after a short wall-clock linger: the executable exits with
        ``status`` (0, or the one line printed with status 1)."""

        def leave() -> None:
            raise SystemExit(status)

        self._timer.cancel()
        self.create_timer(_LINGER, leave, clock=rt.Clock(clock_type=rt.ClockType.STEADY_TIME))


def main(args: Sequence[str] | None = None) -> int:
    """The ``scenario_node`` executable."""
    return rt.run_node(ScenarioNode, args)
