"""Time of one whole EPSAC control step, per strategy x constraint mode, against cvxpy.

    .venv/bin/python benchmarks/bench_controllers.py [--steps N] [--seed S]
        [--cvxpy-steps N] [--cvxpy-budget SECONDS]

Closed loop on the heli_sim plant ("identified" parameters) with setpoint steps large
enough to saturate the inputs (pitch 0.2 rad, yaw steps 0 -> 1.0 -> -0.5 rad), at the
paper's tuning (N2 = 10, Nu = 1) and at N2 = 50, Nu = 5, every strategy x constraint
mode, and the constrained variants at the paper's tuning with soft pitch bounds
[-0.05, 0.15] rad (the setpoint beyond them; no cvxpy twin there). Per row it prints:

- ours: median and p99 of ``EpsacController.step`` (the whole step: model, filters,
  prediction, optimisation, saturation; wall clock), the p99 of the same in CPU time of
  the thread (``time.thread_time``: wall p99 well above it means the process was
  descheduled — the machine is shared), and the median/p99 over the steps in which a
  constraint was active;
- the same controller with its exact active-set shortcuts turned off ("OSQP path": every
  constrained step goes through OSQP, or for selfish through best-response sweeps of
  OSQP player problems), to show what the shortcuts buy and what OSQP costs;
- cvxpy: the same step with its optimisation solved through cvxpy (OSQP backend, the
  same QP as a DPP problem with Parameters built once, warm-started, the same OSQP
  settings as ours plus OSQP's polishing): clipping = problem (11) then the same
  saturation; solidary constrained = QP (12) when the unconstrained optimum is
  infeasible; selfish constrained = the Nash equilibrium by best-response sweeps of the
  players' QPs to the same tolerance. The twin is given our controller's exact state
  before each step it solves, so both solve the same problem. It solves at most
  ``--cvxpy-steps`` steps spread evenly over the run and stops after
  ``--cvxpy-budget`` seconds per row (the column ``cvx n`` says how many it did): the
  selfish best-response twin at N2 = 50 takes ~0.1-1 s per step. Ratios are medians
  over the same steps: cvxpy / ours.

A second table compares the answers on the steps the twin solved: the largest
difference of the applied inputs, how many steps differ by more than 1e-4 V, and each
answer's first-order residual, measured independently: the Jacobi-scaled projected
gradient ``max|x − clip(x − ∇f(x)/diag(P), l, u)|`` in volts, zero exactly at the
minimiser of a box-constrained QP (for selfish: of every player's QP given the others'
moves); for solidary also the relative cost excess of cvxpy's answer over ours and its
largest bound violation. At N2 = 50, Nu = 5 the QP is ill-conditioned (cond(GᵀG) ~ 1e9):
moves volts apart cost nearly the same, so ADMM's answer can sit far from the minimiser.

Timings are noisy on a shared machine: compare ratios measured in one run; the load
average is printed before and after.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
import warnings

import cvxpy as cp
import numpy as np

from epsac_controller import EpsacConfig, EpsacController
from heli_sim import HeliPlant, parameter_set

TUNINGS = {
    "paper (N2=10, Nu=1)": {},
    "N2=50, Nu=5": {"N2": 50, "Nu": 5},
    # soft output bounds (constrained variants only; the cvxpy twin covers input ranges)
    "paper, pitch bounded": {"y_min": (-0.05, -math.inf), "y_max": (0.15, math.inf)},
}
VARIANTS = [
    ("solidary", "clipping"),
    ("selfish", "clipping"),
    ("solidary", "constrained"),
    ("selfish", "constrained"),
]


def reference(k: int) -> list[float]:
    if k < 200:
        return [0.2, 0.0]
    if k < 600:
        return [0.2, 1.0]
    return [0.2, -0.5]


class CvxpyEpsac(EpsacController):
    """The same controller with its optimisation done by cvxpy (OSQP backend)."""

    def __init__(self, config: EpsacConfig, mode: str) -> None:
        if any(math.isfinite(s) for s in config.slew_rate) or any(
            math.isfinite(y) for y in config.y_min + config.y_max
        ):
            raise ValueError("config: the cvxpy twin covers input ranges only")
        super().__init__(config.replace(constraints="constrained"))
        self.mode = mode
        plan = self._plan
        G, rows, cols = plan.G, plan.rows, plan.cols
        self._opts = {
            "solver": cp.OSQP,
            "warm_start": True,
            "eps_abs": config.qp_eps,
            "eps_rel": config.qp_eps,
            "check_dualgap": False,
            "polishing": True,
            "max_iter": config.qp_max_iter,
        }
        # the same QP as ours: ½UᵀHU − (Gᵀe)ᵀU, scaled by 1/mean(diag H)
        H = G.T @ G
        scale = 1.0 / float(np.mean(np.diag(H)))
        U = cp.Variable(plan.n_U)
        self._q = cp.Parameter(plan.n_U)
        self._lo = cp.Parameter(plan.n_U)
        self._hi = cp.Parameter(plan.n_U)
        cost = 0.5 * cp.quad_form(U, cp.psd_wrap(scale * H)) + self._q @ U
        cons = [] if mode == "clipping" else [U >= self._lo, U <= self._hi]
        self._scale = scale
        self._U, self._prob = U, cp.Problem(cp.Minimize(cost), cons)
        self._players = []
        for i, j in enumerate(config.pairing):
            G_ij = G[rows[i], cols[j]]
            P_j = G_ij.T @ G_ij
            s_j = 1.0 / float(np.mean(np.diag(P_j)))
            Uj = cp.Variable(cols[j].stop - cols[j].start)
            q_j = cp.Parameter(Uj.size)
            lo, hi = cp.Parameter(Uj.size), cp.Parameter(Uj.size)
            prob = cp.Problem(
                cp.Minimize(0.5 * cp.quad_form(Uj, cp.psd_wrap(s_j * P_j)) + q_j @ Uj),
                [Uj >= lo, Uj <= hi],
            )
            self._players.append((i, j, s_j, Uj, q_j, lo, hi, prob))

    def take_state(self, state: tuple[np.ndarray, bool]) -> None:
        """Start the next step from the given controller state (``(z, first)``)."""
        self._z, self._first = state[0].copy(), state[1]

    def _constrained(self, rec, error, y_base, u_last):
        plan = self._plan
        box_lo = (plan.u_min - u_last)[plan.col_in]
        box_hi = (plan.u_max - u_last)[plan.col_in]
        rec.sweeps, rec.residual, rec.iterations, rec.qp_solves, rec.active = 0, 0.0, 0, 0, 0
        rec.fallback, rec.status, rec.certified, rec.violation = "", "cvxpy", False, 0.0
        rec.bounds, rec.x_full = (box_lo, box_hi), None
        if self.mode in ("clipping", "solidary"):
            if self.mode == "solidary":
                U_free = plan.K @ error
                if np.all(U_free >= box_lo) and np.all(U_free <= box_hi):
                    rec.U = U_free
                    return U_free
                self._lo.value, self._hi.value = box_lo, box_hi
            self._q.value = -self._scale * (plan.G.T @ error)
            self._prob.solve(**self._opts)
            rec.qp_solves = 1
            rec.U = np.array(self._U.value)
            return rec.U
        # selfish: best-response sweeps, every player's QP in cvxpy
        U = np.clip(plan.K @ error, box_lo, box_hi)
        G = plan.G
        for _sweep in range(self.config.nash_max_iter):
            change = 0.0
            for i, j, s_j, Uj, q_j, lo, hi, prob in self._players:
                c, r = plan.cols[j], plan.rows[i]
                others = G[r, :] @ U - G[r, c] @ U[c]
                q_j.value = -s_j * (G[r, c].T @ (error[r] - others))
                lo.value, hi.value = box_lo[c], box_hi[c]
                prob.solve(**self._opts)
                rec.qp_solves += 1
                change = max(change, float(np.max(np.abs(Uj.value - U[c]))))
                U[c] = Uj.value
            if change <= self.config.nash_tol:
                break
        rec.U = U
        return U


def disable_shortcuts(ctrl: EpsacController) -> None:
    """Every constrained step through OSQP (the "OSQP path" columns)."""
    plan = ctrl._plan
    if plan.qp is not None:
        plan.qp.use_active_set = False
    if plan.game is not None:
        plan.game.max_active_set_iterations = 0
        for qp in plan.game.qps.values():
            qp.use_active_set = False


def run_ours(cfg: EpsacConfig, steps: int, seed: int, shortcuts: bool = True):
    """Closed loop; returns times (wall, CPU), active flags, and per-step records."""
    rng = np.random.default_rng(seed)
    plant = HeliPlant(parameter_set("identified"))
    ctrl = EpsacController(cfg)
    if not shortcuts:
        disable_shortcuts(ctrl)
    wall, cpu, active, records = [], [], [], []
    for k in range(steps):
        y = plant.measure()
        r = reference(k)
        state = (ctrl._z.copy(), ctrl._first)
        if not shortcuts and ctrl._plan.game is not None:
            ctrl._plan.game._last = None  # no remembered equilibrium either
        c0 = time.thread_time()
        t0 = time.perf_counter()
        v = ctrl.step(y, r)
        t1 = time.perf_counter()
        c1 = time.thread_time()
        wall.append(t1 - t0)
        cpu.append(c1 - c0)
        d = ctrl.diagnostics
        active.append(d.solver_status not in ("interior", "unconstrained") or d.active_constraints)
        error, U = ctrl.last_plan
        records.append((state, y, r, v, error, U, d.solver_status))
        plant.step(v, tau=rng.normal(scale=1e-3, size=2))
    return np.array(wall), np.array(cpu), np.array(active, dtype=bool), records


@contextlib.contextmanager
def c_stdout_silenced():
    """OSQP's C code prints "Polishing not needed" whatever ``verbose`` says
    (osqp/osqp#785): the twin's solves run with file descriptor 1 on /dev/null."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def run_twin(cfg: EpsacConfig, mode: str, records, max_steps: int, budget_s: float):
    """The cvxpy twin on evenly spread steps, from our state; stops at the budget."""
    twin = CvxpyEpsac(cfg, mode)
    index = np.unique(np.linspace(0, len(records) - 1, max_steps).astype(int))
    times, done, answers = [], [], []
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught, c_stdout_silenced():
        warnings.simplefilter("always")
        for k in index:
            state, y, r, _v, _e, _U, _s = records[k]
            twin.take_state(state)
            t0 = time.perf_counter()
            vt = twin.step(y, r)
            times.append(time.perf_counter() - t0)
            done.append(k)
            answers.append((vt, twin.last_plan[1]))
            if time.perf_counter() - start > budget_s:
                break
    inaccurate = sum("inaccurate" in str(w.message) for w in caught)
    return np.array(times), np.array(done, dtype=int), answers, inaccurate


def natural_residual(P, q, x, lo, hi) -> float:
    """``max|x − clip(x − (Px + q)/diag(P), lo, hi)|``: 0 exactly at the box QP's minimiser."""
    return float(np.max(np.abs(x - np.clip(x - (P @ x + q) / np.diag(P), lo, hi))))


def residuals(ctrl: EpsacController, strategy: str, error, U, u_last) -> float:
    """First-order residual of the moves ``U`` (solidary QP, or every player's QP)."""
    plan = ctrl._plan
    G = plan.G
    lo = (plan.u_min - u_last)[plan.col_in]
    hi = (plan.u_max - u_last)[plan.col_in]
    if strategy == "solidary":
        return natural_residual(G.T @ G, -G.T @ error, U, lo, hi)
    worst = 0.0
    for i, j in enumerate(ctrl.config.pairing):
        r, c = plan.rows[i], plan.cols[j]
        others = G[r, :] @ U - G[r, c] @ U[c]
        P_j = G[r, c].T @ G[r, c]
        worst = max(worst, natural_residual(P_j, -G[r, c].T @ (error[r] - others), U[c],
                                            lo[c], hi[c]))
    return worst


def compare(cfg: EpsacConfig, strategy: str, records, done, answers):
    """Agreement of ours and the twin on the steps the twin solved (constrained)."""
    ctrl = EpsacController(cfg)
    G = ctrl._plan.G
    n_diff, max_dv, res_ours, res_twin = 0, 0.0, 0.0, 0.0
    excess, violation = [], 0.0
    for k, (vt, Ut) in zip(done, answers, strict=True):
        state, _y, _r, v, error, U, _status = records[k]
        u_last = state[0][ctrl._plan.sl_u]
        dv = float(np.max(np.abs(v - vt)))
        max_dv = max(max_dv, dv)
        res_ours = max(res_ours, residuals(ctrl, strategy, error, U, u_last))
        res_twin = max(res_twin, residuals(ctrl, strategy, error, Ut, u_last))
        lo = (ctrl._plan.u_min - u_last)[ctrl._plan.col_in]
        hi = (ctrl._plan.u_max - u_last)[ctrl._plan.col_in]
        violation = max(violation, float(np.max(np.maximum(lo - Ut, Ut - hi))))
        if dv > 1e-4:
            n_diff += 1
            if strategy == "solidary":
                j_ours = float(np.sum((error - G @ U) ** 2))
                j_twin = float(np.sum((error - G @ Ut) ** 2))
                excess.append((j_twin - j_ours) / j_ours)
    return n_diff, max_dv, res_ours, res_twin, excess, violation


def osqp_settings_study(steps: int, seed: int) -> None:
    """The cause of the first version's multi-millisecond steps, replayed.

    Collects the QPs (12) OSQP saw in the solidary-constrained closed loop at the paper's
    tuning (box rows only) and solves each, in order and warm-started, with plain OSQP
    under three settings.
    """
    import osqp
    import scipy.sparse as sp

    cfg = EpsacConfig(constraints="constrained")
    *_, records = run_ours(cfg, steps, seed)
    ctrl = EpsacController(cfg)
    plan = ctrl._plan
    G = plan.G
    H = G.T @ G
    sigma = float(np.mean(np.diag(H)))
    problems = []
    for state, _y, _r, _v, error, _U, status in records:
        if status in ("certified", "solved"):
            u_last = state[0][plan.sl_u]
            lo, hi = plan.u_min - u_last, plan.u_max - u_last
            problems.append((-(G.T @ error) / sigma, lo, hi))
    settings = {
        "first version: eps 1e-9, polishing, duality-gap test on (OSQP 1.x default)": {
            "eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True},
        "eps 1e-9, polishing, duality-gap test off": {
            "eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "check_dualgap": False},
        "now: eps 1e-6, duality-gap test off (answer then certified on its active set)": {
            "eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": False, "check_dualgap": False},
    }
    print(f"\nOSQP alone on the {len(problems)} QPs (12) of the solidary-constrained run at the "
          "paper's tuning (warm-started, in order):")
    print(f"  {'settings':<78} {'iterations med/p99/max':>24} {'solve us med/p99':>17}")
    for name, extra in settings.items():
        solver = osqp.OSQP()
        solver.setup(sp.triu(sp.csc_matrix(H / sigma), format="csc"), np.zeros(2),
                     sp.csc_matrix(np.eye(2)), np.full(2, -np.inf), np.full(2, np.inf),
                     verbose=False, max_iter=10000, check_termination=5, warm_starting=True,
                     **extra)
        its, times = [], []
        with c_stdout_silenced():
            for q, lo, hi in problems:
                t0 = time.perf_counter()
                solver.update(q=q, l=lo, u=hi)
                res = solver.solve(raise_error=False)
                times.append(time.perf_counter() - t0)
                its.append(res.info.iter)
        its_a, us = np.array(its), np.array(times) * 1e6
        print(f"  {name:<78} {np.median(its_a):7.0f} {np.percentile(its_a, 99):7.0f} "
              f"{its_a.max():7d}   {np.median(us):7.1f} {np.percentile(us, 99):8.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cvxpy-steps", type=int, default=250,
                        help="steps the cvxpy twin solves per row, spread evenly (default 250)")
    parser.add_argument("--cvxpy-budget", type=float, default=30.0,
                        help="seconds the cvxpy twin may take per row (default 30)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
          f"{args.steps} closed-loop steps per variant; times in microseconds")
    header = (
        f"{'tuning':<20} {'variant':<22} {'median':>7} {'p99':>7} {'cpu99':>7} "
        f"{'act%':>5} {'med.a':>7} {'p99.a':>7} | {'osqp med':>8} {'p99':>7} | "
        f"{'cvx n':>5} {'cvx med':>8} {'ratio':>6} {'r.act':>6}"
    )
    print(header)
    print("-" * len(header))
    agreement = []
    for tname, extra in TUNINGS.items():
        for strategy, constraints in VARIANTS:
            bounded = "y_min" in extra
            if bounded and constraints == "clipping":
                continue
            cfg = EpsacConfig(strategy=strategy, constraints=constraints, **extra)
            mode = "clipping" if constraints == "clipping" else strategy
            wall, cpu, act, records = run_ours(cfg, args.steps, args.seed)
            us, cpu_us = wall * 1e6, cpu * 1e6
            if constraints == "constrained":
                w2, _, _, _ = run_ours(cfg, args.steps, args.seed, shortcuts=False)
                osqp = f"{np.median(w2) * 1e6:8.1f} {np.percentile(w2, 99) * 1e6:7.1f}"
            else:
                osqp = f"{'-':>8} {'-':>7}"
            med_act = np.median(us[act]) if act.any() else float("nan")
            p99_act = np.percentile(us[act], 99) if act.any() else float("nan")
            row = (
                f"{tname:<20} {strategy + '-' + constraints:<22} {np.median(us):7.1f} "
                f"{np.percentile(us, 99):7.1f} {np.percentile(cpu_us, 99):7.1f} "
                f"{100 * act.mean():5.1f} {med_act:7.1f} {p99_act:7.1f} | {osqp} | "
            )
            if bounded:
                print(f"{row}{'-':>5} {'-':>8} {'-':>6} {'-':>6}", flush=True)
                continue
            tc, done, answers, inaccurate = run_twin(
                cfg, mode, records, args.cvxpy_steps, args.cvxpy_budget
            )
            tc_us = tc * 1e6
            ratio = np.median(tc_us) / np.median(us[done])
            act_done = act[done]
            ratio_act = (
                np.median(tc_us[act_done]) / np.median(us[done][act_done])
                if act_done.any()
                else float("nan")
            )
            print(
                f"{row}{len(done):5d} {np.median(tc_us):8.1f} {ratio:6.1f} {ratio_act:6.1f}",
                flush=True,
            )
            if constraints == "constrained":
                agreement.append((tname, strategy, len(done), inaccurate,
                                  *compare(cfg, strategy, records, done, answers)))
    print(
        "act% = steps with an active constraint (saturated clip / QP or game solved); "
        "med.a, p99.a over those;\nosqp = the same controller with its exact active-set "
        "shortcuts off; ratio = cvxpy median / ours over the steps the twin solved "
        "(r.act: constraint-active ones).\n"
    )
    print("Answers on the steps the cvxpy twin solved (constrained variants):")
    header = (
        f"{'tuning':<20} {'variant':<10} {'steps':>5} {'inacc':>5} {'>1e-4V':>6} "
        f"{'max|dv| V':>9} {'res ours V':>10} {'res cvx V':>9} {'cost excess cvx':>17} "
        f"{'viol cvx V':>10}"
    )
    print(header)
    print("-" * len(header))
    for tname, strategy, n, inacc, n_diff, max_dv, r_o, r_t, excess, viol in agreement:
        cost = (f"{min(excess):+.1e}..{max(excess):+.1e}" if excess else "-")
        print(
            f"{tname:<20} {strategy:<10} {n:5d} {inacc:5d} {n_diff:6d} {max_dv:9.2e} "
            f"{r_o:10.1e} {r_t:9.1e} {cost:>17} {max(viol, 0.0):10.1e}"
        )
    print(
        "inacc = cvxpy's 'Solution may be inaccurate' warnings; res = Jacobi-scaled "
        "projected-gradient residual (0 at the minimiser;\nselfish: every player's); cost "
        "excess = (J_cvxpy − J_ours)/J_ours on the differing steps; viol = cvxpy's largest "
        "input-range violation."
    )
    osqp_settings_study(args.steps, args.seed)
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
