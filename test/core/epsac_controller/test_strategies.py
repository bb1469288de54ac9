"""Solidary and selfish moves, unconstrained and constrained, against independent solves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epsac_controller import EpsacConfig, EpsacController
from epsac_controller.prediction import block_offsets, difference_matrix


def _random_steps(ctrl, rng, n, scale=1.0):
    """Feed random measurements/references; yield (u_last, r, error, U) per step."""
    for _ in range(n):
        u_last = ctrl.last_applied
        y = rng.normal(scale=0.3 * scale, size=2)
        r = rng.normal(scale=scale, size=2)
        ctrl.step(y, r)
        error, U = ctrl.last_plan
        yield u_last, r, error, U


def _closed_loop_steps(ctrl, rng, n, change_every=25):
    """Instances from a closed loop on the plant, random setpoints and input disturbances."""
    from heli_sim import HeliPlant, parameter_set

    plant = HeliPlant(parameter_set("identified"))
    r = np.zeros(2)
    for k in range(n):
        if k % change_every == 0:
            r = rng.uniform([-0.5, -1.5], [0.5, 1.5])
        u_last = ctrl.last_applied
        v = ctrl.step(plant.measure(), r)
        error, U = ctrl.last_plan
        yield u_last, r, error, U
        plant.step(v, tau=rng.normal(scale=0.02, size=2))


def _penalty(cfg):
    cols = block_offsets(list(cfg.Nu))
    lam = np.zeros((cols[-1].stop,) * 2)
    for j, w in enumerate(cfg.move_weight):
        d = difference_matrix(cfg.Nu[j])
        lam[cols[j], cols[j]] = w * d.T @ d
    return lam


@pytest.mark.parametrize(
    "config",
    [
        EpsacConfig(),
        EpsacConfig(N1=(2, 1), N2=(15, 8), Nu=(3, 2), move_weight=(0.001, 0.01)),
    ],
)
def test_solidary_unconstrained_equals_least_squares(config):
    ctrl = EpsacController(config)
    G = ctrl.prediction_matrix
    cols = block_offsets(list(config.Nu))
    rng = np.random.default_rng(10)
    for _, _, error, U in _random_steps(ctrl, rng, 20):
        # min ||error - G U||² + Σ λ_j ||Δ_j U_j||² as one stacked least-squares problem
        rows = [G]
        rhs = [error]
        for j, w in enumerate(config.move_weight):
            d = np.zeros((config.Nu[j], G.shape[1]))
            d[:, cols[j]] = difference_matrix(config.Nu[j])
            rows.append(math.sqrt(w) * d)
            rhs.append(np.zeros(config.Nu[j]))
        want, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
        np.testing.assert_allclose(U, want, rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize(
    ("n1", "n2", "nu"),
    [((1, 1), (10, 10), (1, 1)), ((1, 3), (30, 20), (3, 3)), ((2, 1), (12, 25), (5, 5))],
)
def test_selfish_equals_solidary_unconstrained_on_eq15(n1, n2, nu):
    """Rows of (15) share denominators, so the Nash point is the solidary optimum (§6).

    (Column-by-column proportionality needs the same Nu for both inputs; N1, N2 may
    differ per output.)
    """
    a = EpsacController(EpsacConfig(strategy="solidary", N1=n1, N2=n2, Nu=nu))
    b = EpsacController(EpsacConfig(strategy="selfish", N1=n1, N2=n2, Nu=nu))
    rng = np.random.default_rng(11)
    for _ in range(30):
        y, r = rng.normal(size=2), rng.normal(size=2)
        va, vb = a.step(y, r), b.step(y, r)
        Ua, Ub = a.last_plan[1], b.last_plan[1]
        assert np.max(np.abs(Ua - Ub)) <= 1e-8 * (1.0 + np.max(np.abs(Ua)))
        np.testing.assert_allclose(va, vb, atol=1e-8)


def _non_shared_model():
    # row 0: different denominators for its two entries
    num = (((1.657,), (0.5,)), ((0.2542,), (0.6121,)))
    den = (((1.0, 9.275, 0.0), (1.0, 1.0, 0.0)), ((1.0, 3.496, 0.0), (1.0, 3.496, 0.0)))
    return dict(model_num=num, model_den=den)


def test_selfish_differs_from_solidary_without_shared_denominators():
    a = EpsacController(EpsacConfig(strategy="solidary", N2=20, Nu=2, **_non_shared_model()))
    b = EpsacController(EpsacConfig(strategy="selfish", N2=20, Nu=2, **_non_shared_model()))
    y, r = np.zeros(2), np.array([0.2, 0.3])
    a.step(y, r)
    b.step(y, r)
    assert np.max(np.abs(a.last_plan[1] - b.last_plan[1])) > 1e-2


def test_selfish_unconstrained_is_each_players_optimum():
    cfg = EpsacConfig(strategy="selfish", N2=20, Nu=2, pairing=(1, 0), **_non_shared_model())
    ctrl = EpsacController(cfg)
    G = ctrl.prediction_matrix
    rows = block_offsets([20, 20])
    cols = block_offsets([2, 2])
    rng = np.random.default_rng(12)
    for _, _, error, U in _random_steps(ctrl, rng, 10):
        for i, j in enumerate(cfg.pairing):
            G_ij = G[rows[i], cols[j]]
            residual = error[rows[i]] - G[rows[i], :] @ U
            assert np.max(np.abs(G_ij.T @ residual)) < 1e-9 * (1 + np.max(np.abs(G_ij)))


def _qp_rows(cfg, G, u_last, error, r):
    """The QP (12) built independently: P, q, A, lower, upper."""
    cols = block_offsets(list(cfg.Nu))
    rows = block_offsets([b - a + 1 for a, b in zip(cfg.N1, cfg.N2, strict=True)])
    n_U = G.shape[1]
    P = G.T @ G + _penalty(cfg)
    q = -G.T @ error
    A, lo, hi = [np.eye(n_U)], [], []
    for j in range(cfg.n_u):
        lo += [cfg.u_min[j] - u_last[j]] * cfg.Nu[j]
        hi += [cfg.u_max[j] - u_last[j]] * cfg.Nu[j]
    lo, hi = [np.array(lo)], [np.array(hi)]
    for j in range(cfg.n_u):
        if math.isfinite(cfg.slew_rate[j]):
            d = np.zeros((cfg.Nu[j], n_U))
            d[:, cols[j]] = difference_matrix(cfg.Nu[j])
            A.append(d)
            s = cfg.slew_rate[j] * cfg.Ts
            lo.append(np.full(cfg.Nu[j], -s))
            hi.append(np.full(cfg.Nu[j], s))
    y_base = np.concatenate([np.full(rows[i].stop - rows[i].start, r[i]) for i in range(2)]) - error
    for i in range(cfg.n_y):
        if math.isfinite(cfg.y_min[i]) or math.isfinite(cfg.y_max[i]):
            A.append(G[rows[i], :])
            lo.append(cfg.y_min[i] - y_base[rows[i]])
            hi.append(cfg.y_max[i] - y_base[rows[i]])
    return P, q, np.vstack(A), np.concatenate(lo), np.concatenate(hi)


CONSTRAINED = [
    EpsacConfig(constraints="constrained"),
    EpsacConfig(constraints="constrained", N2=(15, 12), Nu=(2, 2), move_weight=(1e-4, 0.0)),
    EpsacConfig(constraints="constrained", Nu=(2, 1), slew_rate=(300.0, 200.0)),
    EpsacConfig(constraints="constrained", N2=(8, 8), y_min=(-0.3, -np.inf), y_max=(0.35, np.inf)),
]


@pytest.mark.parametrize("config", CONSTRAINED)
def test_constrained_solidary_matches_an_exact_qp_solve(config, qp_oracle):
    ctrl = EpsacController(config)
    G = ctrl.prediction_matrix
    rng = np.random.default_rng(13)
    n_active = n_infeasible = n_osqp_failed = 0
    for u_last, r, error, U in _closed_loop_steps(ctrl, rng, 150):
        d = ctrl.diagnostics
        P, q, A, lo, hi = _qp_rows(config, G, u_last, error, r)
        if d.fallback:
            # hard output bounds can become infeasible (the plant is nonlinear): then the
            # documented fallback applies, visibly. OSQP may also run out of iterations
            # next to that boundary: counted below, and kept rare.
            assert config.y_min != (-math.inf, -math.inf), "fallback without output bounds"
            assert d.fallback in ("qp_primal_infeasible", "qp_max_iter_reached"), d.fallback
            try:
                qp_oracle(P, q, A, lo, hi)
            except AssertionError:
                n_infeasible += 1
            else:
                n_osqp_failed += 1
            continue
        want = qp_oracle(P, q, A, lo, hi)
        np.testing.assert_allclose(U, want, atol=1e-6, rtol=0)
        n_active += d.solver_status == "solved"
    assert n_active >= 20  # the instances do exercise the constraints
    assert n_osqp_failed <= 3, (n_osqp_failed, n_infeasible)


SELFISH = [c.replace(strategy="selfish") for c in CONSTRAINED[:3]]


@pytest.mark.parametrize("config", SELFISH)
def test_constrained_selfish_satisfies_every_players_kkt(config, qp_oracle):
    """At the result, each player's moves solve its own QP given the others' (Nash)."""
    ctrl = EpsacController(config)
    G = ctrl.prediction_matrix
    cols = block_offsets(list(config.Nu))
    rows = block_offsets([b - a + 1 for a, b in zip(config.N1, config.N2, strict=True)])
    rng = np.random.default_rng(14)
    n_active = 0
    for u_last, _, error, U in _closed_loop_steps(ctrl, rng, 150):
        d = ctrl.diagnostics
        assert d.fallback == "" and d.nash_residual < 1e-7, (d.solver_status, d.nash_residual)
        n_active += d.solver_status != "interior"
        for i, j in enumerate(config.pairing):
            G_ij = G[rows[i], cols[j]]
            others = G[rows[i], :] @ U - G_ij @ U[cols[j]]
            dmat = difference_matrix(config.Nu[j])
            P = G_ij.T @ G_ij + config.move_weight[j] * dmat.T @ dmat
            q = -G_ij.T @ (error[rows[i]] - others)
            A = [np.eye(config.Nu[j])]
            lo = [np.full(config.Nu[j], config.u_min[j] - u_last[j])]
            hi = [np.full(config.Nu[j], config.u_max[j] - u_last[j])]
            if math.isfinite(config.slew_rate[j]):
                s = config.slew_rate[j] * config.Ts
                A.append(dmat)
                lo.append(np.full(config.Nu[j], -s))
                hi.append(np.full(config.Nu[j], s))
            best = qp_oracle(P, q, np.vstack(A), np.concatenate(lo), np.concatenate(hi))
            np.testing.assert_allclose(U[cols[j]], best, atol=1e-6, rtol=0)
    assert n_active >= 20


def test_selfish_best_response_sweeps_are_used_and_converge(monkeypatch):
    """With the active-set method disabled, OSQP best-response sweeps reach the same point."""
    cfg = EpsacConfig(strategy="selfish", constraints="constrained", Nu=(2, 2), N2=15)
    exact = EpsacController(cfg)
    sweeps = EpsacController(cfg)
    sweeps._plan.game.max_active_set_iterations = 0
    rng = np.random.default_rng(15)
    used = 0
    for _ in range(60):
        y, r = rng.normal(scale=0.5, size=2), rng.normal(scale=2.0, size=2)
        u0 = exact.step(y, r)
        sweeps._plan.game.forget()  # no remembered active set either: sweeps only
        u1 = sweeps.step(y, r)
        np.testing.assert_allclose(u1, u0, atol=1e-6)
        d = sweeps.diagnostics
        if d.solver_status != "interior":
            used += d.qp_solved > 0
            assert d.solver_status in ("nash_certified", "nash_converged")
            assert d.nash_iterations >= 1 and d.iterations > 0
    assert used >= 10


def test_infeasible_output_bounds_fall_back_visibly():
    """An infeasible QP is never applied silently: fallback applied, counted, reported."""
    cfg = EpsacConfig(constraints="constrained", y_min=(0.5, -1e3), y_max=(0.50001, 1e3))
    for strategy in ("solidary", "selfish"):
        ctrl = EpsacController(cfg.replace(strategy=strategy))
        v = ctrl.step([0.0, 0.0], [0.6, 0.0])
        d = ctrl.diagnostics
        assert d.solver_status.startswith("fallback_"), d.solver_status
        assert d.fallback and ctrl.fallbacks == 1 and d.as_dict()["fallbacks"] == 1
        assert np.all(v >= np.array(cfg.u_min)) and np.all(v <= np.array(cfg.u_max))
        ctrl.step([0.0, 0.0], [0.6, 0.0])
        assert ctrl.fallbacks == 2
