"""The scenario player (what a scenario node publishes) and its parameter file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from experiments.player import ScenarioPlayer, load_node_parameters, scenario_from_parameters
from experiments.scenario import ScenarioError, scenario_signals
from experiments.scenario_file import load_scenario
from experiments.scenario_node_parameters import SCENARIO_NODE_PARAMETERS
from heli_contract.parameters import defaults
from heli_contract.validation import FieldError

CONFIG = Path(__file__).resolve().parents[3] / "src" / "experiments" / "config"


def test_messages_are_sent_at_t0_and_on_change(scenario_dir):
    sc = load_scenario(scenario_dir / "smoke.yaml")
    player = ScenarioPlayer(sc)
    sent = {k: player.messages_at(k) for k in range(player.n_steps + 1)}
    sent = {k: v for k, v in sent.items() if v}
    assert sent == {
        0: [("setpoint", (0.0, 0.0)), ("disturbance", (0.0, 0.0))],
        20: [("setpoint", (0.1, 0.0))],
        100: [("setpoint", (0.1, 0.2))],
        150: [("disturbance", (0.0, 0.05))],
        170: [("disturbance", (0.0, 0.0))],
    }
    # Holding the last message reproduces the runner's signals at every sample.
    _, r, tau = scenario_signals(sc)
    held = {"setpoint": None, "disturbance": None}
    for k in range(player.n_steps + 1):
        for topic, values in player.messages_at(k):
            held[topic] = values
        assert held["setpoint"] == tuple(r[k]) == player.setpoint_at(k)
        assert held["disturbance"] == tuple(tau[k]) == player.disturbance_at(k)
    with pytest.raises(ValueError, match="outside"):
        player.messages_at(player.n_steps + 1)


def test_parameter_file_maps_to_a_scenario():
    params = load_node_parameters(CONFIG / "scenario_node.yaml")
    assert params["scenario"] == "exp2_constrained"
    assert params == defaults(SCENARIO_NODE_PARAMETERS)
    sc = scenario_from_parameters(params)
    assert sc.name == "exp2_constrained"
    assert np.isclose(sc.Ts, 0.01)


def test_parameters_are_checked(tmp_path):
    with pytest.raises(ScenarioError, match="unknown parameter"):
        scenario_from_parameters({"scenario": "smoke", "rate": 100})
    with pytest.raises(ScenarioError, match="expected str"):
        scenario_from_parameters({"scenario": 3})
    with pytest.raises(ScenarioError, match="no such scenario"):
        scenario_from_parameters({"scenario": "nope"})
    bad = tmp_path / "p.yaml"
    bad.write_text("other_node:\n  ros__parameters: {scenario: smoke}\n")
    with pytest.raises(ScenarioError, match="no ros__parameters"):
        load_node_parameters(bad)


def test_refused_parameters_carry_their_name_and_value():
    for params, field, value in (({"scenario": "smoke", "rate": 100}, "rate", 100),
                                 ({"scenario": 3}, "scenario", 3)):
        with pytest.raises(FieldError) as info:
            scenario_from_parameters(params)
        assert isinstance(info.value, ScenarioError)
        assert (info.value.field, info.value.value) == (field, value)


def test_the_parameter_file_lists_every_parameter_with_its_default():
    """config/scenario_node.yaml equals the node's table: each row, its default."""
    import yaml

    doc = yaml.safe_load((CONFIG / "scenario_node.yaml").read_text(encoding="utf-8"))
    assert doc == {"/**": {"ros__parameters": defaults(SCENARIO_NODE_PARAMETERS)}}
    # Typed as the table: 10 is an integer, 10.0 a double (a ROS 2 parameter's type).
    for row in SCENARIO_NODE_PARAMETERS:
        assert type(doc["/**"]["ros__parameters"][row.name]) is type(row.default), row.name


def test_node_parameter_types_are_checked():
    with pytest.raises(ScenarioError, match="expected float"):
        scenario_from_parameters({"scenario": "smoke", "wait_timeout": 10})
    with pytest.raises(ScenarioError, match="expected int"):
        scenario_from_parameters({"scenario": "smoke", "lookahead": True})
