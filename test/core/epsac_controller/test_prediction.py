"""Internal model, G_ij of eq (4), and the disturbance predictor."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from epsac_controller import EpsacConfig, EpsacController
from epsac_controller.model import discretise_transfer_matrix, step_response_coefficients
from epsac_controller.noise import (
    initial_history,
    innovate,
    noise_prediction_matrix,
    padded,
)
from epsac_controller.prediction import dynamic_matrix, prediction_matrix
from heli_contract import paper


def analytic_step(b: float, a: float, t: np.ndarray) -> np.ndarray:
    """Step response of b / (s (s + a)): b/a (t − (1 − e^{−a t}) / a)."""
    return b / a * (t - (1.0 - np.exp(-a * t)) / a)


def test_step_coefficients_match_the_analytic_step_responses_of_eq15():
    cfg = EpsacConfig()
    model = discretise_transfer_matrix(cfg.model_num, cfg.model_den, cfg.Ts)
    g = step_response_coefficients(model, 200)
    t = np.arange(201) * cfg.Ts
    for i in range(2):
        for j in range(2):
            expected = analytic_step(paper.EQ15_NUM[i][j], paper.EQ15_POLE[i], t)
            np.testing.assert_allclose(g[:, i, j], expected, rtol=1e-9, atol=1e-13)


def test_G_ij_has_the_layout_of_eq4():
    g = np.arange(20.0) ** 2  # any sequence with g[0] = 0
    G = dynamic_matrix(g, n1=2, n2=6, nu=3)
    h = np.diff(g, prepend=0.0)
    assert G.shape == (5, 3)
    for r, k in enumerate(range(2, 7)):
        assert G[r, 0] == h[k] and G[r, 1] == h[k - 1]
        assert G[r, 2] == (g[k - 2] if k - 2 > 0 else 0.0)
    assert dynamic_matrix(g, 1, 3, 3)[0, 1] == 0.0  # h of non-positive index is zero


@pytest.mark.parametrize(
    ("n1", "n2", "nu"), [((1, 1), (10, 10), (1, 1)), ((2, 1), (15, 8), (3, 2))]
)
def test_G_times_moves_is_the_simulated_forced_response(n1, n2, nu):
    """Y_opt = G U equals simulating the discretised model with the move plan."""
    cfg = EpsacConfig(N1=n1, N2=n2, Nu=nu)
    model = discretise_transfer_matrix(cfg.model_num, cfg.model_den, cfg.Ts)
    g = step_response_coefficients(model, max(n2))
    G = prediction_matrix(g, n1, n2, nu)
    rng = np.random.default_rng(1)
    U = rng.normal(size=sum(nu))
    # inputs: U_j[k] at t+k for k < Nu_j, then held at U_j[-1]
    horizon = max(n2)
    du = np.zeros((horizon + 1, 2))
    offset = 0
    for j in range(2):
        moves = U[offset : offset + nu[j]]
        du[: nu[j], j] = moves
        du[nu[j] :, j] = moves[-1]
        offset += nu[j]
    _, y, _ = scipy.signal.dlsim((model.A, model.B, model.C, np.zeros((2, 2)), model.Ts), du)
    expected = np.concatenate([y[n1[i] : n2[i] + 1, i] for i in range(2)])
    np.testing.assert_allclose(G @ U, expected, rtol=1e-10, atol=1e-14)


def test_model_state_matches_a_full_resimulation_of_the_applied_inputs():
    """The recursive model (O(1) per step) equals dlsim over the whole input history."""
    ctrl = EpsacController(EpsacConfig(constraints="constrained"))
    rng = np.random.default_rng(2)
    applied = []
    y = np.zeros(2)
    for _ in range(300):
        applied.append(ctrl.step(y, [0.3, -0.4]))
        y = y + rng.normal(scale=1e-3, size=2)
    model = ctrl.model
    du = np.array(applied) - np.array(ctrl.config.u_op)
    du = np.vstack([du, np.zeros(2)])  # x(300) depends on the inputs up to sample 299
    _, x, _ = scipy.signal.dlsim((model.A, model.B, model.C, np.zeros((2, 2)), model.Ts), du)
    ctrl.step(y, [0.3, -0.4])
    # the noise estimate n(t) = y(t) - x(t) reveals the model output x(300)
    np.testing.assert_allclose(ctrl.diagnostics.noise, y - x[-1], rtol=1e-9, atol=1e-12)


def _predict_by_recursion(c, d, n_hist, e_hist, k):
    """n(t+k|t) by the textbook recursion with future e = 0."""
    c = np.asarray(c) / c[0]
    d = np.asarray(d) / d[0]
    n = {-m: v for m, v in enumerate(n_hist)}
    e = {-m: v for m, v in enumerate(e_hist)}
    for step in range(1, k + 1):
        val = -sum(d[m] * n[step - m] for m in range(1, len(d)))
        val += sum(c[m] * e.get(step - m, 0.0) for m in range(step, len(c)))
        n[step] = val
    return n[k]


def test_double_integrator_filter_predicts_a_ramp_exactly():
    d = (1.0, -2.0, 1.0)
    psi = noise_prediction_matrix((1.0,), d, range(1, 11), 3)
    n_hist = np.array([0.5, 0.45, 0.40])  # a ramp of slope 0.05 per sample
    hist = np.concatenate([n_hist, np.zeros(3)])
    np.testing.assert_allclose(psi @ hist, 0.5 + 0.05 * np.arange(1, 11), atol=1e-14)


def test_integrator_filter_predicts_a_constant():
    psi = noise_prediction_matrix((1.0,), (1.0, -1.0), range(1, 8), 2)
    np.testing.assert_allclose(psi @ np.array([0.3, 0.1, 0.0, 0.0]), 0.3, atol=1e-15)


@pytest.mark.parametrize(
    ("c", "d"), [((1.0, 0.5), (1.0, -0.8)), ((1.0, -0.3, 0.2), (1.0, -1.0)), ((2.0,), (4.0, -2.0))]
)
def test_prediction_matrix_equals_the_recursion(c, d):
    L = max(len(c), len(d))
    psi = noise_prediction_matrix(c, d, range(1, 9), L)
    rng = np.random.default_rng(3)
    n_hist, e_hist = rng.normal(size=L), rng.normal(size=L)
    got = psi @ np.concatenate([n_hist, e_hist])
    want = [_predict_by_recursion(c, d, n_hist, e_hist, k) for k in range(1, 9)]
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_innovations_recover_the_white_noise_of_an_arma_sequence():
    c, d = (1.0, 0.4), (1.0, -0.7)
    rng = np.random.default_rng(4)
    e = rng.normal(size=200)
    n = scipy.signal.lfilter(c, d, e)
    c_pad, d_pad = padded([c], 2), padded([d], 2)
    hist = initial_history(np.array([0.0]), c_pad, d_pad)
    for k in range(200):
        hist = innovate(hist, np.array([n[k]]), c_pad, d_pad)
        assert hist[0, 2] == pytest.approx(e[k], abs=1e-9)
    # and the one-step prediction is C/D e with e(t+1) = 0
    psi = noise_prediction_matrix(c, d, [1], 2)
    assert (psi @ hist[0])[0] == pytest.approx(0.7 * n[-1] + 0.4 * e[-1], abs=1e-12)
