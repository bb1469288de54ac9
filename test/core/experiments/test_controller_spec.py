"""``--controller SPEC``: the grammar, what each base names, parameters in their ROS 2
types, one-line refusals naming the field, and the recorded scenario with the controller
replaced."""

from __future__ import annotations

import pytest

from experiments.controller_spec import (
    ControllerChoiceError,
    choose_controller,
    parse_value,
    split_spec,
    with_controller,
)
from experiments.runner import run_controller
from experiments.scenario import ParameterEvent
from experiments.scenario_file import resolve_scenario
from heli_contract.controller import make_controller


def _recorded(scenario: str, controller: str):
    """The resolved scenario of a recorded run (as its run.yaml holds it)."""
    shipped = resolve_scenario(scenario)
    return run_controller(shipped, shipped.controller(controller)).scenario


@pytest.fixture(scope="module")
def recorded():
    return _recorded("smoke", "solidary-clipping")


def test_split_spec_keeps_lists_whole():
    assert split_spec("epsac") == ("epsac", [])
    assert split_spec("epsac:strategy=selfish, N2=[20, 20],u_max=[19,9]") == (
        "epsac", [("strategy", "selfish"), ("N2", "[20, 20]"), ("u_max", "[19,9]")])


@pytest.mark.parametrize(("text", "value"), [
    ("selfish", "selfish"), ("'selfish'", "selfish"), ("true", True), ("False", False),
    ("20", 20), ("1e-3", 1e-3), ("-2.5", -2.5), ("inf", float("inf")),
    ("[20, 20]", [20, 20]), ("[19.0,9]", [19.0, 9]), ("[]", []), ("[a, b]", ["a", "b"]),
])
def test_parse_value(text, value):
    assert parse_value(text) == value
    assert type(parse_value(text)) is type(value)


@pytest.mark.parametrize(("text", "needle"), [
    (":strategy=selfish", "expected BASE[:NAME=VALUE,...]"),
    ("epsac:strategy", "strategy: expected NAME=VALUE"),
    ("epsac:=selfish", "expected NAME=VALUE"),
    ("epsac:strategy=selfish,strategy=solidary", "strategy: given twice"),
    ("epsac:N2=[20,20", "parameters: a '[' without its ']'"),
    ("epsac:N2=20]", "a ']' without its '['"),
    ("epsac:N2=[[1],[2]]", "N2: '[1]': a list inside a list"),
    ("epsac:strategy=", "strategy: an empty value"),
])
def test_malformed_specs_are_refused_in_one_line(text, needle):
    with pytest.raises(ControllerChoiceError) as info:
        choose_controller(text, Ts=0.01)
    message = str(info.value)
    assert message.startswith(f"--controller {text}: ") and "\n" not in message
    assert needle in message


def test_a_type_is_its_defaults_at_the_recorded_Ts():
    spec = choose_controller("lqr", Ts=0.02)
    assert (spec.name, spec.type, spec.label) == ("lqr", "lqr", None)
    assert spec.params == make_controller("lqr", {"Ts": 0.02}).config.as_dict()


def test_the_recorded_name_is_the_recorded_configuration(recorded):
    own = recorded.controllers[0]
    spec = choose_controller("solidary-clipping", Ts=recorded.Ts, recorded=own)
    assert spec == own  # name, type, full configuration and label


def test_the_recorded_name_comes_before_a_type():
    own = _recorded("smoke", "lqr").controllers[0]
    spec = choose_controller("lqr", Ts=0.01, recorded=own)
    assert spec.label == "LQR (discrete design)" == own.label


def test_a_controller_of_a_shipped_scenario():
    spec = choose_controller("exp2_constrained/selfish-constrained", Ts=0.01)
    assert spec.name == "selfish-constrained" and spec.type == "epsac"
    assert (spec.params["strategy"], spec.params["constraints"]) == ("selfish", "constrained")


def test_parameters_take_their_ros2_names_and_types():
    spec = choose_controller("epsac:strategy=selfish,constraints=constrained,N2=[20,20],"
                             "u_max=[19,9],model_num.theta.v_mp=[1.7]", Ts=0.01)
    assert spec.name == ("epsac_strategy-selfish_constraints-constrained_N2-20-20"
                         "_u_max-19-9_model_num.theta.v_mp-1.7")
    assert spec.params["N2"] == [20, 20]
    assert spec.params["u_max"] == [19.0, 9.0] and all(
        isinstance(v, float) for v in spec.params["u_max"])
    assert spec.params["model_num"][0][0] == [1.7]
    assert make_controller("epsac", spec.params).config.as_dict() == spec.params


def test_name_overrides_the_default_and_parameters_drop_the_label(recorded):
    own = recorded.controllers[0]
    spec = choose_controller("solidary-clipping:N2=[20,20]", Ts=0.01, recorded=own,
                             name="long-horizon")
    assert spec.name == "long-horizon" and spec.label is None
    assert spec.params["N2"] == [20, 20] and spec.params["strategy"] == "solidary"


def test_a_controller_file(tmp_path):
    path = tmp_path / "ctrl.yaml"
    path.write_text("name: slow\ntype: epsac\nlabel: slow EPSAC\nparams:\n  N2: [30, 30]\n")
    spec = choose_controller(f"{path}:strategy=selfish", Ts=0.01)
    assert spec.name == "slow_strategy-selfish" and spec.params["N2"] == [30, 30]
    assert spec.params["strategy"] == "selfish"
    assert choose_controller(str(path), Ts=0.01).label == "slow EPSAC"


@pytest.mark.parametrize(("text", "field", "needle"), [
    ("pid", "name", "pid: not a controller type (epsac, lqr), SCENARIO/CONTROLLER or a"
                    " controller file (.yaml)"),
    ("selfish-constrained", "name", "did you mean "),
    ("smoke/pid", "name", "pid: not a controller of smoke (has: lqr, solidary-clipping,"
                          " selfish-constrained)"),
    ("nowhere/pid", "", "nowhere: not a scenario"),
    ("missing.yaml", "", "missing.yaml: no such controller file"),
    ("epsac:stratgy=selfish", "stratgy", "stratgy: unknown parameter (did you mean"
                                         " 'strategy'?)"),
    ("epsac:N2=20", "N2", "N2: expected a list of integers (the parameter is an array,"
                          " now [10, 10]), got 20"),
    ("epsac:strategy=greedy", "strategy", "strategy: must be one of"),
    ("epsac:Nu=[15,15]", "Nu", "Nu[0]: must be <= N2"),
    ("epsac:Ts=0.02", "Ts", "Ts: the sampling time is the scenario's Ts"),
    ("lqr:anti_windup=1", "anti_windup", "anti_windup: expected a boolean"),
])
def test_refusals_name_the_field(text, field, needle):
    with pytest.raises(ControllerChoiceError) as info:
        choose_controller(text, Ts=0.01)
    assert str(info.value).startswith(f"--controller {text}: ")
    assert needle in str(info.value)
    assert info.value.field == field


def test_a_shipped_name_without_its_scenario_says_which_to_give():
    with pytest.raises(ControllerChoiceError) as info:
        choose_controller("selfish-constrained", Ts=0.01)
    assert "exp2_constrained/selfish-constrained" in str(info.value)
    assert "smoke/selfish-constrained" in str(info.value)


def test_a_file_refusal_names_file_line_and_field(tmp_path):
    path = tmp_path / "ctrl.yaml"
    path.write_text("name: slow\ntype: epsac\nparams:\n  N2: [0, 30]\n")
    with pytest.raises(ControllerChoiceError) as info:
        choose_controller(str(path), Ts=0.01)
    assert "N2[0]: must be >= 1, got 0" in str(info.value)
    path.write_text("name: slow\ntype: pid\n")
    with pytest.raises(ControllerChoiceError) as info:
        choose_controller(str(path), Ts=0.01)
    assert f"--controller {path}: {path}:2: type: 'pid' is not one of: epsac, lqr" == \
        str(info.value)


def test_a_scenario_file_says_to_name_one_of_its_controllers(scenario_dir):
    path = scenario_dir / "smoke.yaml"
    with pytest.raises(ControllerChoiceError) as info:
        choose_controller(str(path), Ts=0.01)
    assert f"name one of its controllers as {path}/NAME (has: lqr, solidary-clipping," \
        " selfish-constrained)" in str(info.value)
    assert choose_controller(f"{path}/lqr", Ts=0.01).label == "LQR (discrete design)"


def test_a_Ts_other_than_the_recorded_is_refused(recorded):
    own = recorded.controllers[0]
    with pytest.raises(ControllerChoiceError, match=r"Ts: 0.01 s differs from the recorded"
                       r" run's Ts=0.02 s"):
        choose_controller("solidary-clipping", Ts=0.02, recorded=own)


def test_an_invalid_name_is_refused():
    with pytest.raises(ControllerChoiceError, match=r"--name -x: not a valid controller name"):
        choose_controller("lqr", Ts=0.01, name="-x")


def test_with_controller_replaces_the_controller_and_keeps_the_events(recorded):
    spec = choose_controller("lqr", Ts=recorded.Ts)
    scenario = with_controller(recorded, spec, "lqr")
    assert scenario.controllers == (spec,)
    assert scenario.events == recorded.events and scenario.windows == recorded.windows


def test_recorded_parameter_changes_must_suit_the_controller():
    recorded = _recorded("switch_strategy", "solidary-to-selfish")
    spec = choose_controller("lqr", Ts=recorded.Ts)
    with pytest.raises(ControllerChoiceError) as info:
        with_controller(recorded, spec, "lqr")
    message = str(info.value)
    assert message.startswith("--controller lqr: the recorded run's scheduled parameter"
                              " changes do not apply: ")
    assert "events[2].values.strategy: lqr (lqr): strategy: unknown parameter" in message
    assert message.endswith("(--no-parameter-changes leaves them out)")
    kept = with_controller(recorded, spec, "lqr", parameter_changes=False)
    assert not any(isinstance(ev, ParameterEvent) for ev in kept.events)
    assert len(kept.events) == len(recorded.events) - 1
