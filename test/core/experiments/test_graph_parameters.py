"""The node parameters of a graph run (experiments.graph_parameters): each node's
parameters rebuild the plant and the controller the in-process runner builds, refusals
name the field, and the parameter file reads back as the same values."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from epsac_controller.config import EpsacConfig
from experiments.graph_parameters import (
    loop_parameters,
    parameter_file_text,
    plant_parameters,
)
from experiments.runner import build_controller, build_plant, plain, run_controller
from experiments.scenario import ScenarioError
from experiments.scenario_file import resolve_scenario, shipped_scenarios
from heli_sim.node_parameters import plant_from_parameters
from lqr_controller.config import LqrConfig

CONFIG_CLASSES = {"epsac": EpsacConfig, "lqr": LqrConfig}
RUNS = [(name, c.name) for name in shipped_scenarios()
        for c in resolve_scenario(name).controllers]
NODE_ONLY = ("mode", "use_sim_time")  # parameters of the node, not of the configuration


@pytest.mark.parametrize(("scenario", "controller"), RUNS, ids=[f"{s}-{c}" for s, c in RUNS])
def test_the_nodes_parameters_build_what_the_runner_builds(scenario, controller):
    s = resolve_scenario(scenario)
    spec = s.controller(controller)
    nodes = loop_parameters(scenario, controller)
    node = {"epsac": "epsac", "lqr": "lqr"}[spec.type]
    assert list(nodes) == ["heli_sim", node, "scenario_node"]
    for params in nodes.values():
        assert params["mode"] == "lockstep" and params["use_sim_time"] is True
    assert nodes["scenario_node"] == {"scenario": scenario, "controller": controller,
                                      "mode": "lockstep", "use_sim_time": True}
    # the controller: the node's configuration from its parameters is the runner's
    control = {k: v for k, v in nodes[node].items() if k not in NODE_ONLY}
    _, expected = build_controller(spec, s)
    assert plain(CONFIG_CLASSES[spec.type].from_parameters(control).as_dict()) == expected
    assert control["Ts"] == s.Ts
    # the plant: the same parameters, limits, sample time and initial state
    plant, description = build_plant(s)
    name, params, config, x0 = plant_from_parameters(
        {k: v for k, v in nodes["heli_sim"].items() if k not in NODE_ONLY})
    assert name == description["parameter_set"]
    assert params.as_dict() == description["params"]
    assert config.noise_std is None  # no noise in process or in the graph: the seed is unused
    assert plain({**dataclasses.asdict(config), "seed": None}) == description["config"]
    assert np.array_equal(x0, plant.state)


def test_only_the_values_that_differ_from_the_nodes_defaults_are_given():
    nodes = loop_parameters("exp2_constrained", "selfish-constrained", "realtime")
    assert nodes["epsac"] == {"strategy": "selfish", "constraints": "constrained", "Ts": 0.01,
                              "mode": "realtime", "use_sim_time": True}
    assert nodes["heli_sim"] == {"parameter_set": "identified", "Ts": 0.01,
                                 "initial_state": [0.0, 0.0, 0.0, 0.0], "mode": "realtime",
                                 "use_sim_time": True}


def _with_plant(plant: dict) -> object:
    from experiments.scenario_file import scenario_from_mapping

    data = resolve_scenario("smoke").as_dict()
    data["plant"] = plant
    return scenario_from_mapping(data)


def test_plant_limits_go_to_the_simulator_and_overrides_it_cannot_take_are_refused():
    limited = _with_plant({"parameter_set": "table_i", "v_min": [0.0, -5.0],
                           "v_max": [15.0, 5.0]})
    params = plant_parameters(limited)
    assert params["parameter_set"] == "table_i"
    assert (params["v_min"], params["v_max"]) == ([0.0, -5.0], [15.0, 5.0])
    heavier = _with_plant({"parameter_set": "identified", "overrides": {"m_heli": 1.5}})
    with pytest.raises(ScenarioError, match=r"plant\.overrides: heli_sim_node has no "
                       r"parameter for overriding m_heli of the 'identified' set") as err:
        plant_parameters(heavier)
    assert err.value.field == "plant.overrides"


def test_a_recorded_run_whose_overrides_are_its_set_s_values_is_accepted(tmp_path):
    result = run_controller(resolve_scenario("smoke"), resolve_scenario("smoke").controller(
        "lqr"))
    run_yaml = tmp_path / "run.yaml"
    run_yaml.write_text(yaml.safe_dump(result.run_yaml()), encoding="utf-8")
    assert resolve_scenario(str(run_yaml)).plant.overrides  # every value, as recorded
    nodes = loop_parameters(str(run_yaml))
    assert nodes["heli_sim"]["parameter_set"] == "identified"
    assert nodes["scenario_node"]["controller"] == "lqr"


@pytest.mark.parametrize(("args", "field", "match"), [
    (("smoke", "nobody"), "controller", r"'nobody' is not a controller of scenario 'smoke' "
                                        r"\(controllers: lqr, solidary-clipping"),
    (("smoke", "", "fast"), "mode", r"must be one of lockstep, realtime, got 'fast'"),
    (("no_such_scenario",), "", r"no such scenario"),
])
def test_refusals_name_the_argument(args, field, match):
    with pytest.raises(ScenarioError, match=match) as err:
        loop_parameters(*args)
    assert err.value.field == field


def test_the_parameter_file_has_a_section_per_node_and_nested_names():
    text = parameter_file_text({"epsac": {"model_num.theta.v_mp": [1.5], "N2": [12, 12],
                                          "strategy": "selfish"},
                                "heli_sim": {"Ts": 0.01}}, comment="one run\nof smoke")
    assert text.startswith("# one run\n# of smoke\n")
    assert "N2: [12, 12]" in text  # arrays in flow style
    assert yaml.safe_load(text) == {
        "epsac": {"ros__parameters": {"model_num": {"theta": {"v_mp": [1.5]}},
                                      "N2": [12, 12], "strategy": "selfish"}},
        "heli_sim": {"ros__parameters": {"Ts": 0.01}}}
