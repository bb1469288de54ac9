"""Constrained selfish EPSAC: the Nash equilibrium of the players' constrained QPs.

Player ``j = pairing[i]`` chooses its moves ``U_j`` to minimise output ``i``'s cost (8)
given the others' moves, within its own constraints (input range, optional slew limits,
optional bounds on output ``i``). A Nash equilibrium is a move plan in which every
player's moves are its best response to the others' (paper-notes §7). It is found by
Gauss-Seidel best-response iteration: each sweep solves every player's QP in turn
(one :class:`~epsac_controller.qp.FixedQp` per player, set up once, warm-started),
using the latest moves of the others, until no move changes by more than ``tol`` over
a sweep. The iteration starts from the unconstrained Nash point (11) projected on the
input ranges; when that point already satisfies every player's constraints it is the
constrained equilibrium and no QP is solved. For the helicopter's model the iteration
is a strong contraction (the cross gains of eq 15 are small), typically converging in
two or three sweeps.

If the sweeps do not converge within ``max_iter``, or a player's QP is not solved, the
result is flagged ``converged=False`` and the caller applies its documented fallback
(:class:`~epsac_controller.controller.EpsacController` uses the constrained solidary
QP), counting it.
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
        converged: Whether ``U`` is an equilibrium to the tolerance.
        sweeps: Best-response sweeps done (0 when the unconstrained point was feasible).
        residual: Largest change of any move over the last sweep, V (0 for the
            unconstrained point, which is exact).
        iterations: OSQP iterations summed over every player's solves.
        active: Active constraint rows of the players at the last sweep.
        status: ``"interior"``, ``"converged"``, ``"max_sweeps"`` or
            ``"player_<j>_<osqp status>"``.
    """

    U: FloatArray
    converged: bool
    sweeps: int
    residual: float
    iterations: int
    active: int
    status: str


class NashGame:
    """The selfish game of one configuration, set up once.

    Args:
        G: Compound prediction matrix (rows: outputs' horizons; columns: inputs' moves).
        rows: Row slice of each output.
        cols: Column slice of each input.
        pairing: ``pairing[i]``: the input (player) serving output ``i``.
        penalty: Move-suppression matrix ``Λ`` (block-diagonal by input).
        slew_rows: Per input, its slew-constraint matrix ``Δ_j`` or ``None``.
        bounded_outputs: Per output, whether it has finite output bounds.
        eps, max_qp_iter: OSQP settings.
    """

    def __init__(
        self,
        G: FloatArray,
        rows: Sequence[slice],
        cols: Sequence[slice],
        pairing: Sequence[int],
        penalty: FloatArray,
        slew_rows: Sequence[FloatArray | None],
        bounded_outputs: Sequence[bool],
        eps: float,
        max_qp_iter: int,
    ) -> None:
        self.G = G
        self.rows = list(rows)
        self.cols = list(cols)
        self.pairing = list(pairing)
        self.output_of = {j: i for i, j in enumerate(pairing)}
        self.players = sorted(self.output_of)  # input order
        self.slew_rows = list(slew_rows)
        self.bounded = list(bounded_outputs)
        self.qps: dict[int, FixedQp] = {}
        for j in self.players:
            i = self.output_of[j]
            G_ij = G[self.rows[i], self.cols[j]]
            P = G_ij.T @ G_ij + penalty[self.cols[j], self.cols[j]]
            blocks = [np.eye(G_ij.shape[1])]
            if self.slew_rows[j] is not None:
                blocks.append(self.slew_rows[j])
            if self.bounded[i]:
                blocks.append(G_ij)
            self.qps[j] = FixedQp(P, np.vstack(blocks), eps, max_qp_iter)

    def player_bounds(
        self,
        j: int,
        U: FloatArray,
        box: tuple[FloatArray, FloatArray],
        slew: tuple[FloatArray, FloatArray] | None,
        out_bounds: tuple[FloatArray, FloatArray],
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(e_other, lower, upper)`` of player ``j``'s QP given the others' moves.

        ``e_other`` is output ``i``'s predicted error once the others' moves are applied;
        ``box`` the per-move input bounds on ``U_j``, ``slew`` its slew bounds (or
        ``None``), ``out_bounds`` output ``i``'s bounds on ``G_i U`` (``±inf`` when none).
        """
        i = self.output_of[j]
        G_i = self.G[self.rows[i], :]
        G_ij = self.G[self.rows[i], self.cols[j]]
        others = G_i @ U - G_ij @ U[self.cols[j]]
        lowers, uppers = (
            [
                box[0],
            ],
            [
                box[1],
            ],
        )
        if slew is not None:
            lowers.append(slew[0])
            uppers.append(slew[1])
        if self.bounded[i]:
            lowers.append(out_bounds[0] - others)
            uppers.append(out_bounds[1] - others)
        return others, np.concatenate(lowers), np.concatenate(uppers)

    def solve(
        self,
        error: FloatArray,
        U0: FloatArray,
        box: Sequence[tuple[FloatArray, FloatArray]],
        slew: Sequence[tuple[FloatArray, FloatArray] | None],
        out_bounds: Sequence[tuple[FloatArray, FloatArray]],
        tol: float,
        max_sweeps: int,
    ) -> NashResult:
        """The equilibrium for the predicted free error ``error = R − Ȳ`` (stacked rows).

        ``U0`` is the unconstrained Nash point. ``box[j]``/``slew[j]`` are player ``j``'s
        bounds on its moves (absolute bounds minus the base input) and on their
        increments; ``out_bounds[i]`` the bounds of ``G_i U`` (output bounds minus the
        base prediction).
        """
        U = np.array(U0, dtype=float)
        if self._feasible(U, box, slew, out_bounds):
            return NashResult(U, True, 0, 0.0, 0, 0, "interior")
        for j in self.players:
            c = self.cols[j]
            U[c] = np.clip(U[c], box[j][0], box[j][1])
        iterations = 0
        residual = np.inf
        for sweep in range(1, max_sweeps + 1):
            residual = 0.0
            active = 0
            for j in self.players:
                i = self.output_of[j]
                others, lower, upper = self.player_bounds(j, U, box[j], slew[j], out_bounds[i])
                G_ij = self.G[self.rows[i], self.cols[j]]
                q = -G_ij.T @ (error[self.rows[i]] - others)
                res = self.qps[j].solve(q, lower, upper)
                iterations += res.iterations
                if not res.ok:
                    return NashResult(
                        U,
                        False,
                        sweep,
                        float(residual),
                        iterations,
                        active,
                        f"player_{j}_{res.status}",
                    )
                change = float(np.max(np.abs(res.x - U[self.cols[j]])))
                residual = max(residual, change)
                active += res.active
                U[self.cols[j]] = res.x
            if residual <= tol:
                return NashResult(U, True, sweep, residual, iterations, active, "converged")
        return NashResult(U, False, max_sweeps, float(residual), iterations, active, "max_sweeps")

    def _feasible(self, U, box, slew, out_bounds) -> bool:
        for j in self.players:
            i = self.output_of[j]
            _, lower, upper = self.player_bounds(j, U, box[j], slew[j], out_bounds[i])
            ax = self.qps[j].A @ U[self.cols[j]]
            if np.any(ax < lower) or np.any(ax > upper):
                return False
        return True
