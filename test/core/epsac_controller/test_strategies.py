"""Solidary and selfish moves, unconstrained and constrained, against independent solves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import lsq_linear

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


def _qp_rows(cfg, G, u_last, error, r, soft=False):
    """The QP (12) built independently: P, q, A, lower, upper.

    Hard output bounds by default; ``soft=True`` builds the documented soft form instead:
    variables ``[U; s]`` with one slack per bounded output, ``y_min − s ≤ y ≤ y_max + s``,
    ``s ≥ 0`` and the cost ``J + ρ (s + s²)`` (halved, as ``½xᵀPx + qᵀx``).
    """
    cols = block_offsets(list(cfg.Nu))
    rows = block_offsets([b - a + 1 for a, b in zip(cfg.N1, cfg.N2, strict=True)])
    n_U = G.shape[1]
    bounded = [
        i for i in range(cfg.n_y) if math.isfinite(cfg.y_min[i]) or math.isfinite(cfg.y_max[i])
    ]
    n_s = len(bounded) if soft else 0
    n = n_U + n_s
    P = np.zeros((n, n))
    P[:n_U, :n_U] = G.T @ G + _penalty(cfg)
    q = np.zeros(n)
    q[:n_U] = -G.T @ error
    for k, i in enumerate(bounded[:n_s]):
        P[n_U + k, n_U + k] = cfg.output_bound_weight[i]
        q[n_U + k] = 0.5 * cfg.output_bound_weight[i]
    A, lo, hi = [np.eye(n)], [], []
    for j in range(cfg.n_u):
        lo += [cfg.u_min[j] - u_last[j]] * cfg.Nu[j]
        hi += [cfg.u_max[j] - u_last[j]] * cfg.Nu[j]
    lo, hi = [np.array(lo + [0.0] * n_s)], [np.array(hi + [np.inf] * n_s)]
    for j in range(cfg.n_u):
        if math.isfinite(cfg.slew_rate[j]):
            d = np.zeros((cfg.Nu[j], n))
            d[:, cols[j]] = difference_matrix(cfg.Nu[j])
            A.append(d)
            s = cfg.slew_rate[j] * cfg.Ts
            lo.append(np.full(cfg.Nu[j], -s))
            hi.append(np.full(cfg.Nu[j], s))
    y_base = np.concatenate([np.full(rows[i].stop - rows[i].start, r[i]) for i in range(2)]) - error
    for k, i in enumerate(bounded):
        g = np.zeros((rows[i].stop - rows[i].start, n))
        g[:, :n_U] = G[rows[i], :]
        if not soft:
            A.append(g)
            lo.append(cfg.y_min[i] - y_base[rows[i]])
            hi.append(cfg.y_max[i] - y_base[rows[i]])
            continue
        for side, limit in ((1.0, cfg.y_max[i]), (-1.0, cfg.y_min[i])):
            if math.isfinite(limit):
                row = g.copy()
                row[:, n_U + k] = -side
                A.append(row)
                bound = limit - y_base[rows[i]]
                lo.append(np.full(len(bound), -np.inf) if side > 0 else bound)
                hi.append(bound if side > 0 else np.full(len(bound), np.inf))
    return P, q, np.vstack(A), np.concatenate(lo), np.concatenate(hi)


CONSTRAINED = [
    EpsacConfig(constraints="constrained"),
    EpsacConfig(constraints="constrained", N2=(15, 12), Nu=(2, 2), move_weight=(1e-4, 0.0)),
    EpsacConfig(constraints="constrained", Nu=(2, 1), slew_rate=(300.0, 200.0)),
    EpsacConfig(constraints="constrained", N2=(8, 8), y_min=(-0.3, -np.inf), y_max=(0.35, np.inf)),
]


@pytest.mark.parametrize("config", CONSTRAINED)
def test_constrained_solidary_matches_an_exact_qp_solve(config, qp_oracle):
    """Every instance equals the exact solution of the soft QP, and of the hard QP when
    that one is feasible (the exact penalty); no fallback, every answer certified."""
    ctrl = EpsacController(config)
    G = ctrl.prediction_matrix
    n_U = G.shape[1]
    rng = np.random.default_rng(13)
    n_active = n_hard = n_softened = 0
    statuses = set()
    for u_last, r, error, U in _closed_loop_steps(ctrl, rng, 150):
        d = ctrl.diagnostics
        assert d.fallback == "" and d.certified, (d.solver_status, d.fallback)
        statuses.add(d.solver_status)
        want = qp_oracle(*_qp_rows(config, G, u_last, error, r, soft=True))
        np.testing.assert_allclose(U, want[:n_U], atol=1e-6, rtol=0)
        np.testing.assert_allclose(d.output_violation, max(want[n_U:], default=0.0), atol=1e-9)
        try:
            hard = qp_oracle(*_qp_rows(config, G, u_last, error, r))
        except AssertionError:  # the hard bounds cannot be met: the slack takes the excess
            assert d.output_violation > 1e-9
            n_softened += 1
        else:
            np.testing.assert_allclose(U, hard, atol=1e-6, rtol=0)
            assert d.output_violation <= 1e-9
            n_hard += 1
        n_active += d.solver_status in ("certified", "solved")
    assert n_active >= 20  # the instances do exercise the constraints
    assert statuses <= {"interior", "certified", "solved"}
    if config.y_max[0] < math.inf:  # the bounded case meets infeasible hard bounds too
        assert n_softened >= 1 and n_hard >= 100, (n_softened, n_hard)


@pytest.mark.parametrize("config", [CONSTRAINED[0], CONSTRAINED[2], CONSTRAINED[3]])
def test_active_set_shortcut_agrees_with_osqp_and_is_counted(config):
    """Steps answered by a certified active set (OSQP not called) are counted as such and
    equal the answer OSQP gives on the same problem (a twin without the shortcut, fed the
    same measurements and applied inputs)."""
    from heli_sim import HeliPlant, parameter_set

    fast, slow = EpsacController(config), EpsacController(config)
    slow._plan.qp.use_active_set = False
    plant = HeliPlant(parameter_set("identified"))
    rng = np.random.default_rng(16)
    r = np.zeros(2)
    n_shortcut = 0
    for k in range(120):
        if k % 25 == 0:
            r = rng.uniform([-0.5, -1.5], [0.5, 1.5])
        y, u_prev = plant.measure(), fast.last_applied
        v = fast.step(y, r)
        slow.step(y, r, u_prev=u_prev)
        d, ds = fast.diagnostics, slow.diagnostics
        np.testing.assert_allclose(slow.last_plan[0], fast.last_plan[0], atol=1e-12)
        np.testing.assert_allclose(slow.last_plan[1], fast.last_plan[1], atol=1e-6)
        if d.solver_status == "certified":
            n_shortcut += 1
            assert d.qp_solved == 0 and d.iterations == 0 and d.certified
            assert ds.solver_status == "solved" and ds.qp_solved == 1 and ds.iterations > 0
        plant.step(v, tau=rng.normal(scale=0.02, size=2))
    assert n_shortcut >= 20


SELFISH = [c.replace(strategy="selfish") for c in CONSTRAINED]


def _player_qp(cfg, G, u_last, error, r, U, i, j):
    """Player ``j``'s QP (serving output ``i``) given the others' moves, built
    independently: variables ``[U_j; s_i]`` (the slack when output ``i`` is bounded)."""
    cols = block_offsets(list(cfg.Nu))
    rows = block_offsets([b - a + 1 for a, b in zip(cfg.N1, cfg.N2, strict=True)])
    nu = cfg.Nu[j]
    G_ij = G[rows[i], cols[j]]
    others = G[rows[i], :] @ U - G_ij @ U[cols[j]]
    bounded = math.isfinite(cfg.y_min[i]) or math.isfinite(cfg.y_max[i])
    n = nu + int(bounded)
    dmat = difference_matrix(nu)
    P = np.zeros((n, n))
    P[:nu, :nu] = G_ij.T @ G_ij + cfg.move_weight[j] * dmat.T @ dmat
    q = np.zeros(n)
    q[:nu] = -G_ij.T @ (error[rows[i]] - others)
    A = [np.eye(n)]
    lo = [np.full(nu, cfg.u_min[j] - u_last[j])]
    hi = [np.full(nu, cfg.u_max[j] - u_last[j])]
    if bounded:
        P[nu, nu] = cfg.output_bound_weight[i]
        q[nu] = 0.5 * cfg.output_bound_weight[i]
        lo.append([0.0])
        hi.append([np.inf])
    if math.isfinite(cfg.slew_rate[j]):
        s = cfg.slew_rate[j] * cfg.Ts
        A.append(np.hstack([dmat, np.zeros((nu, n - nu))]))
        lo.append(np.full(nu, -s))
        hi.append(np.full(nu, s))
    if bounded:
        y_base = r[i] - error[rows[i]]  # the base prediction of output i
        for side, limit in ((1.0, cfg.y_max[i]), (-1.0, cfg.y_min[i])):
            if math.isfinite(limit):
                A.append(np.hstack([G_ij, np.full((len(y_base), 1), -side)]))
                bound = limit - y_base - others
                inf = np.full(len(bound), np.inf)
                lo.append(-inf if side > 0 else bound)
                hi.append(bound if side > 0 else inf)
    return P, q, np.vstack(A), np.concatenate(lo), np.concatenate(hi)


@pytest.mark.parametrize("config", SELFISH)
def test_constrained_selfish_satisfies_every_players_kkt(config, qp_oracle):
    """At the result, each player's moves (and slack) solve its own QP given the
    others' (a Nash equilibrium), exactly; no fallback."""
    ctrl = EpsacController(config)
    G = ctrl.prediction_matrix
    cols = block_offsets(list(config.Nu))
    rng = np.random.default_rng(14)
    n_active = n_softened = 0
    for u_last, r, error, U in _closed_loop_steps(ctrl, rng, 150):
        d = ctrl.diagnostics
        assert d.fallback == "" and d.certified, (d.solver_status, d.fallback)
        assert d.nash_residual < 1e-7, d.nash_residual
        n_active += d.solver_status != "interior"
        n_softened += d.output_violation > 1e-9
        for i, j in enumerate(config.pairing):
            best = qp_oracle(*_player_qp(config, G, u_last, error, r, U, i, j))
            np.testing.assert_allclose(U[cols[j]], best[: config.Nu[j]], atol=1e-6, rtol=0)
            if len(best) > config.Nu[j]:
                assert best[-1] <= d.output_violation + 1e-9
    assert n_active >= 20
    if config.y_max[0] < math.inf:
        assert n_softened >= 1


@pytest.mark.parametrize("strategy", ["solidary", "selfish"])
@pytest.mark.parametrize("seed", [20, 24])
def test_long_horizons_are_solved_exactly(strategy, seed):
    """N2 = 50, Nu = 5: the QP is ill-conditioned (cond(GᵀG) ~ 1e9, so moves volts apart
    cost nearly the same and ADMM to 1e-6 can land volts away). Every answer equals the
    exact solution of an independent method, SciPy's bounded-variable least squares
    (BVLS, an active-set method) on ``min ‖(R − Ȳ) − G U‖²`` within the input ranges —
    for selfish, on every player's problem given the others' moves."""
    cfg = EpsacConfig(strategy=strategy, constraints="constrained", N2=50, Nu=5)
    ctrl = EpsacController(cfg)
    G = ctrl.prediction_matrix
    cols = block_offsets([5, 5])
    rows = block_offsets([50, 50])
    rng = np.random.default_rng(seed)
    worst = 0.0
    n_active = 0
    for u_last, _, error, U in _closed_loop_steps(ctrl, rng, 200, change_every=50):
        d = ctrl.diagnostics
        assert d.fallback == "" and d.certified, (d.solver_status, d.fallback)
        n_active += d.solver_status != "interior"
        lo = np.concatenate([np.full(5, cfg.u_min[j] - u_last[j]) for j in range(2)])
        hi = np.concatenate([np.full(5, cfg.u_max[j] - u_last[j]) for j in range(2)])
        if strategy == "solidary":
            problems = [(G, error, slice(0, 10))]
        else:
            problems = []
            for i, j in enumerate(cfg.pairing):
                others = G[rows[i], :] @ U - G[rows[i], cols[j]] @ U[cols[j]]
                problems.append((G[rows[i], cols[j]], error[rows[i]] - others, cols[j]))
        for A, target, c in problems:
            ref = lsq_linear(A, target, bounds=(lo[c], hi[c]), method="bvls", tol=1e-15,
                             lsq_solver="exact")
            worst = max(worst, float(np.max(np.abs(U[c] - ref.x))))
    assert n_active >= 50
    assert worst < 1e-6, worst


def test_selfish_best_response_sweeps_are_used_and_converge():
    """With every active-set shortcut disabled, OSQP best-response sweeps reach the same
    point as the exact active-set method."""
    cfg = EpsacConfig(strategy="selfish", constraints="constrained", Nu=(2, 2), N2=15)
    exact = EpsacController(cfg)
    sweeps = EpsacController(cfg)
    game = sweeps._plan.game
    game.max_active_set_iterations = 0
    for qp in game.qps.values():
        qp.use_active_set = False
    rng = np.random.default_rng(15)
    used = 0
    for _ in range(60):
        y, r = rng.normal(scale=0.5, size=2), rng.normal(scale=2.0, size=2)
        u0 = exact.step(y, r)
        game.forget()  # no remembered active set either: sweeps only
        u1 = sweeps.step(y, r)
        np.testing.assert_allclose(u1, u0, atol=1e-6)
        d = sweeps.diagnostics
        if d.solver_status != "interior":
            used += d.qp_solved > 0
            assert d.solver_status in ("nash_certified", "nash_converged")
            assert d.nash_iterations >= 1 and d.iterations > 0
    assert used >= 10


@pytest.mark.parametrize("strategy", ["solidary", "selfish"])
def test_infeasible_output_bounds_are_softened_not_failed(strategy, qp_oracle):
    """Bounds no plan can meet (pitch within 10 µrad of 0.5 rad, one step from rest):
    the soft QP is solved and certified, the violation is reported, nothing falls back."""
    cfg = EpsacConfig(
        strategy=strategy, constraints="constrained", N2=5, y_min=(0.5, -1e3),
        y_max=(0.50001, 1e3),
    )
    ctrl = EpsacController(cfg)
    for _ in range(3):
        u_last = ctrl.last_applied
        v = ctrl.step([0.0, 0.0], [0.6, 0.0])
        d = ctrl.diagnostics
        assert d.fallback == "" and ctrl.fallbacks == 0 and d.certified, d.solver_status
        assert d.output_violation > 0.4  # pitch cannot reach 0.5 rad within the horizon
        assert np.all(v >= np.array(cfg.u_min)) and np.all(v <= np.array(cfg.u_max))
        if strategy == "solidary":
            error, U = ctrl.last_plan
            G = ctrl.prediction_matrix
            want = qp_oracle(*_qp_rows(cfg, G, u_last, error, [0.6, 0.0], soft=True))
            np.testing.assert_allclose(U, want[: G.shape[1]], atol=1e-6)
            np.testing.assert_allclose(d.output_violation, max(want[G.shape[1] :]), atol=1e-9)


def test_a_failed_qp_falls_back_visibly():
    """A QP that is not solved (here: OSQP capped at one iteration, the exact steps
    disabled) is never applied silently: the documented fallback applies, counted and reported."""
    cfg = EpsacConfig(constraints="constrained", qp_max_iter=1)
    ctrl = EpsacController(cfg)
    qp = ctrl._plan.qp
    qp.use_active_set = False
    qp.kkt.refine = lambda *args, **kwargs: (None, 1)
    qp._primal_active_set = lambda *args, **kwargs: (None, 1)
    v = ctrl.step([0.0, 0.0], [0.0, 1.0])
    d = ctrl.diagnostics
    assert d.solver_status == "fallback_clipping" and d.fallback == "qp_max_iter_reached"
    assert ctrl.fallbacks == 1 and d.as_dict()["fallbacks"] == 1 and not d.certified
    assert np.all(v >= np.array(cfg.u_min)) and np.all(v <= np.array(cfg.u_max))
    ctrl.step([0.0, 0.0], [0.0, 1.0])
    assert ctrl.fallbacks == 2


def test_an_unconverged_game_falls_back_to_the_solidary_qp_visibly():
    cfg = EpsacConfig(strategy="selfish", constraints="constrained", N2=15, Nu=2,
                      nash_max_iter=1)
    ctrl = EpsacController(cfg)
    game = ctrl._plan.game
    game.max_active_set_iterations = 0
    rng = np.random.default_rng(17)
    seen = 0
    for _ in range(40):
        game.forget()
        ctrl.step(rng.normal(scale=0.5, size=2), rng.normal(scale=2.0, size=2))
        d = ctrl.diagnostics
        if d.solver_status == "fallback_solidary":
            seen += 1
            assert d.fallback.startswith("nash_max_sweeps") and d.certified
    assert seen >= 1 and ctrl.fallbacks == seen


def test_fixed_qp_reports_vectors_osqp_refuses_instead_of_solving_stale_ones():
    """``l > u`` makes OSQP refuse the update; solving anyway answered the previous data
    (here the setup's unconstrained problem) and said "solved"."""
    from epsac_controller.qp import FixedQp

    qp = FixedQp(np.eye(2), np.eye(2), 1e-6, 1000)
    res = qp.solve(np.array([-5.0, 0.0]), np.array([2.0, -1.0]), np.array([1.0, 1.0]))
    assert not res.ok and not res.certified
    assert res.status == "data_refused"
