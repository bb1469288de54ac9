"""The fixed-step integrator against ``solve_ivp`` (issue 2: 1e-6 rad over 10 s)."""

from __future__ import annotations

import numpy as np
import pytest

from heli_sim import HeliParams, HeliPlant, PlantConfig, parameter_set
from heli_sim.integrator import make_rk4_step
from heli_sim.plant import DEFAULT_SUBSTEPS

TS = 0.01
N = 1000  # 10 s


def _uniform_sequence(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A new voltage every sample, uniform over the actuator range, and random torques."""
    volts = rng.uniform([0.0, -10.0], [20.0, 10.0], size=(N, 2))
    torques = rng.normal(0.0, 0.05, size=(N, 2))
    return volts, torques


def _held_sequence(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Levels held 1-100 samples, half of them at the range's corners; strong torques."""
    levels: list[np.ndarray] = []
    while len(levels) < N:
        if rng.random() < 0.5:
            v = np.where(rng.random(2) < 0.5, [0.0, -10.0], [20.0, 10.0])
        else:
            v = rng.uniform([0.0, -10.0], [20.0, 10.0])
        levels += [v] * int(rng.integers(1, 100))
    torques = np.repeat(rng.normal(0.0, 0.2, size=(N // 50, 2)), 50, axis=0)
    return np.array(levels[:N]), torques


def _simulate(params: HeliParams, x0, volts, torques, substeps: int = DEFAULT_SUBSTEPS):
    plant = HeliPlant(params, PlantConfig(Ts=TS, substeps=substeps), x0=x0)
    return np.array([plant.step(v, tau) for v, tau in zip(volts, torques, strict=True)])


@pytest.mark.parametrize("kind", ["uniform", "held"])
def test_plant_matches_solve_ivp_within_1e6_rad_over_10_s(
    params: HeliParams, kind: str, reference_solution
) -> None:
    rng = np.random.default_rng({"uniform": 11, "held": 12}[kind])
    volts, torques = (_uniform_sequence if kind == "uniform" else _held_sequence)(rng)
    x0 = np.array([0.3, -0.2, 0.0, 0.0])
    ref = reference_solution(params, x0, volts, torques, TS)
    sim = _simulate(params, x0, volts, torques)
    # The sequences move the plant well away from the start (not a trivial rest case).
    assert np.ptp(ref[:, 0]) > 0.5 and np.ptp(ref[:, 1]) > 1.0
    assert np.max(np.abs(sim[:, :2] - ref[:, :2])) < 1e-6  # rad
    assert np.max(np.abs(sim[:, 2:] - ref[:, 2:])) < 1e-5  # rad/s


def test_rk4_converges_at_fourth_order(reference_solution) -> None:
    params = parameter_set("table_i")
    rng = np.random.default_rng(21)
    volts, torques = _held_sequence(rng)
    volts, torques = volts[:300], torques[:300]
    x0 = np.zeros(4)
    ref = reference_solution(params, x0, volts, torques, TS)
    errors = [np.max(np.abs(_simulate(params, x0, volts, torques, n)[:, :2] - ref[:, :2]))
              for n in (1, 2, 4)]
    # Halving the step divides the error by about 2⁴ = 16.
    assert errors[0] / errors[1] > 10.0
    assert errors[1] / errors[2] > 10.0


def test_step_function_rejects_zero_substeps() -> None:
    with pytest.raises(ValueError, match=r"^substeps"):
        make_rk4_step(parameter_set("table_i"), TS, 0)


@pytest.mark.parametrize("substeps", [2.5, 1.0, True, "2"])
def test_step_function_rejects_non_integer_substeps(substeps: object) -> None:
    # 2.5 ran two steps of Ts / 2.5: 0.8 Ts per sample.
    with pytest.raises(ValueError, match=r"^substeps"):
        make_rk4_step(parameter_set("table_i"), TS, substeps)  # type: ignore[arg-type]
