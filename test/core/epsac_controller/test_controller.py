"""EpsacController: API, diagnostics, bad input, preview, reset, bumpless reconfigure."""

from __future__ import annotations

import json

import numpy as np
import pytest

from epsac_controller import EpsacConfig, EpsacController

REQUIRED_KEYS = {
    "controller",
    "strategy",
    "constraints",
    "requested_v_mp",
    "requested_v_my",
    "applied_v_mp",
    "applied_v_my",
    "solve_time_s",
    "solver_status",
    "iterations",
    "nash_residual",
    "active_constraints",
    "fallbacks",
}


def test_at_rest_at_the_operating_point_the_input_is_u_op():
    ctrl = EpsacController()
    np.testing.assert_allclose(ctrl.step([0.0, 0.0], [0.0, 0.0]), (18.05, -7.5), atol=1e-12)


def test_diagnostics_keys_and_types():
    ctrl = EpsacController(EpsacConfig(strategy="selfish", constraints="constrained"))
    assert ctrl.diagnostics.solver_status == "not_started"
    ctrl.step([0.0, 0.0], [0.1, 1.0])
    d = ctrl.diagnostics.as_dict()
    assert REQUIRED_KEYS <= set(d)
    assert d["controller"] == "epsac" and d["strategy"] == "selfish"
    assert all(isinstance(v, float | int | str) for v in d.values())
    json.dumps(d)
    assert d["applied_v_my"] == pytest.approx(10.0) and d["active_constraints"] >= 1


@pytest.mark.parametrize("strategy", ["solidary", "selfish"])
def test_diagnostics_keys_are_the_same_at_every_step(strategy):
    """Recorders write one column per key: the keys may not depend on the step's path."""
    ctrl = EpsacController(
        EpsacConfig(strategy=strategy, constraints="constrained", y_max=(0.3, np.inf))
    )
    keys, statuses = None, set()
    rng = np.random.default_rng(3)
    for k in range(40):
        # small setpoints keep the unconstrained optimum inside, large ones do not
        ctrl.step(np.zeros(2), rng.normal(scale=1.0 if k % 2 else 1e-3, size=2))
        d = ctrl.diagnostics.as_dict()
        statuses.add(d["solver_status"])
        assert keys is None or list(d) == keys
        keys = list(d)
    assert {"certified", "output_violation", "qp_solved", "nash_iterations"} <= set(keys)
    assert len(statuses) >= 2, statuses  # interior and an active-set or OSQP answer


def test_clipping_saturates_and_reports_the_request():
    ctrl = EpsacController()
    v = ctrl.step([0.0, 0.0], [0.0, 1.0])
    d = ctrl.diagnostics
    assert d.requested[1] > 100.0 and v[1] == 10.0
    assert d.active_constraints == int(np.count_nonzero(d.requested != v)) >= 1
    assert d.solver_status == "unconstrained"


@pytest.mark.parametrize(
    ("y", "r", "field"),
    [
        ([0.0, np.nan], [0.0, 0.0], "y"),
        ([0.0], [0.0, 0.0], "y"),
        ([0.0, 0.0], [np.inf, 0.0], "r"),
        ([0.0, 0.0], [[0.0, 0.0, 0.0]], "r"),
        ([0.0, 0.0], "up", "r"),
        (["a", "b"], [0.0, 0.0], "y"),
        (["0.1", "0.2"], [0.0, 0.0], "y"),                 # numpy alone reads these
        (np.array([0.1 + 1j, 0.2]), [0.0, 0.0], "y"),      # ... and this as its real part
        ([[0.0], [0.0, 1.0]], [0.0, 0.0], "y"),
        ([0.0, 0.0], np.array(["a", "b"]), "r"),
        ([0.0, 0.0], np.array([[0.0, "a"]]), "r"),
    ],
)
def test_bad_input_is_refused_and_changes_nothing(y, r, field):
    a, b = EpsacController(), EpsacController()
    for ctrl in (a, b):
        ctrl.step([0.01, 0.02], [0.1, 0.2])
    with pytest.raises(ValueError, match=rf"^{field}"):
        a.step(y, r)
    np.testing.assert_array_equal(a.step([0.0, 0.0], [0.1, 0.2]), b.step([0.0, 0.0], [0.1, 0.2]))


def test_preview_of_a_held_reference_equals_the_held_reference():
    a, b = EpsacController(), EpsacController()
    for _ in range(5):
        va = a.step([0.0, 0.1], [0.2, 0.3])
        vb = b.step([0.0, 0.1], np.tile([0.2, 0.3], (4, 1)))
        np.testing.assert_allclose(va, vb, atol=1e-12)


def test_preview_acts_before_a_future_step():
    a, b = EpsacController(), EpsacController()
    future = np.zeros((10, 2))
    future[5:, 0] = 0.2  # pitch step five samples ahead
    v_held = a.step([0.0, 0.0], [0.0, 0.0])
    v_prev = b.step([0.0, 0.0], future)
    assert v_prev[0] > v_held[0] + 1e-3


def test_reset_gives_a_fresh_controller():
    a, b = EpsacController(), EpsacController()
    for k in range(20):
        a.step([0.01 * k, 0.0], [0.2, 0.1])
    a.reset()
    for k in range(5):
        np.testing.assert_array_equal(
            a.step([0.0, 0.01 * k], [0.1, 0.0]), b.step([0.0, 0.01 * k], [0.1, 0.0])
        )


def test_u_prev_drives_the_model_with_what_was_really_applied():
    a, b = EpsacController(), EpsacController()
    a.step([0.0, 0.0], [0.001, 0.0])
    b.step([0.0, 0.0], [0.001, 0.0])
    va = a.step([0.0, 0.0], [0.001, 0.0], u_prev=[17.0, -7.5])
    vb = b.step([0.0, 0.0], [0.001, 0.0])
    assert np.max(np.abs(va - vb)) > 0.01


SWITCHES = [
    {"strategy": "selfish", "constraints": "constrained"},
    {"constraints": "constrained"},
    {"N2": (20, 15), "Nu": (2, 2)},
    {"move_weight": (0.01, 0.01), "strategy": "selfish"},
]


@pytest.mark.parametrize("changes", SWITCHES)
def test_reconfigure_is_bumpless(changes):
    """After the switch the controller answers as the new configuration would, from the
    same state: a twin built with the new configuration, fed the applied inputs through
    ``u_prev``, has the same internal state and must give the same output."""
    from heli_sim import HeliPlant, parameter_set

    plant = HeliPlant(parameter_set("identified"))
    ctrl = EpsacController(EpsacConfig())
    twin = EpsacController(EpsacConfig().replace(**changes))
    for k in range(400):
        r = [0.2, 0.0] if k < 150 else [0.2, 0.8]
        y = plant.measure()
        u_last = ctrl.last_applied
        if k == 200:
            ctrl.reconfigure(**changes)
        v = ctrl.step(y, r)
        vt = twin.step(y, r, u_prev=u_last if k else None)
        if k >= 200:
            np.testing.assert_allclose(v, vt, atol=1e-9)
        plant.step(v)


def test_refused_reconfigure_keeps_everything():
    a, b = EpsacController(), EpsacController()
    for ctrl in (a, b):
        ctrl.step([0.0, 0.0], [0.2, 0.3])
    with pytest.raises(ValueError, match=r"^Nu\[0\]"):
        a.reconfigure(strategy="selfish", Nu=(0, 1))
    assert a.config == EpsacConfig()
    np.testing.assert_array_equal(a.step([0.01, 0.0], [0.2, 0.3]), b.step([0.01, 0.0], [0.2, 0.3]))


def test_changing_the_noise_filter_keeps_the_history():
    ctrl = EpsacController()
    for k in range(50):
        ctrl.step([0.001 * k, 0.002 * k], [0.1, 0.1])
    ctrl.reconfigure(noise_d=((1.0, -2.0, 1.0), (1.0, -2.0, 1.0)))
    ctrl.step([0.05, 0.1], [0.1, 0.1])
    # the yaw filter now extrapolates the slope of its n history: the prediction moves
    assert ctrl.config.noise_d[1] == (1.0, -2.0, 1.0)
    assert np.all(np.isfinite(ctrl.diagnostics.predicted[1]))


@pytest.mark.parametrize("strategy", ["solidary", "selfish"])
@pytest.mark.parametrize("constraints", ["clipping", "constrained"])
def test_a_narrowed_input_range_wins_over_the_slew_limit(strategy, constraints):
    """The last input lies outside a narrowed range by more than one sample's slew: the
    input goes to the range's nearest end (not one slew step towards it, still outside),
    and the constrained problems stay consistent (certified, no fallback)."""
    cfg = EpsacConfig(strategy=strategy, constraints=constraints, slew_rate=(10.0, 10.0))
    ctrl = EpsacController(cfg)
    ctrl.reset([18.05, -7.5])
    ctrl.reconfigure(u_min=(0.0, -5.0), u_max=(15.0, 10.0))
    v = ctrl.step([0.0, 0.0], [0.0, 0.0])
    np.testing.assert_array_equal(v, [15.0, -5.0])
    d = ctrl.diagnostics
    assert d.fallback == "" and d.certified, d.as_dict()
    # from inside the range the slew limit holds again
    v = ctrl.step([0.0, 0.0], [0.0, 0.0])
    assert np.all(np.abs(v - [15.0, -5.0]) <= 0.1 + 1e-12)


def test_noise_is_reported_in_deviation_from_the_operating_point():
    ctrl = EpsacController(EpsacConfig(y_op=(0.1, 0.2)))
    ctrl.step([0.1, 0.2], [0.1, 0.2])  # at the operating point, the model at rest
    np.testing.assert_array_equal(ctrl.diagnostics.noise, [0.0, 0.0])
