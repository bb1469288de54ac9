"""Time of one whole EPSAC control step, per strategy x constraint mode, against cvxpy.

    .venv/bin/python benchmarks/bench_controllers.py [--steps N] [--seed S]

Closed loop on the heli_sim plant ("identified" parameters) with setpoint steps large
enough to saturate the inputs (pitch 0.2 rad, yaw steps 0 -> 1.0 -> -0.5 rad), at the
paper's tuning (N2 = 10, Nu = 1) and at N2 = 50, Nu = 5. For every variant it prints the
median and p99 of ``EpsacController.step`` (the whole step: model, filters, prediction,
optimisation, saturation), the same over the steps in which constraints were active,
and the ratio to the same step with its optimisation solved through cvxpy (OSQP
backend, a DPP problem built once with Parameters, warm-started):

- clipping: the unconstrained problem (11) in cvxpy, then the same saturation;
- solidary constrained: QP (12) in cvxpy when the unconstrained optimum is infeasible
  (the same step logic, only the QP solver swapped);
- selfish constrained: the Nash equilibrium by best-response sweeps of the players'
  QPs in cvxpy, to the same tolerance (what one writes with cvxpy; this package uses
  an exact active-set method with OSQP best-response as its fallback).

The cvxpy twin is driven by the same measurements (replayed) so both solve the same
problems; the largest difference of their outputs is printed. Timings are noisy on a
shared machine: compare ratios measured in one run.
"""

from __future__ import annotations

import argparse
import time

import cvxpy as cp
import numpy as np

from epsac_controller import EpsacConfig, EpsacController
from heli_sim import HeliPlant, parameter_set


def reference(k: int) -> list[float]:
    if k < 200:
        return [0.2, 0.0]
    if k < 600:
        return [0.2, 1.0]
    return [0.2, -0.5]


class CvxpyEpsac(EpsacController):
    """The same controller with its optimisation done by cvxpy (OSQP backend)."""

    def __init__(self, config: EpsacConfig, mode: str) -> None:
        super().__init__(config.replace(constraints="constrained"))
        self.mode = mode
        plan = self._plan
        G, rows, cols = plan.G, plan.rows, plan.cols
        self._opts = dict(
            solver=cp.OSQP,
            warm_start=True,
            eps_abs=config.qp_eps,
            eps_rel=config.qp_eps,
            polish=True,
            max_iter=config.qp_max_iter,
        )
        U = cp.Variable(plan.n_U)
        self._e = cp.Parameter(plan.n_Y)
        self._lo = cp.Parameter(plan.n_U)
        self._hi = cp.Parameter(plan.n_U)
        cost = cp.sum_squares(self._e - G @ U)
        cons = [] if mode == "clipping" else [U >= self._lo, U <= self._hi]
        self._U, self._prob = U, cp.Problem(cp.Minimize(cost), cons)
        self._players = []
        for i, j in enumerate(config.pairing):
            Uj = cp.Variable(cols[j].stop - cols[j].start)
            e_other = cp.Parameter(rows[i].stop - rows[i].start)
            lo, hi = cp.Parameter(Uj.size), cp.Parameter(Uj.size)
            prob = cp.Problem(
                cp.Minimize(cp.sum_squares(e_other - G[rows[i], cols[j]] @ Uj)),
                [Uj >= lo, Uj <= hi],
            )
            self._players.append((i, j, Uj, e_other, lo, hi, prob))

    def _constrained(self, rec, error, y_base, u_last):
        plan = self._plan
        box_lo = (plan.u_min - u_last)[plan.col_in]
        box_hi = (plan.u_max - u_last)[plan.col_in]
        rec.sweeps, rec.residual, rec.iterations, rec.qp_solves, rec.active = 0, 0.0, 0, 0, 0
        rec.fallback, rec.status = "", "cvxpy"
        if self.mode == "clipping" or self.mode == "solidary":
            if self.mode == "solidary":
                U_free = plan.K @ error
                if np.all(U_free >= box_lo) and np.all(U_free <= box_hi):
                    rec.U = U_free
                    return U_free
                self._lo.value, self._hi.value = box_lo, box_hi
            self._e.value = error
            self._prob.solve(**self._opts)
            rec.qp_solves = 1
            rec.U = np.array(self._U.value)
            return rec.U
        # selfish: best-response sweeps, every player's QP in cvxpy
        U = np.clip(plan.K @ error, box_lo, box_hi)
        G = plan.G
        for _sweep in range(self.config.nash_max_iter):
            change = 0.0
            for i, j, Uj, e_other, lo, hi, prob in self._players:
                c, r = plan.cols[j], plan.rows[i]
                others = G[r, :] @ U - G[r, c] @ U[c]
                e_other.value = error[r] - others
                lo.value, hi.value = box_lo[c], box_hi[c]
                prob.solve(**self._opts)
                rec.qp_solves += 1
                change = max(change, float(np.max(np.abs(Uj.value - U[c]))))
                U[c] = Uj.value
            if change <= self.config.nash_tol:
                break
        rec.U = U
        return U


def run(cfg: EpsacConfig, mode: str, steps: int, seed: int):
    """Closed loop with our controller; the cvxpy twin replays the same measurements."""
    rng = np.random.default_rng(seed)
    plant = HeliPlant(parameter_set("identified"))
    ours = EpsacController(cfg)
    twin = CvxpyEpsac(cfg, mode)
    t_ours, t_cvx, active, diff = [], [], [], 0.0
    for k in range(steps):
        y = plant.measure()
        r = reference(k)
        u_prev = ours.last_applied
        t0 = time.perf_counter()
        v = ours.step(y, r)
        t1 = time.perf_counter()
        vt = twin.step(y, r, u_prev=u_prev if k else None)
        t2 = time.perf_counter()
        t_ours.append(t1 - t0)
        t_cvx.append(t2 - t1)
        d = ours.diagnostics
        active.append(d.solver_status not in ("interior", "unconstrained") or d.active_constraints)
        diff = max(diff, float(np.max(np.abs(v - vt))))
        plant.step(v, tau=rng.normal(scale=1e-3, size=2))
    return np.array(t_ours), np.array(t_cvx), np.array(active, dtype=bool), diff


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    tunings = {"paper (N2=10, Nu=1)": {}, "N2=50, Nu=5": {"N2": 50, "Nu": 5}}
    variants = [
        ("solidary", "clipping"),
        ("selfish", "clipping"),
        ("solidary", "constrained"),
        ("selfish", "constrained"),
    ]
    print(f"{args.steps} closed-loop steps per variant; times in microseconds")
    header = (
        f"{'tuning':<20} {'variant':<22} {'median':>8} {'p99':>8} {'act.%':>6} "
        f"{'med.act':>8} {'p99.act':>8} | {'cvxpy med':>10} {'ratio':>7} "
        f"{'ratio.act':>9} {'max|dv| V':>10}"
    )
    print(header)
    print("-" * len(header))
    for tname, extra in tunings.items():
        for strategy, constraints in variants:
            cfg = EpsacConfig(strategy=strategy, constraints=constraints, **extra)
            mode = "clipping" if constraints == "clipping" else strategy
            t, tc, act, diff = run(cfg, mode, args.steps, args.seed)
            us, usc = t * 1e6, tc * 1e6
            med_act = np.median(us[act]) if act.any() else float("nan")
            p99_act = np.percentile(us[act], 99) if act.any() else float("nan")
            ratio = np.median(usc) / np.median(us)
            ratio_act = np.median(usc[act]) / med_act if act.any() else float("nan")
            print(
                f"{tname:<20} {strategy + '-' + constraints:<22} {np.median(us):8.1f} "
                f"{np.percentile(us, 99):8.1f} {100 * act.mean():6.1f} {med_act:8.1f} "
                f"{p99_act:8.1f} | {np.median(usc):10.1f} {ratio:7.1f} {ratio_act:9.1f} "
                f"{diff:10.2e}"
            )
    print(
        "act.% = steps with an active constraint (saturated clip / QP or game solved);"
        " ratio = cvxpy median / ours."
    )


if __name__ == "__main__":
    main()
