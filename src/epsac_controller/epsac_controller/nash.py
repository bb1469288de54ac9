"""Constrained selfish EPSAC: the Nash equilibrium of the players' constrained QPs.

Player ``j = pairing[i]`` chooses its moves ``U_j`` (and the slack of output ``i``'s
soft bounds, when it has any) to minimise output ``i``'s cost (8) given the others'
moves, within its own constraints: its input range, optional slew limits on its input,
optional soft bounds on output ``i`` (docs/paper-errata.md §7). An equilibrium is a plan in which
every player's variables are its best response to the others'.

Each player's QP is strictly convex, so its best response is characterised by its KKT
conditions; stacking them for all players gives the equilibrium conditions

    M x + B_ownᵀ μ = b,   l ≤ B x ≤ u,   sign and complementarity conditions on μ,

with ``B`` every player's constraint rows in the coordinates of the whole plan ``x`` and
``B_own`` the same rows restricted to their owner's variables; the controller builds
``M`` and ``b`` (:mod:`~epsac_controller.controller`). For a guessed active set this is
one linear system, and its solution is an exact equilibrium if and only if it carries
the certificate of :class:`~epsac_controller.active_set.KktActiveSet`.

The method (:meth:`NashGame.solve`):

1. the unconstrained Nash point, when it meets every constraint (``"interior"``);
2. the active set of the last certified solve, then a primal-dual active-set refinement
   from the rows the unconstrained point violates, at most ``2m + 2`` linear solves for
   ``m`` rows, never revisiting a set (``"certified"``). Exact when it succeeds, which
   at the paper's tuning is nearly always, with no QP solved;
3. otherwise Gauss-Seidel best-response iteration: each sweep solves every player's QP
   in turn (one :class:`~epsac_controller.qp.FixedQp` per player, set up once) until no
   variable changes by more than ``tol`` over a sweep; then certify on the active set
   of the last sweep (``"certified"``, else ``"converged"``).

The reported residual is, for a certified point, the players' KKT residual in units of
the variables (``max_j ‖P_j⁻¹ ∇_j‖∞``, V for moves, together with any bound violation),
i.e. rounding; for an uncertified converged point, the largest change over the last
sweep. If the sweeps do not converge within ``max_sweeps`` or a player's QP fails, the
result says ``converged=False`` and the caller applies its documented fallback and
counts it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epsac_controller.active_set import Candidate, KktActiveSet
from epsac_controller.qp import FixedQp

__all__ = ["NashGame", "NashResult"]

FloatArray = NDArray[np.float64]


@dataclass(slots=True)
class NashResult:
    """Outcome of :meth:`NashGame.solve`.

    Attributes:
        x: The plan (moves stacked in input order, then slacks).
        converged: Whether ``x`` is an equilibrium (certified, or to the tolerance).
        certified: Whether the KKT certificate holds (exact up to rounding).
        sweeps: Best-response sweeps done (0 when the active-set method certified).
        active_set_iterations: Active-set guesses tried (linear solves).
        change: Largest change of a variable over the last sweep (0 without sweeps).
        iterations: OSQP iterations summed over every player's solves.
        qp_solves: Number of OSQP solves.
        status: ``"interior"``, ``"certified"``, ``"converged"``, ``"max_sweeps"`` or
            ``"player_<j>_<osqp status>"``.
        candidate: The certified solution (``None`` otherwise).
    """

    x: FloatArray
    converged: bool
    certified: bool
    sweeps: int
    active_set_iterations: int
    change: float
    iterations: int
    qp_solves: int
    status: str
    candidate: Candidate | None = None

    @property
    def residual(self) -> float:
        """See the module docstring (computed when read)."""
        return self.change if self.candidate is None else self.candidate.residual


class NashGame:
    """The selfish game of one configuration, set up once.

    Args:
        M: Stacked stationarity matrix: row ``r`` is the gradient condition of the
            variable ``r`` for the player who owns it (``n × n``).
        B: Constraint rows in plan coordinates (``m × n``); the first ``n`` rows are the
            variables' own bounds (``B[:n] = I``).
        var_owner: Player owning each variable (``n`` entries).
        row_owner: Player owning each row (``m`` entries).
        eps, max_qp_iter: OSQP settings.
        slack: Indices of the slack variables (soft output bounds).
    """

    def __init__(
        self,
        M: FloatArray,
        B: FloatArray,
        var_owner: Sequence[int],
        row_owner: Sequence[int],
        eps: float,
        max_qp_iter: int,
        slack: Sequence[int] = (),
    ) -> None:
        self.M = np.asarray(M, dtype=float)
        self.B = np.asarray(B, dtype=float)
        n, m = self.M.shape[0], self.B.shape[0]
        if not np.array_equal(self.B[:n], np.eye(n)):
            raise ValueError("B: its first rows must be the variables' bounds (identity)")
        var_of = np.asarray(var_owner)
        row_of = np.asarray(row_owner)
        self.B_own = np.where(row_of[:, None] == var_of[None, :], self.B, 0.0)
        self.players = sorted(set(var_of.tolist()))
        self.own: dict[int, NDArray[np.intp]] = {}
        self.rows: dict[int, NDArray[np.intp]] = {}
        self.qps: dict[int, FixedQp] = {}
        metric = np.zeros((n, n))
        for j in self.players:
            own = np.flatnonzero(var_of == j)
            rows = np.flatnonzero(row_of == j)
            P_j = self.M[np.ix_(own, own)]
            metric[np.ix_(own, own)] = np.linalg.inv(P_j)
            self.own[j], self.rows[j] = own, rows
            own_slack = [k for k, v in enumerate(own.tolist()) if v in set(slack)]
            self.qps[j] = FixedQp(
                P_j, self.B_own[np.ix_(rows, own)], eps, max_qp_iter, own_slack
            )
        self.kkt = KktActiveSet(self.M, self.B, self.B_own, metric)
        self.n, self.m = n, m
        #: Active-set refinements before falling back to best-response sweeps.
        self.max_active_set_iterations = 2 * m + 2
        self._last: Candidate | None = None

    def precompute(self, can_lower: NDArray[np.bool_], can_upper: NDArray[np.bool_]) -> int:
        """Prepare every active set of the game and of each player's QP up front when
        there are few (:meth:`~epsac_controller.active_set.KktActiveSet.precompute`)."""
        count = self.kkt.precompute(can_lower, can_upper)
        for j, qp in self.qps.items():
            count += qp.precompute(can_lower[self.rows[j]], can_upper[self.rows[j]])
        return count

    def forget(self) -> None:
        """Drop the remembered active sets (after a reset: runs are reproducible)."""
        self._last = None
        for qp in self.qps.values():
            qp.forget()

    def _certified(
        self, cand: Candidate, sweeps: int, tries: int, its: int, solves: int
    ) -> NashResult:
        self.kkt.prepare(cand.active_set)
        self._last = cand
        return NashResult(cand.x, True, True, sweeps, tries, 0.0, its, solves, "certified", cand)

    def solve(
        self,
        b: FloatArray,
        x_free: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        tol: float,
        max_sweeps: int,
        guess_lower: NDArray[np.bool_] | None = None,
    ) -> NashResult:
        """The equilibrium for the right-hand side ``b`` of this sample.

        Args:
            b: Right-hand side of the stationarity conditions.
            x_free: The unconstrained Nash point.
            lower, upper: Bounds of the rows of :attr:`B`.
            tol: Convergence tolerance of the sweeps (largest change of a variable).
            max_sweeps: Sweeps before giving up (``converged=False``).
            guess_lower: Rows to include in the first active-set guess at their lower
                bound besides the violated ones (e.g. slacks at zero).
        """
        Bx = self.B @ x_free
        at_lower = Bx < lower
        at_upper = Bx > upper
        if not (at_lower.any() or at_upper.any()):
            return NashResult(x_free, True, True, 0, 0, 0.0, 0, 0, "interior")
        tries = 0
        if self._last is not None:
            cand = self.kkt.certify_set(self._last.active_set, b, lower, upper)
            tries = 1
            if cand.certified:
                return self._certified(cand, 0, tries, 0, 0)
        if guess_lower is not None:
            at_lower = at_lower | (guess_lower & ~at_upper)
        found, k = self.kkt.refine(
            b, lower, upper, at_lower, at_upper, self.max_active_set_iterations
        )
        tries += k
        if found is not None:
            return self._certified(found, 0, tries, 0, 0)

        # best-response sweeps, from the unconstrained point within the variables' bounds
        n = self.n
        x = np.clip(x_free, lower[:n], upper[:n])
        iterations = solves = 0
        change = np.inf
        for sweep in range(1, max_sweeps + 1):
            change = 0.0
            for j in self.players:
                own, rows = self.own[j], self.rows[j]
                x_own = x[own]
                qp = self.qps[j]
                # player j's linear term and bounds with the others' variables fixed
                q = self.M[own] @ x - qp.P @ x_own - b[own]
                shift = self.B[rows] @ x - self.B_own[rows] @ x
                res = qp.solve(q, lower[rows] - shift, upper[rows] - shift)
                iterations += res.iterations
                solves += int(res.called_solver)
                if not res.ok:
                    return NashResult(x, False, False, sweep, tries, float(change), iterations,
                                      solves, f"player_{j}_{res.status}")
                change = max(change, float(np.max(np.abs(res.x - x_own))))
                x[own] = res.x
            if change <= tol:
                g_lo, g_hi = self.kkt.guess(x, None, lower, upper)
                found, k = self.kkt.refine(b, lower, upper, g_lo, g_hi, 4)
                tries += k
                if found is not None:
                    return self._certified(found, sweep, tries, iterations, solves)
                return NashResult(x, True, False, sweep, tries, change, iterations, solves,
                                  "converged")
        return NashResult(x, False, False, max_sweeps, tries, float(change), iterations, solves,
                          "max_sweeps")
