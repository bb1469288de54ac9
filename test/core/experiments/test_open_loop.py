"""Open loop on a recorded run: fed its own run, a controller answers with the recorded
commands; another controller answers otherwise; scheduled changes apply at their sample."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from experiments.controller_spec import choose_controller, with_controller
from experiments.open_loop import open_loop, sample_indices
from experiments.runner import run_controller
from experiments.scenario_file import resolve_scenario
from heli_contract.controller import make_controller


@pytest.fixture(scope="module")
def smoke():
    return resolve_scenario("smoke")


def _fresh(result):
    spec = result.controller
    return make_controller(spec.type, spec.params)


@pytest.mark.parametrize("name", ["lqr", "solidary-clipping", "selfish-constrained"])
def test_its_own_run_gives_the_recorded_commands(smoke, name):
    result = run_controller(smoke, smoke.controller(name))
    data, diagnostics = open_loop(result.data, _fresh(result), smoke.Ts, result.scenario)
    assert np.max(np.abs(data.command - result.data.command)) <= 1e-12
    assert np.array_equal(data.command_stamps_ns, result.data.command_stamps_ns)
    assert np.allclose(data.requested, result.data.requested, rtol=0, atol=1e-12)
    assert len(diagnostics) == len(result.diagnostics)
    for field in ("stamps_ns", "position", "velocity", "setpoint", "disturbance"):
        assert np.array_equal(getattr(data, field), getattr(result.data, field)), field


def test_another_controller_answers_otherwise(smoke):
    result = run_controller(smoke, smoke.controller("solidary-clipping"))
    spec = choose_controller("lqr", Ts=smoke.Ts)
    data, _ = open_loop(result.data, make_controller("lqr", spec.params), smoke.Ts)
    assert np.max(np.abs(data.command - result.data.command)) > 0.5
    # before the first setpoint step both hold the operating point (nearly)
    assert np.array_equal(data.position, result.data.position)


def test_scheduled_changes_apply_at_their_sample():
    switch = resolve_scenario("switch_strategy")
    result = run_controller(switch, switch.controllers[0])
    own = result.scenario.controllers[0]
    data, diagnostics = open_loop(result.data, _fresh(result), switch.Ts, result.scenario)
    assert np.max(np.abs(data.command - result.data.command)) <= 1e-12
    assert diagnostics[499]["strategy"] == "solidary" and diagnostics[500]["strategy"] == "selfish"
    without = with_controller(result.scenario, own, own.name, parameter_changes=False)
    kept, diagnostics = open_loop(result.data, _fresh(result), switch.Ts, without)
    assert np.array_equal(kept.command[:500], result.data.command[:500])
    assert np.max(np.abs(kept.command[500:] - result.data.command[500:])) > 0.1
    assert {d["strategy"] for d in diagnostics} == {"solidary"}


def test_a_run_off_its_samples_is_refused(smoke):
    result = run_controller(smoke, smoke.controller("lqr"))
    stamps = result.data.stamps_ns.copy()
    stamps[5:] += 3_000  # 3 µs late from sample 5 on
    late = dataclasses.replace(result.data, stamps_ns=stamps,
                               command_stamps_ns=stamps[:-1].copy())
    with pytest.raises(ValueError, match=r"joint_states: stamps up to 3e-06 s off the samples"
                       r" of Ts=0.01 s"):
        open_loop(late, _fresh(result), smoke.Ts)
    assert sample_indices(result.data, smoke.Ts).tolist() == list(range(smoke.n_steps + 1))
