"""heli_nodes.controller_loop: which state is answered when, with which setpoint, and
what is counted (real controllers, no middleware)."""

from __future__ import annotations

import numpy as np
import pytest

from heli_contract.controller import make_controller
from heli_contract.diagnostics import DIAGNOSTIC_KEYS
from heli_contract.validation import FieldError
from heli_nodes.controller_loop import COUNTERS, ControllerLoop

Y = np.array([0.01, -0.02])
V = np.array([0.1, 0.2])


def t(k: int) -> int:
    return k * 10_000_000


def loop(mode: str = "lockstep", controller: str = "epsac", **kwargs) -> ControllerLoop:
    return ControllerLoop(make_controller(controller, {}), mode, **kwargs)


def twin_command(setpoints: list[list[float]], controller: str = "epsac") -> np.ndarray:
    """The command of a fresh controller stepped with Y (and V) and each setpoint."""
    twin = make_controller(controller, {})
    measurement = np.concatenate([Y, V]) if twin.measurement == "state" else Y
    for r in setpoints:
        command = twin.step(measurement, r)
    return command


def test_a_state_waits_for_the_setpoint_of_its_sample():
    lp = loop()
    assert lp.on_state(t(1), Y, V) is None
    assert lp.on_setpoint(t(0), np.array([0.9, 0.9])) is None  # an earlier sample's
    answer = lp.on_setpoint(t(1), np.array([0.2, 0.1]))
    assert answer is not None and answer.stamp_ns == t(1) and not answer.repeated
    np.testing.assert_array_equal(answer.command, twin_command([[0.2, 0.1]]))
    assert answer.diagnostics["setpoint_pitch"] == 0.2
    # a setpoint already held answers the state at once
    lp.on_setpoint(t(2), np.array([0.3, 0.1]))
    answer = lp.on_state(t(2), Y, V)
    assert answer is not None
    np.testing.assert_array_equal(answer.command, twin_command([[0.2, 0.1], [0.3, 0.1]]))


def test_the_newest_setpoint_at_or_before_the_sample_is_in_force():
    lp = loop()
    lp.on_setpoint(t(0), np.array([0.1, 0.0]))
    lp.on_setpoint(t(5), np.array([0.3, 0.0]))
    first = lp.on_state(t(3), Y, V)  # a later setpoint is held: none for t_3 is on its way
    assert first is not None and first.diagnostics["setpoint_pitch"] == 0.1
    second = lp.on_state(t(5), Y, V)
    assert second is not None and second.diagnostics["setpoint_pitch"] == 0.3
    assert lp.on_state(t(6), Y, V) is None  # nothing stamped t_6 or later yet


def test_a_controller_that_missed_earlier_setpoints_uses_the_earliest_held():
    lp = loop()
    lp.on_setpoint(t(10), np.array([0.4, 0.0]))
    lp.on_setpoint(t(11), np.array([0.5, 0.0]))
    answer = lp.on_state(t(3), Y, V)
    assert answer is not None and answer.diagnostics["setpoint_pitch"] == 0.4


def test_a_newer_state_replaces_a_waiting_one_and_older_states_are_dropped():
    lp = loop()
    assert lp.on_state(t(3), Y, V) is None
    assert lp.on_state(t(4), Y, V) is None
    assert lp.counters["superseded_states"] == 1
    assert lp.on_state(t(2), Y, V) is None  # older than the waiting state
    assert lp.counters["dropped_joint_states"] == 1
    answer = lp.on_setpoint(t(4), np.array([0.2, 0.0]))
    assert answer is not None and answer.stamp_ns == t(4)
    assert answer.warning.startswith("joint_states: header.stamp: 20000000 ns is older")
    assert lp.on_state(t(1), Y, V) is None  # older than the sample answered last
    assert lp.counters["dropped_joint_states"] == 2 and lp.counters["answered"] == 1


def test_a_repeated_state_gets_the_cached_answer_without_a_step():
    lp = loop()
    lp.on_setpoint(t(0), np.array([0.2, 0.1]))
    first = lp.on_state(t(0), Y, V)
    again = lp.on_state(t(0), Y + 1.0, V)  # the stamp decides, not the values
    assert first is not None and again is not None and again.repeated
    np.testing.assert_array_equal(again.command, first.command)
    assert again.diagnostics["step"] == first.diagnostics["step"] == 1
    assert (again.diagnostics["reanswers"], again.diagnostics["answered"]) == (1, 1)
    assert lp.controller.diagnostics.as_dict()["step"] == 1


def test_diagnostics_read_late_still_describe_their_own_answer():
    """An answer's diagnostics are made on first read: read after the loop has stepped
    again, after a reconfigure, or after more drops, they are those of their own step and
    the counters as they were when it was answered."""
    lp = loop()
    lp.on_setpoint(t(0), np.array([0.2, 0.1]))
    lp.on_setpoint(t(1), np.array([0.3, 0.1]))
    first = lp.on_state(t(0), Y, V)
    lp.reconfigure(strategy="selfish")
    repeated = lp.on_state(t(0), Y, V)
    second = lp.on_state(t(1), Y, V)
    lp.dropped("setpoint", "a test drop")
    assert first is not None and repeated is not None and second is not None
    assert first.diagnostics["step"] == repeated.diagnostics["step"] == 1
    assert first.diagnostics["strategy"] == repeated.diagnostics["strategy"] == "solidary"
    assert second.diagnostics["step"] == 2 and second.diagnostics["strategy"] == "selfish"
    assert first.diagnostics["setpoint_pitch"] == 0.2 and second.diagnostics[
        "setpoint_pitch"] == 0.3
    assert (first.diagnostics["answered"], first.diagnostics["reanswers"]) == (1, 0)
    assert (repeated.diagnostics["answered"], repeated.diagnostics["reanswers"]) == (1, 1)
    assert second.diagnostics["dropped_setpoint"] == 0 and second.diagnostics[
        "last_drop"] == ""
    assert first.diagnostics is first.diagnostics  # made once
    lp.on_setpoint(t(2), np.array([0.4, 0.1]))
    lp.on_setpoint(t(3), np.array([0.5, 0.1]))
    third = lp.on_state(t(2), Y, V)
    assert lp.on_state(t(3), Y, V) is not None  # stepped before third was read
    assert third is not None and third.diagnostics["step"] == 3


class CountingDiagnostics:
    """A controller whose ``diagnostics`` reads are counted (the loop's only way to make
    the controller's diagnostics)."""

    def __init__(self, controller) -> None:
        self._controller = controller
        self.reads = 0

    def __getattr__(self, name):
        return getattr(self._controller, name)

    @property
    def diagnostics(self):
        self.reads += 1
        return self._controller.diagnostics


def test_discarded_diagnostics_are_never_made():
    """An answer whose diagnostics are discarded (no one subscribes to them) makes
    neither its own nor, at the next step, the controller's; reading them raises."""
    controller = CountingDiagnostics(make_controller("epsac", {}))
    lp = ControllerLoop(controller, "lockstep")
    for k in range(3):
        lp.on_setpoint(t(k), np.array([0.2, 0.1]))
    first = lp.on_state(t(0), Y, V)
    assert first is not None
    first.discard_diagnostics()
    first.discard_diagnostics()  # twice is once
    second = lp.on_state(t(1), Y, V)
    assert second is not None and controller.reads == 0
    with pytest.raises(RuntimeError, match="discarded"):
        first.diagnostics  # noqa: B018
    third = lp.on_state(t(2), Y, V)  # second is still unread: made before this step
    assert third is not None and controller.reads == 1
    assert second.diagnostics["step"] == 2 and third.diagnostics["step"] == 3


def test_a_repeated_answer_after_a_discarded_one_describes_its_step():
    """The controller's diagnostics of a step whose first answer was discarded are still
    made for a repeated answer: after a reconfigure too, they are the step's own."""
    lp = loop()
    lp.on_setpoint(t(0), np.array([0.2, 0.1]))
    first = lp.on_state(t(0), Y, V)
    assert first is not None
    first.discard_diagnostics()
    lp.reconfigure(strategy="selfish")
    again = lp.on_state(t(0), Y, V)
    assert again is not None and again.repeated
    assert again.diagnostics["strategy"] == "solidary" and again.diagnostics["step"] == 1
    assert (again.diagnostics["answered"], again.diagnostics["reanswers"]) == (1, 1)
    again.discard_diagnostics()  # already read: keeps them
    assert again.diagnostics["step"] == 1


def test_held_setpoints_are_bounded_and_the_overflow_counted():
    lp = loop(setpoint_buffer=3)
    for k in range(5):
        lp.on_setpoint(t(k), np.array([0.1 * k, 0.0]))
    assert lp.counters["setpoint_overflow"] == 2
    answer = lp.on_state(t(0), Y, V)  # setpoints 0 and 1 are gone: the earliest held is 2
    assert answer is not None and answer.diagnostics["setpoint_pitch"] == pytest.approx(0.2)


def test_realtime_holds_the_first_angles_until_a_setpoint_then_follows_the_newest():
    lp = loop("realtime")
    first = lp.on_state(t(0), Y, V)
    assert first is not None
    assert [first.diagnostics["setpoint_pitch"], first.diagnostics["setpoint_yaw"]] == Y.tolist()
    second = lp.on_state(t(1), Y + 0.1, V)
    assert second is not None and second.diagnostics["setpoint_pitch"] == Y[0]
    assert lp.on_setpoint(t(50), np.array([0.3, 0.2])) is None  # any stamp: the newest
    lp.on_setpoint(t(0), np.array([0.4, 0.2]))
    third = lp.on_state(t(2), Y, V)
    assert third is not None and third.diagnostics["setpoint_pitch"] == 0.4


def test_answers_warn_for_warn_samples_after_a_drop():
    lp = loop("realtime", warn_samples=2)
    lp.dropped("setpoint", "position: values must be finite, got [nan, 0.0]")
    warnings = [lp.on_state(t(k), Y, V).warning for k in range(3)]
    assert warnings == ["setpoint: position: values must be finite, got [nan, 0.0]"] * 2 + [""]
    assert lp.counters["dropped_setpoint"] == 1
    assert lp.last_drop.startswith("setpoint: position")


def test_dropped_messages_reach_the_hook():
    lp = loop()
    seen = []
    lp.on_drop = lambda topic, reason: seen.append((topic, reason))
    lp.dropped("joint_states", "name: expected ['pitch', 'yaw'], got ['yaw', 'pitch']")
    assert seen == [("joint_states", "name: expected ['pitch', 'yaw'], got ['yaw', 'pitch']")]


@pytest.mark.parametrize("controller", ["epsac", "lqr"])
def test_diagnostics_have_the_same_keys_at_every_answer(controller):
    lp = loop("realtime", controller)
    answers = [lp.on_state(t(k), Y, V) for k in range(3)]
    answers.append(lp.on_state(t(2), Y, V))  # repeated
    own = make_controller(controller, {}).diagnostics.as_dict()
    keys = list(answers[0].diagnostics)
    assert all(list(a.diagnostics) == keys for a in answers)
    node_keys = ["mode", "setpoint_pitch", "setpoint_yaw", *COUNTERS, "last_drop"]
    assert keys == [*own, *node_keys]  # the controller's keys first, none overwritten
    assert set(DIAGNOSTIC_KEYS) <= set(keys)
    np.testing.assert_array_equal(answers[0].command, twin_command([Y.tolist()], controller))


def test_an_unknown_mode_is_refused_naming_it():
    with pytest.raises(FieldError, match=r"^mode: must be one of 'lockstep', 'realtime'"):
        loop("fast")
