"""A quadratic programme with fixed matrices: certified active sets, then OSQP.

The QP (12) of constrained EPSAC, written in OSQP's form

    minimise ½ xᵀ P x + qᵀ x   subject to   l ≤ A x ≤ u,

has ``P ≻ 0`` and ``A`` fixed by the configuration (model, horizons, weights) while
``q``, ``l`` and ``u`` change every sample. :class:`FixedQp` sets OSQP up once (one KKT
factorisation) and keeps it; a configuration change builds a new :class:`FixedQp`.
:meth:`FixedQp.solve` returns, in this order:

1. ``"interior"``: the unconstrained minimiser ``−P⁻¹q`` when it is feasible (the problem
   is convex, so it is the solution);
2. ``"certified"``: the solution on the active set of the previous solve, or on a set a
   few primal-dual active-set steps reach from it (from the rows the unconstrained
   minimiser violates when there is no previous set), when it carries the KKT
   certificate of :class:`~epsac_controller.active_set.KktActiveSet` (feasible,
   multipliers of the right signs, stationary): provably the QP's solution, and OSQP is
   not called;
3. ``"solved"``: OSQP's answer (vectors updated, warm-started in ``x`` and ``y`` from
   the last solution), made exact: the active set OSQP identifies is certified, or, when
   it cannot be, a primal active-set method continues from the feasible point nearest
   OSQP's iterate and its end point is (``QpResult.certified``). OSQP's own polishing is
   off: this step does the same job and proves its result.

OSQP settings, and why: OSQP 1.x also stops on the duality gap (``check_dualgap``, on
by default), which for these problems — Hessians of ~1e-4 in absolute terms — keeps
ADMM running for thousands of iterations at tight tolerances even for two variables
(``docs/controllers.md``). The exact answer comes from step 3's certificate, so ADMM
only has to identify the active set: the duality-gap test is off and ``eps``
(``EpsacConfig.qp_eps``, default 1e-6) is moderate. The objective is divided by the
mean of ``diag P`` over the variables that are not slacks (OSQP's tolerances are
absolute; the minimiser is unchanged; the slacks' weights ``ρ`` would set the scale
otherwise).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from epsac_controller.active_set import Candidate, KktActiveSet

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
    -1: "data_refused",  # ours: OSQP refused the vectors (e.g. l > u), nothing solved
}
_SOLVED = 1
_REFUSED = -1
_REFINABLE = (1, 2, 7)  # solved, solved inaccurate, max iterations: worth certifying
#: OSQP_INFTY: bounds at or beyond it mean "none".
INFTY = 1e30
#: Active-set refinements tried from a guess (each one small linear solve).
ACTIVE_SET_TRIES = 4


@dataclass(slots=True)
class QpResult:
    """Outcome of one :meth:`FixedQp.solve`.

    Attributes:
        x: The minimiser.
        ok: Whether ``x`` is a solution (certified, or OSQP solved to its tolerance).
        status: ``"interior"``, ``"certified"``, ``"solved"`` or another OSQP status
            name (:data:`OSQP_STATUS`), see the module docstring.
        iterations: OSQP's ADMM iterations (0 when not called).
        called_solver: Whether OSQP ran.
        certified: Whether ``x`` carries the KKT certificate (exact up to rounding).
        active_set_tries: Active-set linear solves done.
        candidate: The certified active-set solution (``None`` for ``"interior"`` and
            uncertified results).
    """

    x: FloatArray
    ok: bool
    status: str
    iterations: int
    called_solver: bool
    certified: bool
    active_set_tries: int
    candidate: Candidate | None = None


class FixedQp:
    """``min ½xᵀPx + qᵀx  s.t.  l ≤ Ax ≤ u`` with ``P ≻ 0`` and ``A`` fixed.

    Args:
        P: Hessian, symmetric positive definite (dense, ``n × n``).
        A: Constraint matrix (dense, ``m × n``).
        eps: OSQP's ``eps_abs`` and ``eps_rel``.
        max_iter: OSQP's iteration limit.
        slack: Indices of slack variables (soft constraints), for
            :meth:`feasible_point`; the objective is divided by the mean of ``diag P``
            over the other variables for OSQP.
    """

    def __init__(
        self,
        P: FloatArray,
        A: FloatArray,
        eps: float,
        max_iter: int,
        slack: Sequence[int] = (),
    ) -> None:
        P = np.asarray(P, dtype=float)
        A = np.asarray(A, dtype=float)
        n = P.shape[0]
        self.n = n
        self.m = A.shape[0]
        self.A = A
        self.P = P
        self.eps = float(eps)
        self.slack = [int(k) for k in slack]
        # rows that bound one variable (unit rows): clipped to by :meth:`feasible_point`
        unit = (np.count_nonzero(A, axis=1) == 1) & np.isclose(np.abs(A).sum(axis=1), 1.0)
        unit &= A.max(axis=1) == 1.0
        self._bound_row = np.flatnonzero(unit)
        self._bound_var = np.argmax(A[self._bound_row], axis=1)
        p_inv = cast(FloatArray, np.linalg.inv(P))
        self._neg_p_inv = -p_inv
        self.kkt = KktActiveSet(P, A, A, p_inv)
        #: Whether steps 2 of the module docstring run (tests and benchmarks turn it off).
        self.use_active_set = True
        self.max_active_set_tries = ACTIVE_SET_TRIES
        self._sigma = float(np.mean(np.delete(np.diag(P), self.slack)))
        self._last: Candidate | None = None  # the last certified solution
        self._warm: tuple[FloatArray, FloatArray] | None = None  # OSQP's last (x, y)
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
            polishing=False,
            check_dualgap=False,
            check_termination=5,
            warm_starting=True,
        )
        # The extension solver that osqp.OSQP wraps (its private ``_solver``), used because
        # OSQP 1.1's public API cannot do two things this needs: ``update()`` discards the
        # status of ``update_data_vec`` (a refused vector update, e.g. l > u, would then
        # silently solve the previous sample's problem), and ``solve()`` copies the whole
        # info struct into a SimpleNamespace per call, which doubles the cost of these
        # small solves (2-variable box QP: 38 us public vs 18 us, osqp 1.1.3). Without the
        # attribute (another OSQP version) :meth:`_osqp` falls back to the public API.
        self._ext = getattr(self._solver, "_solver", None)

    def precompute(self, can_lower: NDArray[np.bool_], can_upper: NDArray[np.bool_]) -> int:
        """Prepare every active set up front when there are few (see
        :meth:`~epsac_controller.active_set.KktActiveSet.precompute`)."""
        return self.kkt.precompute(can_lower, can_upper)

    def forget(self) -> None:
        """Drop the remembered active set and warm start (runs are reproducible)."""
        self._last = None
        self._warm = None

    def solve(
        self,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        *,
        x_free: FloatArray | None = None,
    ) -> QpResult:
        """Solve with the given vectors (bounds beyond ``±1e30`` mean "none").

        Args:
            q, lower, upper: The vectors of this solve.
            x_free: The unconstrained minimiser when the caller has it (saves a
                product); computed otherwise.
        """
        x0 = self._neg_p_inv @ q if x_free is None else x_free
        ax = self.A @ x0
        viol_lo, viol_hi = ax < lower, ax > upper
        if not (viol_lo.any() or viol_hi.any()):
            return QpResult(x0, True, "interior", 0, False, True, 0)
        return self.solve_constrained(q, lower, upper, viol_lo, viol_hi)

    def solve_constrained(
        self,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        guess_lower: NDArray[np.bool_] | None = None,
        guess_upper: NDArray[np.bool_] | None = None,
    ) -> QpResult:
        """Steps 2-3 of the module docstring (the caller knows step 1 does not apply).

        ``guess_lower``/``guess_upper``: rows the unconstrained minimiser violates (the
        starting guess of the active-set steps; none when not given).
        """
        b = -q
        tries = 0
        if self.use_active_set:
            if self._last is not None:
                cand = self.kkt.certify_set(self._last.active_set, b, lower, upper)
                tries = 1
                if cand.certified:
                    return self._accept(cand, "certified", 0, False, tries)
                if cand.active_set.kkt is not None:  # active-set steps from the last set
                    found, k = self.kkt.refine(
                        b, lower, upper, *self.kkt.next_guess(cand, lower, upper),
                        self.max_active_set_tries,
                    )
                    tries += k
                    if found is not None:
                        return self._accept(found, "certified", 0, False, tries)
            elif guess_lower is not None and guess_upper is not None:
                found, k = self.kkt.refine(
                    b, lower, upper, guess_lower, guess_upper, self.max_active_set_tries
                )
                tries += k
                if found is not None:
                    return self._accept(found, "certified", 0, False, tries)
            if self.slack and self._last is not None:
                # soft output rows: ADMM needs thousands of iterations where the nearly
                # parallel rows of a horizon meet, the exact primal method a few steps
                found, k = self._primal_active_set(q, lower, upper, self._last.x)
                tries += k
                if found is not None:
                    return self._accept(found, "certified", 0, False, tries)
        return self._solve_osqp(q, lower, upper, tries)

    def _accept(
        self, cand: Candidate, status: str, iterations: int, called: bool, tries: int
    ) -> QpResult:
        self.kkt.prepare(cand.active_set)
        self._last = cand
        self._warm = None  # taken from the candidate when OSQP next runs
        return QpResult(cand.x, True, status, iterations, called, True, tries, cand)

    def _warm_start(self) -> tuple[FloatArray, FloatArray] | None:
        if self._warm is None and self._last is not None:
            self._warm = (self._last.x, self._last.mu / self._sigma)
        return self._warm

    def _solve_osqp(
        self, q: FloatArray, lower: FloatArray, upper: FloatArray, tries: int
    ) -> QpResult:
        """OSQP, warm-started, then made exact (see the module docstring, step 3).

        The active set OSQP identifies is certified (with a few active-set steps) when it
        can be. OSQP's ADMM converges slowly where many nearly parallel rows meet — the
        output bounds over a horizon — so when that fails, a primal active-set method
        (Nocedal & Wright, Algorithm 16.3: finite for strictly convex QPs) continues from
        the feasible point nearest OSQP's iterate, and its end point is certified.
        """
        status_val, iterations, x, y = self._osqp(q, lower, upper, self._warm_start())
        if status_val in _REFINABLE and np.isfinite(x).all():
            at_lower, at_upper = self.kkt.guess(x, y, lower, upper)
            cand, k = self.kkt.refine(
                -q, lower, upper, at_lower, at_upper, self.max_active_set_tries
            )
            tries += k
            if cand is None:
                cand, k = self._primal_active_set(q, lower, upper, x)
                tries += k
            if cand is not None:
                return self._accept(cand, "solved", iterations, True, tries)
        ok = status_val == _SOLVED
        status = OSQP_STATUS.get(status_val, f"osqp_{status_val}")
        if ok:
            self._last, self._warm = None, (x, y)
        return QpResult(x, ok, status, iterations, True, False, tries)

    def feasible_point(
        self, lower: FloatArray, upper: FloatArray, near: FloatArray | None = None
    ) -> FloatArray | None:
        """A point meeting every row: ``near`` (default zero) within the variables' own
        bounds, each slack then just large enough.

        ``None`` when that point violates a row without slack (zero moves do so only when
        the last input is outside its range, or without slacks).
        """
        x = np.zeros(self.n) if near is None else np.array(near, dtype=float)
        if near is not None:
            x[self._bound_var] = np.clip(
                x[self._bound_var], lower[self._bound_row], upper[self._bound_row]
            )
        for k in self.slack:
            col = self.A[:, k]
            rows = np.flatnonzero(col)
            c = col[rows]
            others = self.A[rows] @ x - c * x[k]
            # l ≤ others + c s ≤ u: the smallest s ≥ 0 meeting every row of this slack
            need = np.where(c > 0.0, lower[rows] - others, upper[rows] - others) / c
            x[k] = max(0.0, float(np.max(need, initial=0.0)))
        ax = self.A @ x
        tol = 1e-12 * (1.0 + np.abs(ax))
        if np.any(ax < lower - tol) or np.any(ax > upper + tol):
            return None
        return x

    def _primal_active_set(
        self, q: FloatArray, lower: FloatArray, upper: FloatArray, x_hint: FloatArray
    ) -> tuple[Candidate | None, int]:
        """Primal active-set method from a feasible point near ``x_hint`` (the hint within
        the variables' bounds with its slacks adjusted, else the nearest point on the
        segment from :meth:`feasible_point`); ``(certified candidate or None, solves)``."""
        x = self.feasible_point(lower, upper, x_hint)
        if x is None:  # from the trivially feasible point towards the hint
            x_feas = self.feasible_point(lower, upper)
            if x_feas is None:
                return None, 0
            d = x_hint - x_feas
            x = x_feas + self._step_to_boundary(x_feas, d, lower, upper)[0] * d
        A = self.A
        ax = A @ x
        near = 1e-9 * (1.0 + np.abs(ax))
        at_lower = ax - lower <= near
        at_upper = (upper - ax <= near) & ~at_lower
        # a working set of at most n rows (the first ones; more cannot be independent)
        extra = np.flatnonzero(at_lower | at_upper)[self.n :]
        at_lower[extra] = at_upper[extra] = False
        b = -q
        for k in range(1, 4 * (self.n + self.m) + 1):
            entry = self.kkt.entry(at_lower, at_upper)
            cand = self.kkt.certify_set(entry, b, lower, upper)
            if cand.certified:
                return cand, k
            if entry.kkt is None:
                return None, k
            p = cand.x - x
            t, block, block_upper = self._step_to_boundary(x, p, lower, upper, at_lower | at_upper)
            if t < 1.0:  # blocked: move to the boundary, the blocking row joins
                x = x + t * p
                at_lower, at_upper = at_lower.copy(), at_upper.copy()
                at_upper[block], at_lower[block] = block_upper, not block_upper
                continue
            # at the working set's minimiser (feasible, not certified): the row whose
            # multiplier has the most wrong sign leaves
            x = cand.x
            mu = cand.mu
            wrong = np.where(at_upper, -mu, 0.0) + np.where(at_lower, mu, 0.0)
            r = int(np.argmax(wrong))
            if wrong[r] <= 0.0:
                return None, k
            at_lower, at_upper = at_lower.copy(), at_upper.copy()
            at_lower[r] = at_upper[r] = False
        return None, 4 * (self.n + self.m)

    def _step_to_boundary(
        self,
        x: FloatArray,
        p: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        working: NDArray[np.bool_] | None = None,
    ) -> tuple[float, int, bool]:
        """Largest ``t ≤ 1`` with ``x + t p`` feasible (rows outside ``working``), and
        the blocking row and side (``-1`` when not blocked)."""
        ax, ap = self.A @ x, self.A @ p
        tiny = 1e-15 * (1.0 + np.abs(ax))
        free = np.ones(self.m, dtype=bool) if working is None else ~working
        with np.errstate(divide="ignore", invalid="ignore"):
            t_lo = np.where(free & (ap < -tiny), (lower - ax) / ap, np.inf)
            t_hi = np.where(free & (ap > tiny), (upper - ax) / ap, np.inf)
        t_lo = np.maximum(t_lo, 0.0)
        t_hi = np.maximum(t_hi, 0.0)
        i_lo, i_hi = int(np.argmin(t_lo)), int(np.argmin(t_hi))
        if min(t_lo[i_lo], t_hi[i_hi]) >= 1.0:
            return 1.0, -1, False
        if t_hi[i_hi] < t_lo[i_lo]:
            return float(t_hi[i_hi]), i_hi, True
        return float(t_lo[i_lo]), i_lo, False

    def _osqp(
        self,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        warm: tuple[FloatArray, FloatArray] | None,
    ) -> tuple[int, int, FloatArray, FloatArray]:
        """One OSQP solve: ``(status value, iterations, x, y)``."""
        if self._ext is not None:
            ext = self._ext
            if ext.update_data_vec(q=q / self._sigma, l=lower, u=upper):
                # refused: solving now would answer the previous sample's problem
                return _REFUSED, 0, np.full(self.n, np.nan), np.full(self.m, np.nan)
            if warm is not None:
                ext.warm_start(warm[0], warm[1])
            ext.solve()
            info = ext.info
            return (
                int(info.status_val),
                int(info.iter),
                np.array(ext.solution.x),
                np.array(ext.solution.y),
            )
        # pragma: no cover - only without the extension attribute
        self._solver.update(q=q / self._sigma, l=lower, u=upper)
        if warm is not None:
            self._solver.warm_start(x=warm[0], y=warm[1])
        res = self._solver.solve(raise_error=False)
        x = np.array(res.x, dtype=float)
        return int(res.info.status_val), int(res.info.iter), x, np.array(res.y, dtype=float)
