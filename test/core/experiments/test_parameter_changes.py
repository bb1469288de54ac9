"""Scheduled parameter changes (``parameters`` events): load-time checks with line and
field, and their effect in process (the runner reconfigures before the event's step)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from epsac_controller import EpsacController
from experiments.parameter_changes import changed_fields, parameter_value, scheduled_changes
from experiments.runner import build_controller, run_controller
from experiments.scenario import ParameterEvent, ScenarioError
from experiments.scenario_file import (
    load_scenario,
    parse_scenario,
    resolve_scenario,
    scenario_from_mapping,
)
from heli_contract.validation import FieldError
from lqr_controller import LqrController


@pytest.fixture(scope="module")
def switch():
    return resolve_scenario("switch_strategy")


@pytest.fixture(scope="module")
def switched_run(switch):
    return run_controller(switch, switch.controllers[0])


@pytest.fixture(scope="module")
def unswitched_run(switch):
    events = tuple(e for e in switch.events if not isinstance(e, ParameterEvent))
    plain = dataclasses.replace(switch, events=events)
    return run_controller(plain, plain.controllers[0])


def _change_step(scenario) -> int:
    (k,) = scheduled_changes(scenario, scenario.controllers[0].name)
    return k


def test_the_shipped_switch_is_a_mid_run_strategy_change(switch):
    changes = [e for e in switch.events if isinstance(e, ParameterEvent)]
    assert [(e.at, dict(e.values), e.controllers) for e in changes] == [
        (5.0, {"strategy": "selfish"}, None)]
    assert switch.controllers[0].params["strategy"] == "solidary"
    assert switch.controllers[0].params["constraints"] == "constrained"
    assert scheduled_changes(switch, switch.controllers[0].name) == {
        500: {"strategy": "selfish"}}


def test_commands_before_the_change_equal_the_unswitched_run(switch, switched_run,
                                                             unswitched_run):
    k = _change_step(switch)
    a, b = switched_run.data, unswitched_run.data
    np.testing.assert_array_equal(a.command[:k], b.command[:k])
    np.testing.assert_array_equal(a.position[:k + 1], b.position[:k + 1])
    # The switch does something: the selfish strategy answers the yaw step differently.
    assert np.abs(a.command[k:] - b.command[k:]).max() > 1e-3


def test_from_the_change_on_commands_equal_a_controller_reconfigured_there(switch,
                                                                           switched_run):
    """Replay the run's measurements open loop into a fresh controller that is
    reconfigured by hand before step k: every command equals the run's, bit for bit."""
    k = _change_step(switch)
    data = switched_run.data
    controller, _ = build_controller(switch.controllers[0], switch)
    assert isinstance(controller, EpsacController)
    replay = np.empty_like(data.command)
    for j in range(data.command.shape[0]):
        if j == k:
            controller.reconfigure(strategy="selfish")
        replay[j] = controller.step(data.position[j], data.setpoint[j])
    np.testing.assert_array_equal(replay, data.command)


def test_diagnostics_show_the_new_strategy_from_the_change_on(switch, switched_run):
    k = _change_step(switch)
    strategies = [d["strategy"] for d in switched_run.diagnostics]
    assert set(strategies[:k]) == {"solidary"}
    assert set(strategies[k:]) == {"selfish"}


def test_run_yaml_shows_the_events_and_repeats_the_run(switch, switched_run):
    events = switched_run.run_yaml()["scenario"]["events"]
    assert {"at": 5.0, "kind": "parameters", "values": {"strategy": "selfish"}} in events
    again = scenario_from_mapping(switched_run.run_yaml()["scenario"])
    rerun = run_controller(again, again.controllers[0])
    np.testing.assert_array_equal(rerun.data.command, switched_run.data.command)


SEVERAL = """\
name: several
duration: 1.0
Ts: 0.01
events:
  - {at: 0.1, kind: setpoint, axis: yaw, value: 0.2}
  - {at: 0.5, kind: parameters, values: {strategy: selfish}, controllers: [clip]}
controllers:
  - {name: lqr, type: lqr}
  - {name: clip, type: epsac, params: {strategy: solidary}}
  - {name: other, type: epsac, params: {strategy: solidary}}
windows:
  all: [0.0, 1.0]
"""


def test_a_change_restricted_by_name_leaves_the_other_controllers_alone():
    sc = parse_scenario(SEVERAL)
    plain = dataclasses.replace(
        sc, events=tuple(e for e in sc.events if not isinstance(e, ParameterEvent)))
    for name in ("lqr", "other"):
        run = run_controller(sc, sc.controller(name))
        ref = run_controller(plain, plain.controller(name))
        np.testing.assert_array_equal(run.data.command, ref.data.command)
        assert not [e for e in run.scenario.events if isinstance(e, ParameterEvent)]
    run = run_controller(sc, sc.controller("clip"))
    assert run.diagnostics[49]["strategy"] == "solidary"
    assert run.diagnostics[50]["strategy"] == "selfish"
    # Its run's scenario has one controller, so the change is no longer restricted.
    (change,) = [e for e in run.scenario.events if isinstance(e, ParameterEvent)]
    assert change.controllers is None


def test_changes_apply_in_time_order_each_on_the_last_configuration(write_scenario,
                                                                    minimal_text):
    # Nu = 15 needs N2 >= 15: valid only after the first change.
    text = minimal_text.replace("events:\n", "events:\n"
                                "  - {at: 0.6, kind: parameters, values: {Nu: [15, 15]}}\n"
                                "  - {at: 0.3, kind: parameters, values: {N2: [20, 20]}}\n")
    sc = load_scenario(write_scenario(text))
    assert scheduled_changes(sc, "a") == {30: {"N2": [20, 20]}, 60: {"Nu": [15, 15]}}
    run = run_controller(sc, sc.controllers[0])
    assert run.data.command.shape == (100, 2)
    alone = minimal_text.replace("events:\n", "events:\n"
                                 "  - {at: 0.6, kind: parameters, values: {Nu: [15, 15]}}\n")
    err = _refused(write_scenario, alone)
    assert err.field == "events[0].values.Nu"
    assert err.line == 7
    assert "a (epsac): Nu" in err.reason


def test_values_take_their_parameters_types(write_scenario, minimal_text):
    text = minimal_text.replace("events:\n", "events:\n"
                                "  - {at: 0.2, kind: parameters, values: {u_max: [19, 9],"
                                " nash_tol: 1, noise_c: {psi: [1, -0.5]}}}\n")
    sc = load_scenario(write_scenario(text))
    (change,) = [e for e in sc.events if isinstance(e, ParameterEvent)]
    assert change.values == {"u_max": [19.0, 9.0], "nash_tol": 1.0,
                             "noise_c.psi": [1.0, -0.5]}
    assert all(type(v) is float for v in change.values["u_max"])
    assert type(change.values["nash_tol"]) is float


def _refused(write_scenario, text) -> ScenarioError:
    path = write_scenario(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    return info.value


def _with_event(minimal_text: str, event: str) -> str:
    """The minimal scenario with ``event`` as its first event (line 7)."""
    return minimal_text.replace("events:\n", f"events:\n  - {event}\n")


@pytest.mark.parametrize(("event", "field", "words"), [
    ("{at: 0.2, kind: parameters, values: {stratgy: selfish}}", "events[0].values.stratgy",
     "unknown parameter (did you mean 'strategy'?)"),
    ("{at: 0.2, kind: parameters, values: {strategy: greedy}}", "events[0].values.strategy",
     "greedy"),
    ("{at: 0.2, kind: parameters, values: {strategy: 3}}", "events[0].values.strategy",
     "expected a string (the parameter's type), got 3"),
    ("{at: 0.2, kind: parameters, values: {N2: 40}}", "events[0].values.N2",
     "expected a list of integers"),
    ("{at: 0.2, kind: parameters, values: {N2: [40.5, 40]}}", "events[0].values.N2",
     "N2[0]: expected an integer"),
    ("{at: 0.2, kind: parameters, values: {N2: [0, 10]}}", "events[0].values.N2",
     "N2[0]: must be >= 1"),
    ("{at: 0.2, kind: parameters, values: {u_min: [25.0, -10.0]}}", "events[0].values.u_min",
     "u_max"),
    ("{at: 0.2, kind: parameters, values: {Ts: 0.02}}", "events[0].values.Ts",
     "cannot change during a run"),
    ("{at: 0.205, kind: parameters, values: {strategy: selfish}}", "events[0].at",
     "not a multiple of Ts"),
    ("{at: 1.0, kind: parameters, values: {strategy: selfish}}", "events[0].at",
     "at or after the end"),
    ("{at: 0.2, kind: parameters, values: {}}", "events[0].values", "non-empty mapping"),
    ("{at: 0.2, kind: parameters, values: {strategy: selfish}, axis: yaw}", "events[0].axis",
     "unknown key (allowed: at, kind, values, controllers)"),
    ("{at: 0.2, kind: setpoint, axis: yaw, value: 0.1, values: {N2: [5, 5]}}",
     "events[0].values", "unknown key"),
    ("{at: 0.2, kind: parameters, values: {strategy: selfish}, controllers: [b]}",
     "events[0].controllers[0]", "'b' is not a controller of this scenario"),
    ("{at: 0.2, kind: parameters, values: {strategy: selfish}, controllers: []}",
     "events[0].controllers", "non-empty list"),
    ("{at: 0.2, kind: parameters, values: {strategy: [selfish, solidary]}}",
     "events[0].values.strategy", "expected a string (the parameter's type), got a list"),
])
def test_refused_changes_name_the_field_and_line(write_scenario, minimal_text, event, field,
                                                 words):
    err = _refused(write_scenario, _with_event(minimal_text, event))
    assert err.field == field
    assert err.line == 7
    assert words in err.reason
    assert f":7: {field}: " in str(err)


def test_a_nested_value_is_refused_at_its_own_line(write_scenario, minimal_text):
    text = minimal_text.replace("events:\n", "events:\n"
                                "  - at: 0.2\n    kind: parameters\n    values:\n"
                                "      noise_c:\n        psi: [1.0, -3.0]\n")
    err = _refused(write_scenario, text)
    assert err.field == "events[0].values.noise_c.psi"
    assert err.line == 11
    assert "inside the unit circle" in err.reason


def test_a_change_for_every_controller_must_suit_every_one():
    text = SEVERAL.replace(", controllers: [clip]", "")
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="s.yaml")
    err = info.value
    assert err.field == "events[1].values.strategy"
    assert err.line == 6
    assert "lqr (lqr): strategy: unknown parameter" in err.reason
    assert "name the controllers it is for (controllers: [...])" in err.reason


def test_two_changes_of_one_controller_at_one_time_are_refused():
    text = SEVERAL.replace(
        "controllers: [clip]}\n",
        "controllers: [clip]}\n  - {at: 0.5, kind: parameters, values: {N2: [5, 5]},"
        " controllers: [other, clip]}\n")
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="s.yaml")
    assert info.value.field == "events[2]"
    assert "second parameters event at 0.5 s for clip (events[1] is the first)" in str(
        info.value)


def test_a_change_checks_the_controller_it_is_for(write_scenario, minimal_text):
    """A refused base parameter is reported as build_controller reports it."""
    text = _with_event(minimal_text, "{at: 0.2, kind: parameters, values: {N2: [5, 5]}}")
    text = text.replace("params: {strategy: solidary}", "params: {strategy: solidary, N2: 0}")
    err = _refused(write_scenario, text)
    assert err.field == "controllers[0].params.N2"


def test_parameter_value_follows_the_ros2_types():
    assert parameter_value("N2", [5, 6], [10, 10]) == [5, 6]
    assert parameter_value("u_max", [19, 9.5], [20.0, 10.0]) == [19.0, 9.5]
    assert parameter_value("anti_windup", True, False) is True
    assert parameter_value("qp_eps", 1, 1e-6) == 1.0
    for name, value, current, words in (
            ("anti_windup", 1, False, "expected a boolean"),
            ("nash_max_iter", 2.0, 50, "expected an integer"),
            ("nash_max_iter", True, 50, "expected an integer"),
            ("qp_eps", "small", 1e-6, "expected a number"),
            ("N2", [], [10, 10], "expected a list of integers"),
            ("N2", [1, "x"], [10, 10], "N2[1]: expected an integer")):
        with pytest.raises(FieldError, match=words.replace("[", r"\[")) as info:
            parameter_value(name, value, current)
        assert info.value.field == name


def test_changed_fields_are_the_reconfigure_arguments():
    epsac = EpsacController()
    assert changed_fields(epsac.config, {"strategy": "selfish"}) == {"strategy": "selfish"}
    assert changed_fields(epsac.config, {"strategy": "solidary", "N2": [20, 10]}) == {
        "N2": [20, 10]}
    fields = changed_fields(epsac.config, {"noise_d.psi": [1.0, -0.5]})
    assert fields == {"noise_d": [[1.0, -2.0, 1.0], [1.0, -0.5]]}
    lqr = LqrController()
    assert changed_fields(lqr.config, {"r_diag": [0.1, 0.05]}) == {"r_diag": [0.1, 0.05]}
    with pytest.raises(FieldError) as info:
        changed_fields(lqr.config, {"strategy": "selfish"})
    assert info.value.field == "strategy"
