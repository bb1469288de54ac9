"""Constrained EPSAC against cvxpy with Clarabel (an interior-point solver, not OSQP)."""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest

from epsac_controller import EpsacConfig, EpsacController
from epsac_controller.prediction import block_offsets
from heli_sim import HeliPlant, parameter_set

TIGHT = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}


def _instances(ctrl, n, seed):
    """Closed loop on the plant: yield ``(u_last, r, R − Ȳ, U)`` per step."""
    rng = np.random.default_rng(seed)
    plant = HeliPlant(parameter_set("identified"))
    r = np.zeros(2)
    for k in range(n):
        if k % 25 == 0:
            r = rng.uniform([-0.5, -1.5], [0.5, 1.5])
        u_last = ctrl.last_applied
        v = ctrl.step(plant.measure(), r)
        yield u_last, r.copy(), *ctrl.last_plan
        plant.step(v, tau=rng.normal(scale=0.02, size=2))


def _box(cfg, u_last):
    lo = np.concatenate([np.full(cfg.Nu[j], cfg.u_min[j] - u_last[j]) for j in range(2)])
    hi = np.concatenate([np.full(cfg.Nu[j], cfg.u_max[j] - u_last[j]) for j in range(2)])
    return lo, hi


class _SolidaryQp:
    """QP (12) in cvxpy, the objective scaled to O(1) (Clarabel's tolerances are
    absolute; EPSAC's Hessians are ~1e-4), with optional soft output bounds."""

    def __init__(self, cfg, G):
        rows = block_offsets([b - a + 1 for a, b in zip(cfg.N1, cfg.N2, strict=True)])
        self.scale = 1.0 / float(np.mean(np.diag(G.T @ G)))
        self.U = cp.Variable(G.shape[1])
        self.e = cp.Parameter(G.shape[0])
        self.lo, self.hi = cp.Parameter(G.shape[1]), cp.Parameter(G.shape[1])
        self.y_base = cp.Parameter(G.shape[0])
        cost = cp.sum_squares(self.e - G @ self.U)
        cons = [self.U >= self.lo, self.U <= self.hi]
        self.s = []
        for i in range(cfg.n_y):
            if math.isfinite(cfg.y_min[i]) or math.isfinite(cfg.y_max[i]):
                s = cp.Variable(nonneg=True)
                y = self.y_base[rows[i]] + G[rows[i], :] @ self.U
                if math.isfinite(cfg.y_max[i]):
                    cons.append(y <= cfg.y_max[i] + s)
                if math.isfinite(cfg.y_min[i]):
                    cons.append(y >= cfg.y_min[i] - s)
                w = cfg.output_bound_weight[i]
                cost = cost + w * (s + cp.square(s))
                self.s.append(s)
        self.cost = cost
        self.prob = cp.Problem(cp.Minimize(self.scale * cost), cons)

    def solve(self, cfg, u_last, r, error):
        rows_out = np.concatenate([np.full(b - a + 1, i) for i, (a, b) in
                                   enumerate(zip(cfg.N1, cfg.N2, strict=True))])
        self.e.value = error
        self.lo.value, self.hi.value = _box(cfg, u_last)
        self.y_base.value = np.asarray(r)[rows_out] - error
        self.prob.solve(solver=cp.CLARABEL, **TIGHT)
        return np.array(self.U.value), float(self.cost.value)

    @staticmethod
    def cost_at(cfg, G, r, error, U):
        """Cost (5) plus the penalty at moves ``U``, each slack at its smallest value
        (the largest violation of its output's bounds: the penalty grows with it)."""
        rows = block_offsets([b - a + 1 for a, b in zip(cfg.N1, cfg.N2, strict=True)])
        e = error - G @ U
        cost = float(e @ e)
        for i in range(cfg.n_y):
            if math.isfinite(cfg.y_min[i]) or math.isfinite(cfg.y_max[i]):
                y = r[i] - e[rows[i]]  # predicted output i
                s = max(0.0, float(np.max(y - cfg.y_max[i])), float(np.max(cfg.y_min[i] - y)))
                cost += cfg.output_bound_weight[i] * (s + s * s)
        return cost


@pytest.mark.parametrize(
    "extra",
    [{}, {"Nu": (2, 2), "N2": (15, 15)}, {"N2": (8, 8), "y_min": (-0.3, -np.inf),
                                          "y_max": (0.35, np.inf)}],
)
def test_solidary_qp_matches_clarabel(extra):
    cfg = EpsacConfig(constraints="constrained", **extra)
    ctrl = EpsacController(cfg)
    ref = _SolidaryQp(cfg, ctrl.prediction_matrix)
    checked = 0
    for u_last, r, error, ours in _instances(ctrl, 300, 21):
        if ctrl.diagnostics.solver_status not in ("certified", "solved"):
            continue
        theirs, cost = ref.solve(cfg, u_last, r, error)
        np.testing.assert_allclose(ours, theirs, atol=1e-5)
        lo, hi = _box(cfg, u_last)
        assert np.all(ours >= lo - 1e-9) and np.all(ours <= hi + 1e-9)
        # ours is no worse than Clarabel's optimum (to Clarabel's own accuracy)
        mine = ref.cost_at(cfg, ctrl.prediction_matrix, r, error, ours)
        assert mine <= cost * (1.0 + 1e-9) + 1e-15, (mine, cost)
        checked += 1
    assert checked >= 50


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate:UserWarning")
def test_long_horizon_qp_osqp_disagrees_ours_matches_a_converged_reference():
    """N2 = 50, Nu = 5 (cond(GᵀG) ~ 1e9: moves volts apart cost nearly the same).

    The first version's disagreement with its cvxpy twin settled: cvxpy + OSQP (eps
    1e-9, polished) returns moves up to ~1 V away from ours on some steps, and each time
    either costs more or violates the input range; Clarabel on the scaled problem at
    tight tolerances agrees with ours to 1e-4 V and never costs less."""
    cfg = EpsacConfig(constraints="constrained", N2=50, Nu=5)
    ctrl = EpsacController(cfg)
    G = ctrl.prediction_matrix
    ref = _SolidaryQp(cfg, G)
    U = cp.Variable(G.shape[1])
    e, lo, hi = cp.Parameter(G.shape[0]), cp.Parameter(G.shape[1]), cp.Parameter(G.shape[1])
    osqp_twin = cp.Problem(cp.Minimize(cp.sum_squares(e - G @ U)), [U >= lo, U <= hi])
    n_far = checked = 0
    for u_last, r, error, ours in _instances(ctrl, 200, 23):
        if ctrl.diagnostics.solver_status not in ("certified", "solved"):
            continue
        mine = ref.cost_at(cfg, G, r, error, ours)
        theirs, cost = ref.solve(cfg, u_last, r, error)
        np.testing.assert_allclose(ours, theirs, atol=1e-4)
        assert mine <= cost * (1.0 + 1e-12) + 1e-15, (mine, cost)
        e.value = error
        lo.value, hi.value = _box(cfg, u_last)
        osqp_twin.solve(solver=cp.OSQP, eps_abs=1e-9, eps_rel=1e-9, polishing=True,
                        max_iter=10000)
        if np.max(np.abs(U.value - ours)) > 0.1:
            n_far += 1
            violation = max(np.max(lo.value - U.value), np.max(U.value - hi.value))
            assert osqp_twin.value > mine or violation > 0.0
        checked += 1
    assert checked >= 50 and n_far >= 1, (checked, n_far)


def test_selfish_players_best_responses_match_clarabel():
    cfg = EpsacConfig(strategy="selfish", constraints="constrained", Nu=(2, 2), N2=(15, 15))
    ctrl = EpsacController(cfg)
    G = ctrl.prediction_matrix
    rows, cols = block_offsets([15, 15]), block_offsets([2, 2])
    checked = 0
    for u_last, _, error, ours in _instances(ctrl, 300, 22):
        if ctrl.diagnostics.solver_status == "interior":
            continue
        for i, j in enumerate(cfg.pairing):
            Uj = cp.Variable(2)
            others = G[rows[i], :] @ ours - G[rows[i], cols[j]] @ ours[cols[j]]
            scale = 1.0 / float(np.mean(np.diag(G[rows[i], cols[j]].T @ G[rows[i], cols[j]])))
            cost = cp.sum_squares(error[rows[i]] - others - G[rows[i], cols[j]] @ Uj)
            prob = cp.Problem(
                cp.Minimize(scale * cost),
                [Uj >= cfg.u_min[j] - u_last[j], Uj <= cfg.u_max[j] - u_last[j]],
            )
            prob.solve(solver=cp.CLARABEL, **TIGHT)
            best, theirs = prob.objective.value, np.array(Uj.value)
            Uj.value = ours[cols[j]]
            # no better response exists (to Clarabel's accuracy)
            assert prob.objective.value <= best + 1e-9 * (1.0 + abs(best))
            np.testing.assert_allclose(ours[cols[j]], theirs, atol=1e-5)
        checked += 1
    assert checked >= 50
