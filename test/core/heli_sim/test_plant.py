"""HeliPlant: saturation, stepping, end stops, quantisation, noise (issue 2)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from heli_contract import paper
from heli_sim import HeliPlant, PlantConfig, parameter_set, trim

P = parameter_set("identified")

# -- PlantConfig -----------------------------------------------------------------------


def test_defaults_are_the_papers() -> None:
    c = PlantConfig()
    assert c.Ts == paper.TS == 0.01
    assert c.v_min == (0.0, -10.0) and c.v_max == (20.0, 10.0)
    assert c.pitch_limits is None and c.encoder_resolution is None and c.noise_std is None
    assert c.seed is None and c.substeps >= 1


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [
        ("Ts", 0.0, "> 0"),
        ("Ts", -0.01, "> 0"),
        ("Ts", math.nan, "> 0"),
        ("Ts", "fast", "expected a number"),
        ("v_min", (0.0,), "pair"),
        ("v_min", (0.0, math.inf), "finite"),
        ("v_max", (20.0, -11.0), "below v_min"),
        ("v_max", "20", "pair"),
        ("pitch_limits", (0.5, -0.5), "below upper"),
        ("pitch_limits", (0.5, 0.5), "below upper"),
        ("pitch_limits", (-0.5, math.nan), "finite"),
        ("encoder_resolution", (0.0, 1e-3), "> 0"),
        ("noise_std", (-1e-3, 0.0), ">= 0"),
        ("noise_std", (None, 0.0), "numbers"),
        ("seed", -1, "non-negative integer"),
        ("seed", 1.5, "non-negative integer"),
        ("substeps", 0, ">= 1"),
        ("substeps", 2.0, ">= 1"),
        ("substeps", True, ">= 1"),
    ],
)
def test_config_refusals_name_the_field(field: str, value: object, reason: str) -> None:
    with pytest.raises(ValueError, match=rf"^{field}: .*{re.escape(reason)}"):
        PlantConfig(**{field: value})


def test_config_normalises_and_replaces() -> None:
    c = PlantConfig(v_min=[0, -5], pitch_limits=np.array([-0.5, 0.6]), seed=np.int64(3))
    assert c.v_min == (0.0, -5.0) and c.pitch_limits == (-0.5, 0.6) and c.seed == 3
    assert c.replace(Ts=0.005).Ts == 0.005 and c.replace(Ts=0.005).v_min == (0.0, -5.0)
    with pytest.raises(ValueError, match=r"^dt: unknown"):
        c.replace(dt=0.1)
    with pytest.raises(ValueError, match=r"^v_max"):
        c.replace(v_max=(10.0, -6.0))


# -- stepping and saturation -----------------------------------------------------------


def test_step_advances_time_and_returns_copies() -> None:
    plant = HeliPlant(P)
    assert plant.t == 0.0 and plant.state.tolist() == [0.0] * 4
    x = plant.step(trim(P) + np.array([0.5, 0.0]))
    assert plant.t == pytest.approx(0.01) and plant.k == 1
    assert x[2] > 0.0  # more thrust than the trim: pitch accelerates up
    x[:] = 99.0
    s = plant.state
    s[:] = 99.0
    assert plant.state[0] < 1.0
    for _ in range(99):
        plant.step(trim(P))
    assert plant.t == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("v", "applied"),
    [((30.0, -20.0), (20.0, -10.0)), ((-1.0, 11.0), (0.0, 10.0)), ((7.0, 3.0), (7.0, 3.0))],
)
def test_voltages_saturate_to_the_actuator_range(v, applied) -> None:
    sat, ref = HeliPlant(P), HeliPlant(P)
    for _ in range(20):
        x = sat.step(v)
        assert sat.applied.tolist() == list(applied)
        np.testing.assert_array_equal(x, ref.step(applied))


def test_saturation_limits_are_configurable() -> None:
    plant = HeliPlant(P, PlantConfig(v_min=(2.0, -3.0), v_max=(15.0, 4.0)))
    plant.step((30.0, -20.0))
    assert plant.applied.tolist() == [15.0, -3.0]
    plant.step((0.0, 9.0))
    assert plant.applied.tolist() == [2.0, 4.0]
    np.testing.assert_array_equal(plant.saturate((30.0, 9.0)), [15.0, 4.0])


@pytest.mark.parametrize(
    ("v", "tau", "field"),
    [
        ((math.nan, 0.0), (0.0, 0.0), "v"),
        ((1.0, math.inf), (0.0, 0.0), "v"),
        ((1.0, 2.0, 3.0), (0.0, 0.0), "v"),
        ("ab", (0.0, 0.0), "v"),
        ("12", (0.0, 0.0), "v"),
        (b"12", (0.0, 0.0), "v"),
        ((10.0, 0.0), "00", "tau"),
        ((10.0, 0.0), (math.nan, 0.0), "tau"),
        ((10.0, 0.0), (0.0,), "tau"),
        ((10.0, 0.0), None, "tau"),
    ],
)
def test_bad_inputs_refused_and_nothing_changes(v, tau, field) -> None:
    plant = HeliPlant(P, x0=[0.1, 0.2, 0.3, 0.4])
    plant.step((12.0, -3.0))
    before = (plant.state, plant.t, plant.applied)
    with pytest.raises(ValueError, match=rf"^{field}:"):
        plant.step(v, tau)
    np.testing.assert_array_equal(plant.state, before[0])
    assert plant.t == before[1]
    np.testing.assert_array_equal(plant.applied, before[2])


def test_disturbance_torque_acts_on_its_axis() -> None:
    base, pushed = HeliPlant(P), HeliPlant(P)
    v = trim(P)
    for _ in range(50):
        base.step(v)
        pushed.step(v, (0.0, 0.05))
    assert abs(base.state[1]) < 1e-12
    assert pushed.state[1] > 0.01  # positive yaw torque: positive yaw
    # …and, through nothing else at θ = 0, the pitch stays put.
    assert abs(pushed.state[0]) < 1e-12


def test_reset_and_initial_state() -> None:
    plant = HeliPlant(P, x0=[0.2, 0.0, 0.0, 0.0])
    assert plant.state[0] == 0.2
    plant.step((20.0, 0.0))
    plant.reset()
    assert plant.t == 0.0 and plant.state.tolist() == [0.0] * 4
    plant.reset([0.1, 1.0, 0.0, -1.0])
    assert plant.state.tolist() == [0.1, 1.0, 0.0, -1.0]
    with pytest.raises(ValueError, match=r"^x0: expected shape"):
        plant.reset([0.0, 0.0])
    with pytest.raises(ValueError, match=r"^x0: must be finite"):
        plant.reset([0.0, 0.0, math.nan, 0.0])
    assert plant.state.tolist() == [0.1, 1.0, 0.0, -1.0]


def test_constructor_refuses_wrong_types() -> None:
    with pytest.raises(TypeError, match=r"params"):
        HeliPlant(P.as_dict())  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"config"):
        HeliPlant(P, {"Ts": 0.01})  # type: ignore[arg-type]


# -- end stops -------------------------------------------------------------------------


def test_end_stops_clamp_pitch_and_stop_the_rate_into_them() -> None:
    cfg = PlantConfig(pitch_limits=(-0.5, 0.5))
    plant = HeliPlant(parameter_set("table_i"), cfg)
    free = HeliPlant(parameter_set("table_i"))
    for _ in range(300):  # full thrust: pitch rises into the upper stop
        x = plant.step((20.0, 0.0))
        free.step((20.0, 0.0))
        assert -0.5 <= x[0] <= 0.5
    assert free.state[0] > 1.0  # without stops it would have gone past
    assert plant.state[0] == 0.5 and plant.state[2] == 0.0
    for _ in range(300):  # no thrust: it falls onto the lower stop and rests there
        x = plant.step((0.0, 0.0))
        assert -0.5 <= x[0] <= 0.5
    assert plant.state[0] == -0.5 and plant.state[2] == 0.0
    plant.step((20.0, 0.0))  # thrust again: it leaves the stop upwards
    assert plant.state[0] > -0.5 and plant.state[2] > 0.0


def test_end_stops_do_not_act_inside_the_range() -> None:
    stopped = HeliPlant(P, PlantConfig(pitch_limits=(-1.0, 1.0)))
    free = HeliPlant(P)
    v = trim(P) + np.array([0.3, 0.0])
    for _ in range(100):
        np.testing.assert_array_equal(stopped.step(v), free.step(v))
    assert 0.0 < free.state[0] < 1.0


def test_initial_state_outside_the_stops_refused() -> None:
    with pytest.raises(ValueError, match=r"^x0: pitch .* outside pitch_limits"):
        HeliPlant(P, PlantConfig(pitch_limits=(-0.5, 0.5)), x0=[0.6, 0.0, 0.0, 0.0])


# -- measurement -----------------------------------------------------------------------


def test_measurement_is_exact_by_default() -> None:
    plant = HeliPlant(P, x0=[0.123456789, -0.98765, 0.0, 0.0])
    for _ in range(10):
        plant.step((17.0, -6.0))
        assert plant.measure().tolist() == plant.state[:2].tolist()


def test_quantisation_rounds_to_encoder_counts() -> None:
    res = (2 * np.pi / 4096, 2 * np.pi / 8192)
    plant = HeliPlant(P, PlantConfig(encoder_resolution=res), x0=[0.3, 0.0, 0.0, 0.0])
    seen = set()
    for _ in range(100):
        plant.step((19.0, -6.0))
        y, x = plant.measure(), plant.state[:2]
        counts = y / res
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
        assert np.all(np.abs(y - x) <= np.array(res) / 2 + 1e-15)
        seen.add(tuple(np.round(counts)))
    assert len(seen) > 10  # it moved through many counts


def test_noise_is_reproducible_by_seed_and_has_the_stated_spread() -> None:
    std = (0.002, 0.001)

    def samples(seed: int | None) -> np.ndarray:
        plant = HeliPlant(P, PlantConfig(noise_std=std, seed=seed), x0=[0.1, 0.2, 0.0, 0.0])
        return np.array([plant.measure() for _ in range(4000)]) - [0.1, 0.2]

    a, b, c = samples(7), samples(7), samples(8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_allclose(a.std(axis=0), std, rtol=0.05)
    assert np.all(np.abs(a.mean(axis=0)) < 4 * np.array(std) / np.sqrt(4000))
    assert abs(np.corrcoef(a.T)[0, 1]) < 0.1  # independent axes


def test_noise_does_not_touch_the_true_state() -> None:
    noisy = HeliPlant(P, PlantConfig(noise_std=(0.01, 0.01), seed=1))
    clean = HeliPlant(P)
    for _ in range(50):
        noisy.measure()
        np.testing.assert_array_equal(noisy.step((18.5, -7.0)), clean.step((18.5, -7.0)))


def test_quantisation_then_noise() -> None:
    cfg = PlantConfig(encoder_resolution=(0.01, 0.01), noise_std=(1e-3, 0.0), seed=3)
    plant = HeliPlant(P, cfg, x0=[0.123, 0.456, 0.0, 0.0])
    y = np.array([plant.measure() for _ in range(2000)])
    assert np.all(y[:, 1] == pytest.approx(0.46))  # no yaw noise: the count only
    assert y[:, 0].mean() == pytest.approx(0.12, abs=1e-4)  # noise around the count


# -- reconfigure (the simulator node's parameter changes) ---------------------------------


def test_reconfigure_keeps_state_time_and_noise_stream() -> None:
    config = PlantConfig(noise_std=(0.01, 0.01), seed=5)
    a = HeliPlant(P, config, x0=[0.1, 0.2, 0.0, 0.0])
    b = HeliPlant(P, config, x0=[0.1, 0.2, 0.0, 0.0])
    for plant in (a, b):
        plant.step((15.0, -5.0))
        plant.measure()
    a.reconfigure(config.replace(v_max=(12.0, 10.0), encoder_resolution=(1e-3, 1e-3)))
    assert a.k == b.k == 1 and a.state.tolist() == b.state.tolist()
    a.step((15.0, -5.0))
    assert a.applied.tolist() == [12.0, -5.0]  # the new limit, from this step on
    # the same run built with the new sensor from the start, given the clipped voltage
    c = HeliPlant(P, config.replace(encoder_resolution=(1e-3, 1e-3)), x0=[0.1, 0.2, 0.0, 0.0])
    c.step((15.0, -5.0))
    c.measure()
    c.step((12.0, -5.0))
    assert a.state.tolist() == c.state.tolist()
    assert a.measure().tolist() == c.measure().tolist()  # the noise stream went on


def test_reconfigure_enables_end_stops_from_the_next_step() -> None:
    plant = HeliPlant(P, PlantConfig(), x0=[0.0, 0.0, 0.0, 0.0])
    plant.reconfigure(PlantConfig(pitch_limits=(-0.05, 0.05)))
    for _ in range(100):
        plant.step((20.0, 0.0))
    assert plant.state[0] == 0.05


@pytest.mark.parametrize(("change", "field"), [
    ({"Ts": 0.02}, "Ts"), ({"substeps": 4}, "substeps"), ({"seed": 9}, "seed"),
    ({"pitch_limits": (0.2, 0.5)}, "pitch_limits"),  # the arm is at 0.1 rad: outside
])
def test_reconfigure_refuses_what_cannot_change_and_changes_nothing(change: dict,
                                                                    field: str) -> None:
    config = PlantConfig(seed=1, v_max=(15.0, 10.0))
    plant = HeliPlant(P, config, x0=[0.1, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=rf"^{field}: ") as err:
        plant.reconfigure(config.replace(v_max=(20.0, 10.0), **change))
    assert err.value.field == field  # type: ignore[attr-defined]
    assert plant.config is config
    plant.step((20.0, 0.0))
    assert plant.applied.tolist() == [15.0, 0.0]
    with pytest.raises(TypeError, match="config: expected PlantConfig"):
        plant.reconfigure({"v_max": (1.0, 1.0)})  # type: ignore[arg-type]
