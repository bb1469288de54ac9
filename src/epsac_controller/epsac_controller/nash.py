"""Constrained selfish EPSAC: the Nash equilibrium of the players' constrained QPs.

Player ``j = pairing[i]`` chooses its moves ``U_j`` to minimise output ``i``'s cost (8)
given the others' moves, within its own constraints: its input range, optional slew
limits on its input, optional bounds on output ``i`` (paper-notes §7). An equilibrium
``U*`` is a plan in which every player's moves are its best response to the others'.

Each player's QP is strictly convex, so its best response is characterised by its KKT
conditions; stacking them for all players gives the equilibrium conditions

    M U + B_ownᵀ μ = E (R − Ȳ),   B_A U = b_A,   μ_r = 0 off the active set A,

with ``M``, ``E`` of :func:`~epsac_controller.prediction.selfish_system`, ``B`` the
players' constraint rows (in the coordinates of the whole plan ``U``) and ``B_own`` the
same rows restricted to their owner's moves. For a guessed active set this is one linear
system; its solution is an exact equilibrium if and only if it is feasible and every
multiplier has the sign of its bound — a certificate checked in :meth:`NashGame.solve`.

The method:

1. guess the active set from the unconstrained Nash point (the rows it violates),
   solve and certify; while the certificate fails, refine the guess as a primal-dual
   active-set method does (rows whose multiplier has the wrong sign leave, rows the
   candidate violates join), at most ``2m + 2`` times for ``m`` rows and never
   revisiting a set. Exact when it succeeds, which at the paper's tuning is nearly
   always, with no QP solved;
2. otherwise Gauss-Seidel best-response iteration: each sweep solves every player's QP
   in turn with OSQP (one :class:`~epsac_controller.qp.FixedQp` per player, set up once,
   warm-started) until no move changes by more than ``tol`` over a sweep; then certify
   with the active set of the last sweep.

The reported residual is, for a certified point, the players' KKT residual expressed in
volts (``max_j ‖P_j⁻¹ ∇_j‖∞`` together with any bound violation), i.e. rounding; for an
uncertified converged point, the largest move change over the last sweep. If the sweeps
do not converge within ``max_sweeps`` or a player's QP fails, the result says
``converged=False`` and the caller applies its documented fallback and counts it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epsac_controller.qp import FixedQp

__all__ = ["NashGame", "NashResult"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NashResult:
    """Outcome of :meth:`NashGame.solve`.

    Attributes:
        U: The moves, stacked in input order.
        converged: Whether ``U`` is an equilibrium (certified, or to the tolerance).
        certified: Whether the KKT certificate holds (exact up to rounding).
        sweeps: Best-response sweeps done (0 when the active-set method certified).
        active_set_iterations: Active-set guesses tried (linear solves).
        residual: See the module docstring, V.
        iterations: OSQP iterations summed over every player's solves.
        qp_solves: Number of OSQP solves.
        active: Active constraint rows at the result.
        status: ``"interior"``, ``"certified"``, ``"converged"``, ``"max_sweeps"`` or
            ``"player_<j>_<osqp status>"``.
    """

    U: FloatArray
    converged: bool
    certified: bool
    sweeps: int
    active_set_iterations: int
    residual: float
    iterations: int
    qp_solves: int
    active: int
    status: str


class NashGame:
    """The selfish game of one configuration, set up once.

    Args:
        G: Compound prediction matrix (rows: outputs' horizons; columns: inputs' moves).
        M, E: The stacked unconstrained conditions ``M U = E (R − Ȳ)``.
        rows: Row slice of each output in ``G``.
        cols: Column slice of each input in ``U``.
        pairing: ``pairing[i]``: the input (player) serving output ``i``.
        penalty: Move-suppression matrix ``Λ`` (block-diagonal by input).
        slew_inputs: Whether each input has a slew limit (rows for the increments
            after the first; the first is a bound on the first move, in the box rows).
        bounded_outputs: Whether each output has bounds.
        eps, max_qp_iter: OSQP settings.
    """

    def __init__(
        self,
        G: FloatArray,
        M: FloatArray,
        E: FloatArray,
        rows: Sequence[slice],
        cols: Sequence[slice],
        pairing: Sequence[int],
        penalty: FloatArray,
        slew_inputs: Sequence[bool],
        bounded_outputs: Sequence[bool],
        eps: float,
        max_qp_iter: int,
    ) -> None:
        self.G, self.M, self.E = G, M, E
        self.rows, self.cols = list(rows), list(cols)
        self.output_of = {j: i for i, j in enumerate(pairing)}
        self.players = sorted(self.output_of)
        n_U = G.shape[1]
        # every player's constraint rows in plan coordinates, in a fixed order:
        # per player: box rows, slew rows (if any), output rows (if bounded)
        full, own, owner, kind = [], [], [], []
        self.player_rows: dict[int, slice] = {}
        self.own_hess_inv: dict[int, FloatArray] = {}
        self.qps: dict[int, FixedQp] = {}
        start = 0
        for j in self.players:
            i = self.output_of[j]
            c = self.cols[j]
            nu = c.stop - c.start
            blocks = []
            sel = np.zeros((nu, n_U))
            sel[:, c] = np.eye(nu)
            blocks.append(("box", sel))
            if slew_inputs[j] and nu > 1:  # the first increment is in the box bounds
                diff = np.eye(nu) - np.eye(nu, k=-1)
                blocks.append(("slew", (diff @ sel)[1:]))
            if bounded_outputs[i]:
                blocks.append(("output", G[self.rows[i], :]))
            for name, blk in blocks:
                full.append(blk)
                o = np.zeros_like(blk)
                o[:, c] = blk[:, c]
                own.append(o)
                owner.extend([j] * blk.shape[0])
                kind.extend([name] * blk.shape[0])
            m_j = sum(blk.shape[0] for _, blk in blocks)
            self.player_rows[j] = slice(start, start + m_j)
            start += m_j
            G_ij = G[self.rows[i], c]
            P = G_ij.T @ G_ij + penalty[c, c]
            self.own_hess_inv[j] = np.linalg.inv(P)
            A_own = np.vstack([blk[:, c] for _, blk in blocks])
            self.qps[j] = FixedQp(P, A_own, eps, max_qp_iter)
        self.B = np.vstack(full)
        self._last_active: tuple[FloatArray, FloatArray] | None = None
        self._kkt_cache: dict[bytes, tuple[FloatArray, FloatArray | None]] = {}
        #: block-diagonal inverse of the players' own Hessians (residuals in volts)
        self._own_hess_inv = np.zeros((n_U, n_U))
        for j in self.players:
            self._own_hess_inv[self.cols[j], self.cols[j]] = self.own_hess_inv[j]
        #: Active-set refinements before falling back to best-response sweeps.
        self.max_active_set_iterations = 2 * self.B.shape[0] + 2
        self.B_own = np.vstack(own)
        self.owner = np.array(owner)
        self.kind = kind
        self.n_U = n_U

    def forget(self) -> None:
        """Drop the remembered active set (after a reset: runs are reproducible)."""
        self._last_active = None

    # ------------------------------------------------------------------ certificate
    def certify(
        self,
        error: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        at_lower: FloatArray,
        at_upper: FloatArray,
    ) -> tuple[FloatArray, float, bool, FloatArray, FloatArray]:
        """Solve the equilibrium conditions for an active set and check the certificate.

        ``at_lower``/``at_upper`` are boolean masks over the rows of :attr:`B`. Returns
        ``(U, residual, certified, mu, BU)``: ``mu`` the multipliers of every row (zero
        off the active set; ``>= 0`` certifies an upper bound, ``<= 0`` a lower one) and
        ``BU`` the rows' values at ``U``. The inverse KKT matrix of each active set is
        cached (the same set is typically active for many consecutive samples).
        """
        n_U = self.n_U
        active = at_lower | at_upper
        key = active.tobytes()
        entry = self._kkt_cache.get(key)
        if entry is None:
            entry = self._kkt_inverse(np.flatnonzero(active))
            if len(self._kkt_cache) >= 256:
                self._kkt_cache.clear()
            self._kkt_cache[key] = entry
        act, inv = entry
        if inv is None:  # singular for this active set
            zeros = np.zeros(self.B.shape[0])
            return np.zeros(n_U), np.inf, False, zeros, zeros
        rhs_top = self.E @ error
        bound = np.where(at_upper, upper, lower)[act]
        sol = inv @ np.concatenate([rhs_top, bound])
        U = sol[:n_U]
        mu = np.zeros(self.B.shape[0])
        mu[act] = sol[n_U:]
        BU = self.B @ U
        violation = float(np.maximum(lower - BU, BU - upper).max())
        tol = 1e-9 * (1.0 + float(np.abs(BU).max()))
        tol_mu = 1e-9 * (1.0 + float(np.abs(mu).max()))
        certified = (
            violation <= tol
            and not (at_upper & (mu < -tol_mu)).any()
            and not (at_lower & (mu > tol_mu)).any()
        )
        stationarity = self.M @ U + self.B_own.T @ mu - rhs_top
        residual = max(float(np.abs(self._own_hess_inv @ stationarity).max()), violation, 0.0)
        return U, residual, bool(certified), mu, BU

    def _kkt_inverse(self, act: FloatArray) -> tuple[FloatArray, FloatArray | None]:
        n_U, k = self.n_U, act.size
        kkt = np.zeros((n_U + k, n_U + k))
        kkt[:n_U, :n_U] = self.M
        kkt[:n_U, n_U:] = self.B_own[act].T
        kkt[n_U:, :n_U] = self.B[act]
        if np.linalg.cond(kkt) > 1e12:
            return act, None
        return act, np.linalg.inv(kkt)

    def bound_index(self, n_u: int, n_rows: int) -> FloatArray:
        """Index of each row's bound in ``[box (n_U), slew (n_u), output (n_rows)]``.

        The bounds of the rows of :attr:`B` are ``source[index]`` with ``source`` the
        per-move box bounds, the per-input slew bounds and the stacked output-row bounds.
        """
        index = np.zeros(self.B.shape[0], dtype=int)
        for j in self.players:
            r = self.player_rows[j]
            c = self.cols[j]
            nu = c.stop - c.start
            k = r.start
            index[k : k + nu] = np.arange(c.start, c.stop)
            k += nu
            kinds = self.kind[r]
            n_slew = kinds.count("slew")
            index[k : k + n_slew] = self.n_U + j
            k += n_slew
            if "output" in kinds:
                i = self.output_of[j]
                rows = self.rows[i]
                index[k : k + rows.stop - rows.start] = (
                    self.n_U + n_u + np.arange(rows.start, rows.stop)
                )
        return index

    # ------------------------------------------------------------------ the solve
    def solve(
        self,
        error: FloatArray,
        U_free: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        tol: float,
        max_sweeps: int,
    ) -> NashResult:
        """The equilibrium for the free error ``error = R − Ȳ`` (stacked rows).

        ``U_free`` is the unconstrained Nash point; ``lower``/``upper`` the bounds of the
        rows of :attr:`B` (:meth:`bounds`).
        """
        BU = self.B @ U_free
        at_lower = BU < lower
        at_upper = BU > upper
        if not (at_lower.any() or at_upper.any()):
            return NashResult(U_free, True, True, 0, 0, 0.0, 0, 0, 0, "interior")
        # the last certified active set usually still holds: try it first
        if self._last_active is not None:
            last_lower, last_upper = self._last_active
            U, residual, ok, _, _ = self.certify(error, lower, upper, last_lower, last_upper)
            if ok:
                n_act = int(np.count_nonzero(last_lower | last_upper))
                return NashResult(U, True, True, 0, 1, residual, 0, 0, n_act, "certified")
        # primal-dual active-set refinement: rows whose multiplier has the wrong sign
        # leave the active set, rows the candidate violates join it
        seen: set[bytes] = set()
        attempt = 0
        for attempt in range(1, self.max_active_set_iterations + 1):
            key = at_lower.tobytes() + at_upper.tobytes()
            if key in seen:
                break
            seen.add(key)
            U, residual, ok, mu, BU = self.certify(error, lower, upper, at_lower, at_upper)
            if ok:
                self._last_active = (at_lower, at_upper)
                n_act = int(np.count_nonzero(at_lower | at_upper))
                return NashResult(U, True, True, 0, attempt, residual, 0, 0, n_act, "certified")
            if not np.isfinite(residual):
                break
            slack = 1e-9 * (1.0 + np.abs(BU))
            at_lower, at_upper = (
                (at_lower & (mu <= 0.0)) | (BU < lower - slack),
                (at_upper & (mu >= 0.0)) | (BU > upper + slack),
            )
            at_upper &= ~at_lower

        # best-response sweeps with OSQP, from the unconstrained point on the box
        U = np.array(U_free, dtype=float)
        for j in self.players:
            r = self.player_rows[j]
            c = self.cols[j]
            nu = c.stop - c.start
            U[c] = np.clip(U[c], lower[r][:nu], upper[r][:nu])
        iterations = solves = 0
        change = np.inf
        for sweep in range(1, max_sweeps + 1):
            change = 0.0
            for j in self.players:
                i = self.output_of[j]
                c = self.cols[j]
                r = self.player_rows[j]
                G_i = self.G[self.rows[i], :]
                G_ij = self.G[self.rows[i], c]
                others = G_i @ U - G_ij @ U[c]
                # rows of B for player j, with the others' contribution moved to the bounds
                shift = self.B[r] @ U - self.B_own[r] @ U
                q = -G_ij.T @ (error[self.rows[i]] - others)
                res = self.qps[j].solve(q, lower[r] - shift, upper[r] - shift)
                iterations += res.iterations
                solves += int(res.called_solver)
                if not res.ok:
                    return NashResult(
                        U,
                        False,
                        False,
                        sweep,
                        attempt,
                        float(change),
                        iterations,
                        solves,
                        0,
                        f"player_{j}_{res.status}",
                    )
                change = max(change, float(np.max(np.abs(res.x - U[c]))))
                U[c] = res.x
            if change <= tol:
                BU = self.B @ U
                near = 1e-7 * (1.0 + np.abs(BU))
                at_lower = np.abs(BU - lower) <= near
                at_upper = (np.abs(BU - upper) <= near) & ~at_lower
                Uc, res_c, ok, _, _ = self.certify(error, lower, upper, at_lower, at_upper)
                n_act = int(np.count_nonzero(at_lower | at_upper))
                if ok:
                    self._last_active = (at_lower, at_upper)
                    return NashResult(
                        Uc,
                        True,
                        True,
                        sweep,
                        attempt,
                        res_c,
                        iterations,
                        solves,
                        n_act,
                        "certified",
                    )
                return NashResult(
                    U,
                    True,
                    False,
                    sweep,
                    attempt,
                    change,
                    iterations,
                    solves,
                    n_act,
                    "converged",
                )
        return NashResult(
            U,
            False,
            False,
            max_sweeps,
            attempt,
            float(change),
            iterations,
            solves,
            0,
            "max_sweeps",
        )
