"""run.yaml of a graph run from the nodes' parameters (experiments.graph_run): which node is
which, the plant, the controller's configuration, the scenario resolved as the in-process
runs resolve it, parameter changes; refusals reported, not raised."""

from __future__ import annotations

import array

import pytest

from experiments.graph_run import (
    NodeParameters,
    controller_config,
    controller_type_of,
    graph_run_yaml,
    is_scenario_node,
    is_simulator,
    parameter_change,
    plain_value,
)
from experiments.runner import run_controller
from experiments.scenario_file import resolve_scenario
from heli_contract.controller import make_controller
from heli_sim.node_parameters import DEFAULT_PARAMETERS


def _epsac_node(**fields):
    params = make_controller("epsac", fields).config.as_parameters()
    return NodeParameters("/epsac_controller", {**params, "mode": "lockstep",
                                                 "use_sim_time": True})


def _sim_node(**overrides):
    return NodeParameters("/heli_sim", {**DEFAULT_PARAMETERS, "mode": "lockstep",
                                        "publish_clock": True, **overrides})


def test_roles_are_told_from_the_parameters():
    lqr = make_controller("lqr", {}).config.as_parameters()
    assert controller_type_of(_epsac_node().values) == "epsac"
    assert controller_type_of(lqr) == "lqr"
    assert controller_type_of(["strategy", "N2"]) == "epsac"   # a subset is enough
    assert controller_type_of(["Ts", "u_min", "u_max"]) is None  # shared by both types
    assert controller_type_of(["strategy", "q_diag"]) is None    # both: ambiguous
    assert controller_type_of(_sim_node().values) is None
    assert is_simulator(_sim_node().values) and not is_simulator(_epsac_node().values)
    assert is_scenario_node({"scenario": "exp2_constrained"})
    assert not is_scenario_node({"scenario": ""}) and not is_scenario_node({"scenario": 3})


def test_controller_config_ignores_the_nodes_own_parameters_and_reads_nested_ones():
    values = dict(_epsac_node(strategy="selfish", N2=[12, 8]).values)
    values["model_num.theta.v_mp"] = array.array("d", [1.5])  # as a runtime may give it
    config = controller_config("epsac", values)
    assert config["strategy"] == "selfish" and config["N2"] == [12, 8]
    assert config["model_num"][0][0] == [1.5]
    assert "mode" not in config and "use_sim_time" not in config
    with pytest.raises(ValueError, match="N2"):
        controller_config("epsac", {"N2": [0, 10]})


def test_graph_run_yaml_has_the_in_process_schema_and_values():
    scenario = resolve_scenario("exp2_constrained")
    spec = scenario.controller("selfish-constrained")
    in_process = run_controller(scenario, spec).run_yaml()
    sim = _sim_node(seed=-1)  # the scenario's plant has no seed (heli_sim's default has)
    doc = graph_run_yaml("graph_run", sim=sim, controller=_epsac_node(**dict(spec.params)),
                         scenario=scenario, nodes=[sim, _epsac_node(**dict(spec.params))])
    assert list(doc)[:len(in_process)] == list(in_process)
    for key in ("format", "semantics", "scenario_name", "controller_name", "plant",
                "controller", "scenario"):
        assert doc[key] == in_process[key], key
    assert doc["run"] == "graph_run" and doc["recorded_from"] == "graph"
    assert doc["graph"]["simulator"] == "/heli_sim"
    assert doc["graph"]["controller"] == "/epsac_controller"
    assert doc["graph"]["nodes"]["/heli_sim"]["mode"] == "lockstep"
    assert doc["graph"]["problems"] == [] and doc["parameter_changes"] == []


def test_the_scenario_takes_the_simulators_plant_and_initial_state():
    scenario = resolve_scenario("exp2_constrained")
    doc = graph_run_yaml("r", sim=_sim_node(parameter_set="table_i", v_max=[22.0, 10.0],
                                            initial_state=[0.1, 0.0, 0.0, 0.0]),
                         controller=_epsac_node(strategy="solidary"), scenario=scenario)
    assert doc["plant"]["parameter_set"] == "table_i"
    assert doc["scenario"]["plant"]["parameter_set"] == "table_i"
    assert doc["scenario"]["plant"]["overrides"] == doc["plant"]["params"]
    assert doc["scenario"]["initial_state"] == [0.1, 0.0, 0.0, 0.0]
    assert doc["scenario"]["plant"]["v_max"] == [22.0, 10.0]  # not heli_sim's default
    assert "v_min" not in doc["scenario"]["plant"]           # the default, left unset
    assert doc["controller_name"] == "solidary-clipping"   # the scenario's with this config
    assert [c["name"] for c in doc["scenario"]["controllers"]] == ["solidary-clipping"]
    assert doc["scenario"]["controllers"][0]["label"] == "solidary, clipping"


def test_a_controller_matching_no_scenario_controller_is_named_by_its_type_or_the_parameter():
    scenario = resolve_scenario("exp2_constrained")
    node = _epsac_node(strategy="selfish", constraints="clipping")
    assert graph_run_yaml("r", controller=node, scenario=scenario)["controller_name"] == "epsac"
    named = graph_run_yaml("r", controller=node, scenario=scenario, controller_name="mine")
    assert named["controller_name"] == "mine"
    assert named["scenario"]["controllers"][0]["name"] == "mine"


def test_what_cannot_be_mapped_is_a_problem_not_an_error():
    doc = graph_run_yaml("r", sim=_sim_node(substeps=0),
                         controller=NodeParameters("/c", {"strategy": "greedy"}),
                         nodes=[])
    assert doc["plant"] is None and doc["controller"] is None and doc["scenario"] is None
    problems = doc["graph"]["problems"]
    assert any(p.startswith("/heli_sim: plant: ") and "substeps" in p for p in problems)
    assert any(p.startswith("/c: controller: ") and "strategy" in p for p in problems)
    unknown = graph_run_yaml("r", controller=NodeParameters("/x", {"gain": 1.0}))
    assert "no registered controller type" in unknown["graph"]["problems"][0]


def test_parameter_change_lists_new_changed_and_deleted_values():
    before = {"strategy": "solidary", "N2": [10, 10], "gone": 1}
    after = {"strategy": "selfish", "N2": array.array("q", [10, 10]), "new": True}
    assert parameter_change(20.0, "/epsac", before, after) == {
        "at": 20.0, "kind": "parameters", "node": "/epsac",
        "values": {"gone": None, "new": True, "strategy": "selfish"}}
    assert parameter_change(1.0, "/epsac", before, dict(before)) is None
    assert plain_value(array.array("d", [1.0, 2.0])) == [1.0, 2.0]
