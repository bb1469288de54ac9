"""LQR with integral action: gains vs independent Riccati solves, stability, closed loop."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import yaml

from heli_sim import HeliPlant, parameter_set
from lqr_controller import LqrConfig, LqrController
from lqr_controller.design import augmented_continuous, augmented_discrete
from lqr_controller.parameters import PARAMETERS


def _hamiltonian_gain(A, B, Q, R):
    """Continuous LQR gain from the stable invariant subspace of the Hamiltonian."""
    n = A.shape[0]
    Rinv = np.linalg.inv(R)
    H = np.block([[A, -B @ Rinv @ B.T], [-Q, -A.T]])
    _, Z, _ = scipy.linalg.schur(H, sort="lhp")
    U11, U21 = Z[:n, :n], Z[n:, :n]
    P = U21 @ np.linalg.inv(U11)
    return Rinv @ B.T @ P


def _iterated_discrete_gain(Phi, Gam, Q, R, iters=200000, tol=1e-12):
    """Discrete LQR gain by iterating the Riccati difference equation to its fixed point."""
    P = Q.copy()
    for _ in range(iters):
        K = np.linalg.solve(R + Gam.T @ P @ Gam, Gam.T @ P @ Phi)
        P_next = Q + Phi.T @ P @ (Phi - Gam @ K)
        if np.max(np.abs(P_next - P)) <= tol * np.max(np.abs(P)):
            return K
        P = P_next
    raise AssertionError("Riccati iteration did not converge")


def test_continuous_gain_matches_the_hamiltonian_solution():
    ctrl = LqrController(LqrConfig(design="continuous"))
    A, B, C, Q, R = ctrl.config.matrices()
    Aa, Ba = augmented_continuous(A, B, C)
    np.testing.assert_allclose(ctrl.gain, _hamiltonian_gain(Aa, Ba, Q, R), rtol=1e-6)
    # stable in continuous time
    assert np.max(np.linalg.eigvals(Aa - Ba @ ctrl.gain).real) < 0.0


def test_discrete_gain_matches_the_iterated_riccati_equation():
    cfg = LqrConfig()
    ctrl = LqrController(cfg)
    A, B, C, Q, R = cfg.matrices()
    Phi, Gam = augmented_discrete(A, B, C, cfg.Ts)
    want = _iterated_discrete_gain(Phi, Gam, Q * cfg.Ts, R * cfg.Ts)
    np.testing.assert_allclose(ctrl.gain, want, rtol=1e-6)
    assert ctrl.gain.shape == (2, 6)


def test_spectral_radii_of_both_designs_at_100_hz():
    """Continuous (16)-(17) sampled at 100 Hz is unstable, discrete is not
    (docs/paper-errata.md §11)."""
    rho_c = LqrController(LqrConfig(design="continuous")).spectral_radius
    rho_d = LqrController(LqrConfig(design="discrete")).spectral_radius
    assert rho_c == pytest.approx(1.42, abs=0.01)
    assert rho_d == pytest.approx(0.98, abs=0.01)
    cfg = LqrConfig()
    A, B, C, _, _ = cfg.matrices()
    Phi, Gam = augmented_discrete(A, B, C, cfg.Ts)
    K = LqrController(cfg).gain
    assert np.max(np.abs(np.linalg.eigvals(Phi - Gam @ K))) == pytest.approx(rho_d)


@pytest.mark.parametrize("params", ["identified", "table_i"])
def test_closed_loop_reaches_zero_steady_state_error(params):
    ctrl = LqrController()
    plant = HeliPlant(parameter_set(params))
    for k in range(3000):
        r = [0.2, 0.0] if k < 1000 else [0.2, 0.5]
        plant.step(ctrl.step(plant.state, r))
    np.testing.assert_allclose(plant.state[:2], [0.2, 0.5], atol=1e-4)
    assert ctrl.diagnostics.as_dict()["fallbacks"] == 0


def test_saturation_and_anti_windup():
    plain = LqrController()
    aw = LqrController(LqrConfig(anti_windup=True))
    x, r = [0.0, 0.0, 0.0, 0.0], [0.0, 1.5]
    for _ in range(50):
        v = plain.step(x, r)
        aw.step(x, r)
    assert np.all(v <= [20.0, 10.0]) and np.all(v >= [0.0, -10.0])
    assert plain.diagnostics.saturated >= 1 and plain.diagnostics.requested[1] > 10.0
    assert abs(plain.integral[1]) == pytest.approx(50 * 0.01 * 1.5)
    assert aw.integral[1] == 0.0 and not aw.diagnostics.integrating
    assert aw.diagnostics.as_dict()["constraints"] == "anti-windup"


def test_diagnostics_have_the_common_keys():
    ctrl = LqrController()
    ctrl.step([0.0, 0.0, 0.0, 0.0], [0.1, 0.0])
    d = ctrl.diagnostics.as_dict()
    for key in (
        "controller",
        "strategy",
        "constraints",
        "requested_v_mp",
        "applied_v_my",
        "solve_time_s",
        "solver_status",
        "iterations",
        "nash_residual",
        "active_constraints",
        "fallbacks",
    ):
        assert key in d
    assert (d["controller"], d["strategy"], d["solver_status"]) == ("lqr", "lqr", "none")


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"design": "hinf"}, "design"),
        ({"r_diag": (0.0, 1.0)}, "r_diag[0]"),
        ({"q_diag": (1.0,) * 5}, "q_diag"),
        ({"u_min": (30.0, -10.0)}, "u_min[0]"),
        ({"Ts": float("nan")}, "Ts"),
        ({"b_matrix": ((1.0,),)}, "b_matrix"),
        ({"anti_windup": "yes"}, "anti_windup"),
    ],
)
def test_refused_values_name_the_field(changes, field):
    with pytest.raises(ValueError) as err:
        LqrConfig(**changes)
    assert str(err.value).startswith(field), str(err.value)


def test_bad_state_is_refused_and_reconfigure_keeps_integrators():
    ctrl = LqrController()
    ctrl.step([0.0, 0.0, 0.0, 0.0], [0.1, 0.1])
    z = ctrl.integral
    with pytest.raises(ValueError, match=r"^x"):
        ctrl.step([0.0, np.nan, 0.0, 0.0], [0.1, 0.1])
    with pytest.raises(ValueError, match=r"^r_diag"):
        ctrl.reconfigure(r_diag=(-1.0, 1.0))
    np.testing.assert_array_equal(ctrl.integral, z)
    ctrl.reconfigure(design="continuous")
    np.testing.assert_array_equal(ctrl.integral, z)
    assert ctrl.spectral_radius > 1.0


def test_parameter_file_and_round_trip(repo_root):
    params = yaml.safe_load((repo_root / "src/lqr_controller/config/lqr.yaml").read_text())
    controller = {row.name for row in PARAMETERS}  # the rest are the node's own
    params = {k: v for k, v in params["/**"]["ros__parameters"].items() if k in controller}
    assert LqrConfig.from_parameters(params) == LqrConfig()
    cfg = LqrConfig(design="continuous", anti_windup=True)
    assert LqrConfig.from_parameters(cfg.as_parameters()) == cfg
    assert LqrConfig(**cfg.as_dict()) == cfg


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"a_matrix": 5}, "a_matrix"),
        ({"b_matrix": 3.0}, "b_matrix"),
        ({"b_matrix": []}, "b_matrix"),
        ({"c_matrix": None}, "c_matrix"),
        ({"c_matrix": []}, "c_matrix"),
        ({"b_matrix": [1.0] * 5}, "b_matrix"),
    ],
)
def test_refused_flat_matrices_name_the_parameter(params, field):
    with pytest.raises(ValueError) as err:
        LqrConfig.from_parameters(params)
    assert str(err.value).startswith(field), str(err.value)
