"""``bag_player``: publishes a bag's messages (as ``ros2 bag play``), on their recorded
sim-time schedule or in lockstep with a live controller (``docs/experiments.md``,
"Replaying a bag").

``mode: realtime``: every selected message, in recorded order, from its recorded bytes,
when its log time comes on a wall-clock schedule (``rate`` times the recorded pace),
with ``clock`` published from the log times (unless ``publish_clock`` is false, when a
recorded ``/clock`` is played as it is). ``mode: lockstep``: the player stands in for
the simulator and the scenario of ``docs/graph.md``'s lockstep protocol and goes as fast
as the controller answers: per sample ``t_k`` (:func:`experiments.playback.lockstep_samples`)
it publishes ``clock(t_k)``, ``setpoint`` and ``disturbance`` stamped ``t_k``, then the
recorded ``joint_states(k)``, and waits for the ``motor_voltages`` stamped ``t_k``; it
publishes ``joint_states(k)`` again after ``lockstep_resend`` and counts a timeout and
goes on after ``lockstep_timeout``. Either way the process ends (exit 0) when the bag is
played, with one line of counts.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import node_runtime as rt
from experiments.bag_common import BagError
from experiments.playback import (
    ALL_TOPICS,
    LOCKSTEP_ANSWERS,
    LockstepSample,
    Planned,
    lockstep_samples,
    parse_remaps,
    plan_playback,
    read_bag,
)
from heli_contract.parameters import ParameterInfo
from heli_contract.topics import CLOCK, CONTROL_QOS, DISTURBANCE, SETPOINT, TOPICS
from heli_nodes.messages import MessageError, make_float_array, make_joint_state, read_float_array
from heli_nodes.parameters import parameter_specs
from heli_nodes.qos import qos_profile

__all__ = ["MODES", "TABLE", "BagPlayerNode", "main"]

MODES = ("realtime", "lockstep")
#: Wall time, s, between the last message and the end of the process (lets the
#: middleware deliver what is in flight).
LINGER = 0.5
#: Period of the wall timer that paces the playback, s.
TICK = 0.001

TABLE: tuple[ParameterInfo, ...] = (
    ParameterInfo("bag", "", "the bag directory to play (required)", read_only=True),
    ParameterInfo("mode", "realtime", f"{' | '.join(MODES)}: on the recorded sim-time"
                  " schedule, or as fast as the controller answers each joint_states",
                  read_only=True),
    ParameterInfo("topics", [ALL_TOPICS], "bag topics to play (with or without the leading"
                  f" slash; {ALL_TOPICS} = every topic)", read_only=True),
    ParameterInfo("remap", [""], "FROM:=TO entries: bag topic FROM goes out on TO (the"
                  " others on their name without the leading slash)", read_only=True),
    ParameterInfo("rate", 1.0, "realtime: playback speed, times the recorded pace",
                  range=(0.001, 1000.0), read_only=True),
    ParameterInfo("start_offset", 0.0, "s after the bag's first message before which"
                  " nothing is played", range=(0.0, 1e9), read_only=True),
    ParameterInfo("publish_clock", True, "publish clock from the log times (the bag's own"
                  " /clock is then not played)", read_only=True),
    ParameterInfo("wait_for_subscribers", 0, "start once every topic it publishes (clock"
                  " included) has this many subscribers", range=(0, 1000), read_only=True),
    ParameterInfo("answer_topic", "motor_voltages", "lockstep: the topic of the answers"
                  " (Float64MultiArray stamped t_k)", read_only=True),
    ParameterInfo("lockstep_resend", 0.2, "lockstep: s of wall time without an answer after"
                  " which joint_states(k) is published again", range=(0.001, 60.0),
                  read_only=True),
    ParameterInfo("lockstep_timeout", 2.0, "lockstep: s of wall time without an answer after"
                  " which a timeout is counted and the next sample played",
                  range=(0.001, 3600.0), read_only=True),
)


def _qos(bag_topic: str) -> Any:
    """The publisher profile of a played topic: the contract's (keep all, so the player
    itself drops nothing), rcl's for ``/parameter_events`` and ``/rosout``."""
    if bag_topic == "/parameter_events":
        return rt.qos_profile_parameter_events
    if bag_topic == "/rosout":
        return rt.QoSProfile(depth=1000, durability=rt.DurabilityPolicy.TRANSIENT_LOCAL)
    contract = TOPICS.get(bag_topic.lstrip("/"))
    base = contract.qos if contract is not None else CONTROL_QOS
    if contract is CLOCK:
        return qos_profile(base)
    from dataclasses import replace

    return qos_profile(replace(base, history="keep_all"))


class BagPlayerNode(rt.Node):
    """Publishes a bag's messages in recorded order: on their recorded sim-time schedule
    with clock, or in lockstep with a live controller (as the simulator and scenario
    would); topic selection, remapping, rate and start offset; exits when done."""

    NODE_NAME = "bag_player"
    PARAMETERS = parameter_specs(TABLE)

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        p = rt.declare_parameter_table(self, self.PARAMETERS)
        if not p["bag"]:
            raise ValueError("bag: required (-p bag:=DIR, a rosbag2 directory)")
        if p["mode"] not in MODES:
            raise ValueError(f"mode: {p['mode']!r} is not one of {', '.join(MODES)}")
        self.mode = p["mode"]
        lockstep = self.mode == "lockstep"
        try:
            messages = read_bag(p["bag"])
        except BagError as err:
            raise ValueError(f"bag: {err}") from None
        remaps = parse_remaps(p["remap"])
        self.publish_clock = bool(p["publish_clock"]) or lockstep
        skip = set()
        if self.publish_clock:
            skip.add(CLOCK.bag_name)
        if lockstep:
            skip |= LOCKSTEP_ANSWERS
            selected = {t if t.startswith("/") else "/" + t for t in p["topics"]}
            answered = sorted(selected & LOCKSTEP_ANSWERS)
            if answered and ALL_TOPICS not in p["topics"]:
                raise ValueError(f"topics: {answered[0]} is what the live controller answers"
                                 " with in lockstep; it is not played")
        self.plan = plan_playback(messages, topics=p["topics"], remaps=remaps,
                                  start_offset=p["start_offset"], skip=frozenset(skip))
        self.samples: list[LockstepSample] = []
        if lockstep:
            first = messages[0].log_ns if messages else 0
            start = first + round(p["start_offset"] * 1e9)
            self.samples = lockstep_samples(self.plan, [m for m in messages
                                                        if m.log_ns < start])
        self._pubs: dict[str, Any] = {}
        for item in self.plan:
            self._publisher(item.message.topic, item.out_topic, item.message.msgtype)
        self._clock_pub = self.create_publisher(rt.get_message(CLOCK.type), "clock",
                                                qos_profile(CLOCK.qos)) \
            if self.publish_clock else None
        if lockstep:
            for topic, spec in ((SETPOINT.bag_name, SETPOINT), (DISTURBANCE.bag_name,
                                                                 DISTURBANCE)):
                if any(getattr(s, spec.name) is not None for s in self.samples):
                    self._publisher(topic, remaps.get(topic, spec.name), spec.type)
            self._answers = self.create_subscription(
                rt.get_message(TOPICS["motor_voltages"].type), p["answer_topic"],
                self._on_answer, qos_profile(CONTROL_QOS))
        self.rate = float(p["rate"])
        self.wait_for = int(p["wait_for_subscribers"])
        self.resend_s = float(p["lockstep_resend"])
        self.timeout_s = float(p["lockstep_timeout"])
        self.published = 0
        self.resends = 0
        self.timeouts = 0
        self.answered = 0
        self.dropped_answers = 0
        self.latencies: list[float] = []
        self._index = 0
        self._started: float | None = None
        self._sent_at = self._first_sent = 0.0
        self._last_clock: int | None = None
        self._done_at: float | None = None
        self._waiting_logged = False
        self._timer = self.create_timer(TICK, self._tick,
                                        clock=rt.Clock(clock_type=rt.ClockType.STEADY_TIME))
        self.get_logger().info(
            f"playing {len(self.plan)} messages of {len(self._pubs)} topics from {p['bag']}"
            f" ({self.mode}" + (f", {len(self.samples)} samples)" if lockstep else
                                f", rate {self.rate:g})"))

    def _publisher(self, bag_topic: str, out_topic: str, msgtype: str) -> Any:
        pub = self._pubs.get(bag_topic)
        if pub is None:
            pub = self._pubs[bag_topic] = self.create_publisher(
                rt.get_message(msgtype), out_topic, _qos(bag_topic))
        return pub

    # -- pacing -----------------------------------------------------------------------------
    def _ready(self) -> bool:
        """Whether every played topic has ``wait_for_subscribers`` subscribers."""
        if self.wait_for <= 0:
            return True
        pubs = [*self._pubs.values(), *([self._clock_pub] if self._clock_pub else [])]
        short = [pub.topic_name for pub in pubs if pub.get_subscription_count() < self.wait_for]
        if short and not self._waiting_logged:
            self._waiting_logged = True
            self.get_logger().info(f"waiting for {self.wait_for} subscriber(s) on"
                                   f" {', '.join(sorted(short))}")
        return not short

    def _tick(self) -> None:
        now = time.monotonic()
        if self._done_at is not None:
            if now - self._done_at >= LINGER:
                self._timer.cancel()
                self._finish()
            return
        if self._started is None:
            if not self._ready():
                return
            self._started = now
            if self.mode == "lockstep":
                self._play_sample(now)
                return
        if self.mode == "realtime":
            self._play_due(now)
        else:
            self._watch_answer(now)

    def _publish(self, item: Planned) -> None:
        self._pubs[item.message.topic].publish(item.message.data)
        self.published += 1

    def _publish_clock(self, ns: int) -> None:
        if self._clock_pub is None or ns == self._last_clock:
            return
        msg = rt.get_message(CLOCK.type)()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
        self._clock_pub.publish(msg)
        self._last_clock = ns

    def _play_due(self, now: float) -> None:
        """realtime: every message whose log time has come on the wall-clock schedule."""
        assert self._started is not None
        if not self.plan:
            self._done_at = now
            return
        t0 = self.plan[0].message.log_ns
        due = t0 + (now - self._started) * self.rate * 1e9
        while self._index < len(self.plan) and self.plan[self._index].message.log_ns <= due:
            item = self.plan[self._index]
            self._publish_clock(item.message.log_ns)
            self._publish(item)
            self._index += 1
        if self._index >= len(self.plan):
            self._done_at = now

    # -- lockstep ---------------------------------------------------------------------------
    def _play_sample(self, now: float) -> None:
        """Publish sample ``k``'s messages and its state, then wait for the answer."""
        if self._index >= len(self.samples):
            for item in self.samples[-1].after if self.samples else []:
                self._publish(item)
            self._done_at = now
            return
        sample = self.samples[self._index]
        for item in sample.before:
            self._publish(item)
        self._publish_clock(sample.stamp_ns)
        if sample.setpoint is not None:
            self._pubs[SETPOINT.bag_name].publish(make_joint_state(sample.stamp_ns,
                                                                   sample.setpoint))
        if sample.disturbance is not None:
            self._pubs[DISTURBANCE.bag_name].publish(make_float_array(sample.stamp_ns,
                                                                      sample.disturbance))
        self._publish(sample.state)
        self._sent_at = self._first_sent = now

    def _watch_answer(self, now: float) -> None:
        if self._index >= len(self.samples):
            return
        if now - self._first_sent >= self.timeout_s:
            self.timeouts += 1
            self.get_logger().warning(
                f"no answer to joint_states at t={self.samples[self._index].stamp_ns / 1e9:g}"
                f" s within {self.timeout_s:g} s (timeout {self.timeouts}); going on",
                throttle_duration_sec=5.0)
            self._index += 1
            self._play_sample(now)
        elif now - self._sent_at >= self.resend_s:
            self._publish(self.samples[self._index].state)
            self.resends += 1
            self._sent_at = now

    def _on_answer(self, msg: Any) -> None:
        try:
            answer = read_float_array(msg)
        except MessageError as err:
            self.dropped_answers += 1
            self.get_logger().warning(f"dropped an answer: {err}", throttle_duration_sec=5.0)
            return
        if (self._started is None or self._index >= len(self.samples)
                or answer.stamp_ns != self.samples[self._index].stamp_ns):
            return  # not the answer awaited (a repeated or a late one)
        now = time.monotonic()
        self.answered += 1
        self.latencies.append(now - self._first_sent)
        self._index += 1
        self._play_sample(now)

    # -- the end ----------------------------------------------------------------------------
    def summary(self) -> str:
        """One line of counts."""
        text = f"played {self.published} messages"
        if self.mode == "lockstep":
            lat = sorted(self.latencies)
            text += (f"; {len(self.samples)} samples, {self.answered} answered, {self.resends}"
                     f" resends, {self.timeouts} timeouts, {self.dropped_answers} malformed"
                     " answers dropped")
            if lat:
                text += (f"; state->answer {lat[len(lat) // 2] * 1e3:.2f} ms median,"
                         f" {lat[min(len(lat) - 1, int(len(lat) * 0.99))] * 1e3:.2f} ms p99")
        return text

    def _finish(self) -> None:
        self.get_logger().info(self.summary())
        rt.try_shutdown()


def main(args: list[str] | None = None) -> int:
    return rt.run_node(BagPlayerNode, args)


if __name__ == "__main__":
    sys.exit(main())
