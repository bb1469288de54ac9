"""A quadratic programme with fixed matrices, solved by OSQP with vector updates.

The QP (12) of constrained EPSAC, written in OSQP's form

    minimise ½ xᵀ P x + qᵀ x   subject to   l ≤ A x ≤ u,

has ``P`` and ``A`` fixed by the configuration (model, horizons, weights) while ``q``,
``l`` and ``u`` change every sample. :class:`FixedQp` sets OSQP up once (one KKT
factorisation), then per solve only updates the vectors and warm-starts from the last
solution; a configuration change builds a new :class:`FixedQp`.

Before calling OSQP, :meth:`FixedQp.solve` checks whether the unconstrained minimiser
``−P⁻¹q`` (one precomputed matrix product) satisfies the constraints: if it does, it is
the QP's exact solution (the problem is convex), and OSQP is not called. This also keeps
OSQP 1.x from printing "Polishing not needed" on every interior solve (osqp/osqp#785:
that message ignores ``verbose=False``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["INFTY", "OSQP_STATUS", "FixedQp", "QpResult"]

FloatArray = NDArray[np.float64]

#: OSQP status values (``osqp.SolverStatus``) and the names reported in diagnostics.
OSQP_STATUS: dict[int, str] = {
    1: "solved",
    2: "solved_inaccurate",
    3: "primal_infeasible",
    4: "primal_infeasible_inaccurate",
    5: "dual_infeasible",
    6: "dual_infeasible_inaccurate",
    7: "max_iter_reached",
    8: "time_limit_reached",
    9: "non_convex",
    10: "interrupted",
    11: "unsolved",
}
_SOLVED = 1
_REFINABLE = (2, 7)  # solved inaccurate, max iterations reached
#: OSQP_INFTY: bounds at or beyond it mean "none".
INFTY = 1e30


@dataclass(frozen=True)
class QpResult:
    """Outcome of one :meth:`FixedQp.solve`.

    Attributes:
        x: The minimiser (the unconstrained one when ``status == "interior"``).
        ok: Whether ``x`` is a solution to the stated tolerance.
        status: ``"interior"`` (unconstrained minimiser feasible, OSQP not called) or
            an OSQP status name (:data:`OSQP_STATUS`).
        iterations: OSQP's ADMM iterations (0 when not called).
        active: Number of constraint rows at a bound (within the tolerance); ``-1``
            when not counted (:meth:`FixedQp.count_active`).
        called_solver: Whether OSQP ran.
    """

    x: FloatArray
    ok: bool
    status: str
    iterations: int
    active: int
    called_solver: bool


class FixedQp:
    """``min ½xᵀPx + qᵀx  s.t.  l ≤ Ax ≤ u`` with ``P ≻ 0`` and ``A`` fixed.

    Args:
        P: Hessian, symmetric positive definite (dense, ``n × n``).
        A: Constraint matrix (dense, ``m × n``).
        eps: OSQP's ``eps_abs`` and ``eps_rel``.
        max_iter: OSQP's iteration limit.
    """

    def __init__(self, P: FloatArray, A: FloatArray, eps: float, max_iter: int) -> None:
        P = np.asarray(P, dtype=float)
        A = np.asarray(A, dtype=float)
        n = P.shape[0]
        self.n = n
        self.m = A.shape[0]
        self.A = A
        self.eps = float(eps)
        # −P⁻¹, for the interior check (P is small: n = Σ Nu_j)
        self._neg_p_inv = -np.linalg.inv(P)
        self._p = P
        self._q_last = np.zeros(n)
        # EPSAC's Hessians are small in absolute terms (GᵀG ~ 1e-4 at the paper's
        # tuning); OSQP's absolute tolerances and polishing regularisation are not
        # scale-free, so the objective is divided by the mean of diag(P) (the minimiser
        # is unchanged; ``q`` is divided likewise at each solve).
        self._sigma = float(np.mean(np.diag(P)))
        self._solver = osqp.OSQP()
        self._solver.setup(
            sp.triu(sp.csc_matrix(P / self._sigma), format="csc"),
            np.zeros(n),
            sp.csc_matrix(A),
            np.full(self.m, -np.inf),
            np.full(self.m, np.inf),
            verbose=False,
            eps_abs=self.eps,
            eps_rel=self.eps,
            eps_prim_inf=1e-6,
            eps_dual_inf=1e-6,
            max_iter=int(max_iter),
            polishing=True,
            polish_refine_iter=5,
            check_termination=5,
            warm_starting=True,
        )
        # osqp's public solve() copies the whole info struct into a SimpleNamespace on
        # every call, which costs more than solving these small problems; the extension
        # object it wraps exposes the same fields.
        self._ext = getattr(self._solver, "_solver", None)

    def unconstrained(self, q: FloatArray) -> FloatArray:
        """The unconstrained minimiser ``−P⁻¹q``."""
        return self._neg_p_inv @ q

    def _refine(
        self, x: FloatArray, y: FloatArray, lower: FloatArray, upper: FloatArray
    ) -> tuple[FloatArray, bool]:
        """Exact solution on OSQP's active set when OSQP's own polishing did not succeed.

        Rows with a nonzero dual (``y > 0``: upper bound, ``y < 0``: lower) are taken as
        active, the equality-constrained KKT system is solved, and the result is kept if
        it is feasible with multipliers of the right sign (a certificate of optimality);
        otherwise OSQP's ``x`` stands. Returns ``(x, certified)``. ADMM's residual
        tolerance does not bound the error of ``x`` on ill-conditioned ``P``; this does.
        """
        scale = 1e-7 * (1.0 + np.max(np.abs(y), initial=0.0))
        up = y > scale
        lo = y < -scale
        act = np.flatnonzero(up | lo)
        n = self.n
        kkt = np.zeros((n + act.size, n + act.size))
        kkt[:n, :n] = self._p
        kkt[:n, n:] = self.A[act].T
        kkt[n:, :n] = self.A[act]
        rhs = np.concatenate([-self._q_last, np.where(up[act], upper[act], lower[act])])
        try:
            sol = np.linalg.solve(kkt, rhs)
        except np.linalg.LinAlgError:
            return x, False
        x_new, mu = sol[:n], sol[n:]
        ax = self.A @ x_new
        tol = 1e-9 * (1.0 + np.abs(ax))
        if np.any(ax < lower - tol) or np.any(ax > upper + tol):
            return x, False
        if np.any(mu[up[act]] < -1e-12) or np.any(mu[lo[act]] > 1e-12):
            return x, False
        return x_new, True

    def count_active(self, x: FloatArray, lower: FloatArray, upper: FloatArray) -> int:
        """Constraint rows of ``A x`` within the tolerance of a finite bound."""
        ax = self.A @ x
        tol = 1e-6 * (1.0 + np.abs(ax))
        hit = (np.abs(ax - lower) <= tol) | (np.abs(ax - upper) <= tol)
        return int(np.count_nonzero(hit))

    def solve(self, q: FloatArray, lower: FloatArray, upper: FloatArray) -> QpResult:
        """Solve with the given vectors (bounds beyond ``±1e30`` mean "none").

        Returns the unconstrained minimiser without calling OSQP when it is feasible.
        """
        x0 = self._neg_p_inv @ q
        ax = self.A @ x0
        if np.all(ax >= lower) and np.all(ax <= upper):
            return QpResult(x0, True, "interior", 0, 0, False)
        return self.solve_osqp(q, lower, upper)

    def solve_osqp(self, q: FloatArray, lower: FloatArray, upper: FloatArray) -> QpResult:
        """Solve with OSQP (vectors updated, warm start from the last solution).

        Bounds beyond ``±1e30`` (OSQP_INFTY) mean "none". ``active`` is left at ``-1``
        (count it with :meth:`count_active` when needed: it is not on the control path).
        """
        self._q_last = q
        if self._ext is not None:
            ext = self._ext
            ext.update_data_vec(q=q / self._sigma, l=lower, u=upper)
            ext.solve()
            info = ext.info
            status_val = info.status_val
            iterations = info.iter
            x = np.array(ext.solution.x)
            if status_val == _SOLVED and info.status_polish != 1:
                x, _ = self._refine(x, np.array(ext.solution.y), lower, upper)
            elif status_val in _REFINABLE:
                # an iterate that ran out of iterations is kept only if certified optimal
                x, certified = self._refine(x, np.array(ext.solution.y), lower, upper)
                if certified:
                    status_val = _SOLVED
        else:  # pragma: no cover - only without the extension attribute
            self._solver.update(q=q / self._sigma, l=lower, u=upper)
            res = self._solver.solve(raise_error=False)
            status_val = res.info.status_val
            iterations = res.info.iter
            x = np.array(res.x, dtype=float)
        ok = status_val == _SOLVED
        status = "solved" if ok else OSQP_STATUS.get(int(status_val), f"osqp_{status_val}")
        return QpResult(x, ok, status, int(iterations), -1, True)
