"""The in-process runner: one-step semantics, event timing, determinism, refusals."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from experiments.runner import build_controller, build_plant, run_controller, run_name
from experiments.scenario import ControllerSpec, ScenarioError
from experiments.scenario_file import load_scenario, scenario_from_mapping


@pytest.fixture(scope="module")
def smoke(request):
    from pathlib import Path

    path = (Path(__file__).resolve().parents[3] / "src" / "experiments" / "config"
            / "scenarios" / "smoke.yaml")
    return load_scenario(path)


@pytest.fixture(scope="module")
def smoke_runs(smoke):
    return {c.name: run_controller(smoke, c) for c in smoke.controllers}


def test_shapes_and_names(smoke, smoke_runs):
    n = smoke.n_steps
    for name, res in smoke_runs.items():
        d = res.data
        assert res.name == run_name(smoke, smoke.controller(name)) == f"smoke__{name}"
        assert d.stamps_ns.shape == (n + 1,) and d.command.shape == (n, 2)
        assert len(res.diagnostics) == n
        assert np.array_equal(d.command_stamps_ns, d.stamps_ns[:-1])
        assert d.stamps_ns[1] - d.stamps_ns[0] == 10_000_000


def test_command_at_tk_is_applied_over_the_next_interval(smoke, smoke_runs):
    """Replaying the recorded commands and disturbances open loop reproduces every state."""
    from heli_sim import HeliPlant, PlantConfig, parameter_set

    res = smoke_runs["solidary-clipping"]
    d = res.data
    plant = HeliPlant(parameter_set("identified"), PlantConfig(Ts=smoke.Ts),
                      x0=list(smoke.initial_state))
    for k in range(smoke.n_steps):
        assert np.array_equal(plant.measure(), d.position[k])
        plant.step(d.command[k], d.disturbance[k])
    assert np.array_equal(plant.measure(), d.position[-1])


def test_events_take_effect_at_their_sample(smoke, smoke_runs):
    d = smoke_runs["lqr"].data
    # pitch setpoint 0.1 rad from 0.2 s (sample 20), yaw 0.2 rad from 1.0 s (sample 100)
    assert np.all(d.setpoint[:20, 0] == 0.0) and np.all(d.setpoint[20:, 0] == 0.1)
    assert np.all(d.setpoint[:100, 1] == 0.0) and np.all(d.setpoint[100:, 1] == 0.2)
    # yaw disturbance 0.05 N·m over [1.5, 1.7): samples 150..169
    assert np.flatnonzero(d.disturbance[:, 1]).tolist() == list(range(150, 170))
    # Almost nothing moves before the first event: the controllers hold the paper's
    # operating point (18.05, -7.5) V, a hair off the identified plant's trim.
    assert np.max(np.abs(d.position[:20])) < 1e-4
    assert np.max(np.abs(d.position[20:100, 0])) > 0.05
    # The disturbance pushes yaw off its setpoint while it acts.
    assert abs(d.error[169, 1]) > abs(d.error[149, 1])


def test_runs_are_deterministic(smoke, smoke_runs):
    spec = smoke.controller("selfish-constrained")
    again = run_controller(smoke, spec).data
    first = smoke_runs["selfish-constrained"].data
    for field in ("position", "velocity", "command", "requested", "setpoint", "disturbance"):
        assert np.array_equal(getattr(first, field), getattr(again, field)), field


def test_requested_and_applied_voltages_are_recorded(smoke_runs):
    clip = smoke_runs["solidary-clipping"]
    d = clip.data
    applied = np.array([[dg["applied_v_mp"], dg["applied_v_my"]] for dg in clip.diagnostics])
    assert np.array_equal(applied, d.command)
    # The yaw step makes clipping ask for more than 10 V: requested and applied differ.
    assert np.max(np.abs(d.requested[:, 1])) > 10.0
    assert np.all((d.command[:, 1] >= -10.0) & (d.command[:, 1] <= 10.0))


def test_resolved_scenario_repeats_the_run(smoke, smoke_runs):
    """run.yaml's scenario (full controller config, every plant value) runs identically."""
    res = smoke_runs["solidary-clipping"]
    resolved = scenario_from_mapping(res.run_yaml()["scenario"])
    assert len(resolved.controllers) == 1
    again = run_controller(resolved, resolved.controllers[0])
    assert np.array_equal(again.data.position, res.data.position)
    assert res.run_yaml()["plant"]["params"] == resolved.plant.overrides


def test_lqr_default_design_is_discrete(smoke_runs):
    config = smoke_runs["lqr"].controller.params
    assert config["design"] == "discrete"


def test_refused_controller_parameter_names_the_field(smoke):
    bad = ControllerSpec(name="x", type="epsac", params={"strategy": "greedy"})
    sc = dataclasses.replace(smoke, controllers=(bad,))
    with pytest.raises(ScenarioError) as info:
        build_controller(bad, sc)
    assert info.value.field == "controllers[0].params.strategy"
    assert "greedy" in str(info.value)
    unknown = ControllerSpec(name="y", type="lqr", params={"horizon": 3})
    sc = dataclasses.replace(smoke, controllers=(unknown,))
    with pytest.raises(ScenarioError, match="horizon"):
        build_controller(unknown, sc)


def _refused_params(write_scenario, minimal_text, extra: str):
    """The scenario with ``extra`` in its controller's params, and build_controller's error."""
    text = minimal_text.replace("params: {strategy: solidary}",
                                f"params: {{strategy: solidary, {extra}}}")
    sc = load_scenario(write_scenario(text))
    with pytest.raises(ScenarioError) as info:
        build_controller(sc.controllers[0], sc)
    return sc, info


def test_refused_controller_parameter_has_its_line(write_scenario, minimal_text):
    sc, info = _refused_params(write_scenario, minimal_text, "N2: 0")
    assert info.value.field == "controllers[0].params.N2"
    assert info.value.line == 10
    assert f"{sc.source}:10: controllers[0].params.N2: a: N2" in str(info.value)


def test_controller_ts_must_match_the_scenario(smoke):
    spec = ControllerSpec(name="x", type="epsac", params={"Ts": 0.02})
    sc = dataclasses.replace(smoke, controllers=(spec,))
    with pytest.raises(ScenarioError, match="differs from the scenario's Ts"):
        build_controller(spec, sc)


def test_refused_plant_override(smoke):
    from experiments.scenario import PlantSpec

    sc = dataclasses.replace(smoke, plant=PlantSpec(overrides={"m_heli": -1.0}))
    with pytest.raises(ScenarioError) as info:
        run_controller(sc, sc.controllers[0])
    assert info.value.field == "plant.overrides"
    assert "m_heli" in str(info.value)


@pytest.mark.parametrize("override", ["m_heli: -1.0", "foo: 1.0"])
def test_refused_plant_override_has_its_line(write_scenario, minimal_text, override):
    text = minimal_text.replace("  parameter_set: identified\n",
                                f"  parameter_set: identified\n  overrides:\n    {override}\n")
    sc = load_scenario(write_scenario(text))
    with pytest.raises(ScenarioError) as info:
        build_plant(sc)
    assert info.value.field == "plant.overrides"
    assert info.value.line == 7
    assert f"{sc.source}:7: plant.overrides: {override.split(':')[0]}" in str(info.value)


def test_unknown_controller_parameter_names_the_field_and_its_line(write_scenario, minimal_text):
    sc, info = _refused_params(write_scenario, minimal_text, "Nuu: 2")
    assert info.value.field == "controllers[0].params.Nuu"
    assert info.value.line == 10 and info.value.value == 2
    assert str(info.value) == (f"{sc.source}:10: controllers[0].params.Nuu: a: Nuu: unknown"
                               " EpsacConfig field (did you mean 'Nu'?)")


def test_the_controller_gets_the_measurement_it_declares(smoke, smoke_runs):
    """LQR (measurement "state") answers the state, EPSAC ("outputs") the angles alone:
    replaying a run's measurements through a fresh controller gives its commands."""
    from heli_contract.controller import make_controller

    for name in ("lqr", "solidary-clipping"):
        res = smoke_runs[name]
        ctrl = make_controller(res.controller.type, res.controller.params)
        d = res.data
        full = ctrl.measurement == "state"
        for k in range(25):
            x = np.concatenate([d.position[k], d.velocity[k]]) if full else d.position[k]
            assert np.array_equal(ctrl.step(x, d.setpoint[k]), d.command[k]), (name, k)
