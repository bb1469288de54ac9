"""Scenario files: the shipped ones load; every kind of bad input is refused by name."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.scenario import ScenarioError, scenario_signals
from experiments.scenario_file import load_scenario, parse_scenario, scenario_from_mapping
from heli_contract.validation import FieldError


@pytest.mark.parametrize("name", ["exp1_lqr_vs_clipping", "exp2_constrained", "smoke"])
def test_shipped_scenarios_load(scenario_dir, name):
    sc = load_scenario(scenario_dir / f"{name}.yaml")
    assert sc.name == name
    assert sc.n_steps == round(sc.duration / sc.Ts)
    assert sc.table2_window is None or sc.table2_window in sc.windows


def test_exp2_names_the_table_ii_controllers(scenario_dir):
    sc = load_scenario(scenario_dir / "exp2_constrained.yaml")
    assert {c.name for c in sc.controllers} == {
        "solidary-clipping", "selfish-constrained", "solidary-constrained"}
    t0, _ = sc.windows[sc.table2_window]
    assert t0 == pytest.approx(10.5)


def _refused(write_scenario, text) -> ScenarioError:
    path = write_scenario(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert str(path) in str(err)
    return err


def test_unknown_key_names_field_and_line(write_scenario, minimal_text):
    text = minimal_text.replace("Ts: 0.01\n", "Ts: 0.01\nsample_rate: 100\n")
    err = _refused(write_scenario, text)
    assert err.field == "sample_rate"
    assert err.line == 4
    assert "unknown key" in err.reason
    assert ":4: sample_rate: unknown key" in str(err)


def test_unknown_nested_key(write_scenario, minimal_text):
    text = minimal_text.replace("axis: pitch,", "axis: pitch, when: 3,")
    err = _refused(write_scenario, text)
    assert err.field == "events[0].when"
    assert err.line == 7


def test_wrong_type(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("duration: 1.0", "duration: ten"))
    assert err.field == "duration"
    assert err.line == 2
    assert "expected a number" in err.reason


def test_boolean_is_not_a_number(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("value: 0.1}", "value: true}"))
    assert err.field == "events[0].value"


def test_integer_beyond_float_range_is_refused_by_name(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("duration: 1.0", "duration: 1" + "0" * 400))
    assert err.field == "duration"
    assert err.line == 2
    assert "must be finite" in err.reason


def test_duration_shorter_than_one_sample_is_refused(write_scenario, minimal_text):
    # duration/Ts = 1e-10 passes the whole-number test as 0 samples: nothing to run.
    text = minimal_text.replace("duration: 1.0", "duration: 1.0e-12")
    text = text.split("events:")[0] + "controllers:" + text.split("controllers:")[1]
    text = text.replace("all: [0.0, 1.0]", "all: [0.0, 1.0e-12]")
    err = _refused(write_scenario, text)
    assert err.field == "duration"
    assert err.line == 2
    assert "at least one sample" in err.reason


def test_event_after_end(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("at: 0.5", "at: 1.5"))
    assert err.field == "events[1].at"
    assert err.line == 8
    assert "after the end" in err.reason


def test_event_at_the_end_is_refused(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("at: 0.5", "at: 1.0"))
    assert err.field == "events[1].at"


def test_negative_duration(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("duration: 0.1}", "duration: -0.1}"))
    assert err.field == "events[1].duration"
    assert err.line == 8
    assert ">= 0" in err.reason


def test_negative_scenario_duration(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("duration: 1.0", "duration: -1.0"))
    assert err.field == "duration"


def test_disturbance_needs_duration_and_setpoint_has_none(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace(", duration: 0.1}", "}"))
    assert err.field == "events[1]"
    err = _refused(write_scenario, minimal_text.replace("value: 0.1}", "value: 0.1, duration: 1}"))
    assert err.field == "events[0].duration"


def test_bad_choices(write_scenario, minimal_text):
    assert _refused(write_scenario, minimal_text.replace("axis: pitch", "axis: roll")).field \
        == "events[0].axis"
    assert _refused(write_scenario, minimal_text.replace("type: epsac", "type: pid")).field \
        == "controllers[0].type"
    assert _refused(write_scenario, minimal_text.replace("identified", "datasheet")).field \
        == "plant.parameter_set"


def test_window_checks(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("all: [0.0, 1.0]", "all: [0.0, 2.0]"))
    assert err.field == "windows.all[1]"
    err = _refused(write_scenario, minimal_text.replace("all: [0.0, 1.0]", "all: [0.5, 0.5]"))
    assert err.field == "windows.all[1]"
    err = _refused(write_scenario, minimal_text.replace("table2_window: all", "table2_window: z"))
    assert err.field == "table2_window"


def test_duration_must_be_whole_samples(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("duration: 1.0", "duration: 1.005"))
    assert err.field == "duration"


def test_duplicate_controller(write_scenario, minimal_text):
    text = minimal_text.replace(
        "controllers:\n", "controllers:\n  - {name: a, type: lqr}\n")
    err = _refused(write_scenario, text)
    assert err.field == "controllers[1].name"


def test_missing_required_key(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("Ts: 0.01\n", ""))
    assert "missing required key 'Ts'" in err.reason


def test_yaml_syntax_error_has_line(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("  all: [0.0, 1.0]", "  all: [0.0, 1.0"))
    assert err.line is not None and err.line >= 12
    assert "not valid YAML" in err.reason


def test_not_a_mapping():
    with pytest.raises(ScenarioError, match="expected a mapping"):
        parse_scenario("- 1\n- 2\n")


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read file"):
        load_scenario(tmp_path / "nope.yaml")


def test_as_dict_round_trip(minimal_text):
    sc = parse_scenario(minimal_text)
    again = scenario_from_mapping(sc.as_dict())
    assert again.as_dict() == sc.as_dict()


def test_signals_hold_setpoints_and_time_disturbances(minimal_text):
    sc = parse_scenario(minimal_text)
    t, r, tau = scenario_signals(sc)
    assert t.shape == (101,) and r.shape == (101, 2) and tau.shape == (101, 2)
    # The pitch setpoint acts from the sample at 0.1 s on, and is held.
    assert np.all(r[:10, 0] == 0.0) and np.all(r[10:, 0] == 0.1)
    assert np.all(r[:, 1] == 0.0)
    # The yaw disturbance acts over [0.5, 0.6): samples 50..59 exactly.
    assert np.flatnonzero(tau[:, 1]).tolist() == list(range(50, 60))
    assert np.all(tau[50:60, 1] == 0.02) and np.all(tau[:, 0] == 0.0)


def test_a_refused_value_is_carried_with_its_field(write_scenario, minimal_text):
    err = _refused(write_scenario, minimal_text.replace("value: 0.02,", "value: .inf,"))
    assert (err.field, err.value, err.line) == ("events[1].value", float("inf"), 8)
    assert isinstance(err, FieldError)
    err = _refused(write_scenario, minimal_text.replace("type: epsac", "type: pid"))
    assert (err.field, err.value) == ("controllers[0].type", "pid")
