"""The constraints of QP (12) and of the selfish game, with soft output bounds.

Decision vector ``x = [U; s]``: the moves ``U`` (inputs' blocks in input order), then
one slack ``s_i ≥ 0`` (rad) per output with bounds. Rows, in this order:

1. the variables' own bounds (``I``): per move the input range around ``u(t−1)``
   (``u_min − u(t−1) ≤ U_j[k] ≤ u_max − u(t−1)``, the first move also within the slew
   limit), per slack ``0 ≤ s_i``;
2. slew rows ``|U_j[k] − U_j[k−1]| ≤ rate_j·Ts`` for the later moves of slew-limited
   inputs (the first increment ``u(t) − u(t−1) = U_j[0]`` is a bound of row 1);
3. soft output bounds, per bounded output ``i`` and prediction step ``k``:
   ``G_i U − s_i ≤ y_max_i − Ȳ_i(k)`` and ``G_i U + s_i ≥ y_min_i − Ȳ_i(k)`` (only the
   finite sides), i.e. ``y_min_i − s_i ≤ y_i(t+k|t) ≤ y_max_i + s_i``.

**Soft output bounds, exact penalty.** Output ``i``'s cost gains ``ρ_i (s_i + s_i²)``
(``ρ_i = EpsacConfig.output_bound_weight[i]``; in the QP form ``½xᵀPx + qᵀx`` of
``J/2`` that is ``P_ss = ρ_i``, ``q_s = ρ_i/2``). The input rows are always feasible
(``u(t−1)`` in range), and the slacks can absorb any output bound, so the QP — and every
player's QP — is always feasible. The linear term makes the penalty exact (Kerrigan &
Maciejowski, 2000): whenever the hard-bounded problem is feasible and ``ρ_i`` exceeds the
sum of the magnitudes of the hard problem's multipliers on output ``i``'s rows (in the
units of the cost (5)), the soft solution has ``s = 0`` and *is* the hard solution.
Conversely, ``s = 0`` at a certified solution proves it is the hard problem's solution
(the slack row's multiplier, ``ρ_i/2`` minus those multipliers, has the right sign). The
quadratic term keeps ``P`` positive definite. A positive slack (hard bounds infeasible,
or ``ρ_i`` too small) is reported as ``output_violation`` in the diagnostics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from epsac_controller.prediction import difference_matrix
from epsac_controller.qp import INFTY

__all__ = ["ConstraintRows"]

FloatArray = NDArray[np.float64]

#: Row kinds (:attr:`ConstraintRows.kind`).
MOVE, SLACK, SLEW, OUTPUT = 0, 1, 2, 3


class ConstraintRows:
    """Rows, variables and per-sample bounds of the constrained problems (see module).

    Args:
        G: Compound prediction matrix (eq 4), rows ``[Y_1; …]``, columns ``[U_1; …]``.
        rows: Row slice of each output in ``G``.
        cols: Column slice of each input in ``U``.
        slew: Slew limit per input, per sample (``inf`` = none).
        y_min, y_max: Output bounds (``±inf`` = none).
        weight: ``ρ_i`` of each output's soft bounds.
    """

    def __init__(
        self,
        G: FloatArray,
        rows: Sequence[slice],
        cols: Sequence[slice],
        slew: Sequence[float] | FloatArray,
        y_min: Sequence[float],
        y_max: Sequence[float],
        weight: Sequence[float],
    ) -> None:
        n_U = G.shape[1]
        n_y, n_u = len(rows), len(cols)
        bounded = [math.isfinite(y_min[i]) or math.isfinite(y_max[i]) for i in range(n_y)]
        self.slack_output = [i for i in range(n_y) if bounded[i]]  # output of each slack
        n_s = len(self.slack_output)
        n_x = n_U + n_s
        self.n_U, self.n_s, self.n_x = n_U, n_s, n_x
        self.weight = np.array([float(weight[i]) for i in self.slack_output])

        blocks = [np.eye(n_x)]
        kind = [MOVE] * n_U + [SLACK] * n_s
        channel = [j for j in range(n_u) for _ in range(cols[j].stop - cols[j].start)]
        channel += self.slack_output
        slew_lo, slew_hi = [], []
        for j in range(n_u):
            nu = cols[j].stop - cols[j].start
            if math.isfinite(slew[j]) and nu > 1:
                d = np.zeros((nu - 1, n_x))
                d[:, cols[j]] = difference_matrix(nu)[1:]
                blocks.append(d)
                kind += [SLEW] * (nu - 1)
                channel += [j] * (nu - 1)
                slew_lo += [-min(slew[j], INFTY)] * (nu - 1)
                slew_hi += [min(slew[j], INFTY)] * (nu - 1)
        out_row: list[int] = []
        out_upper: list[bool] = []
        for k, i in enumerate(self.slack_output):
            for side, limit in ((1.0, y_max[i]), (-1.0, y_min[i])):
                if not math.isfinite(limit):
                    continue
                blk = np.zeros((rows[i].stop - rows[i].start, n_x))
                blk[:, :n_U] = G[rows[i], :]
                blk[:, n_U + k] = -side  # upper side: G U − s ≤ …; lower: G U + s ≥ …
                blocks.append(blk)
                m_i = blk.shape[0]
                kind += [OUTPUT] * m_i
                channel += [i] * m_i
                out_row += range(rows[i].start, rows[i].stop)
                out_upper += [side > 0] * m_i
        self.A = np.vstack(blocks)
        self.m = self.A.shape[0]
        self.kind = np.array(kind)
        #: Input (moves, slew rows) or output (slacks, output rows) of each row.
        self.channel = np.array(channel)
        self.box_only = self.m == n_U
        # constant bounds of the slack and slew rows, and the offsets of the output rows
        self._mid_lo = np.concatenate([np.zeros(n_s), slew_lo])
        self._mid_hi = np.concatenate([np.full(n_s, INFTY), slew_hi])
        self._out_row = np.array(out_row, dtype=int)
        upper_side = np.array(out_upper, dtype=bool)
        y_lo = np.array([y_min[i] for i in range(n_y)])[self._row_output(rows)][self._out_row]
        y_hi = np.array([y_max[i] for i in range(n_y)])[self._row_output(rows)][self._out_row]
        self._out_lo = np.where(upper_side, -INFTY, np.clip(y_lo, -INFTY, INFTY))
        self._out_hi = np.where(upper_side, np.clip(y_hi, -INFTY, INFTY), INFTY)
        #: Which bound of each row can be finite (the other is ±inf for every sample).
        self.can_lower = self.kind != OUTPUT
        self.can_lower[self.kind == OUTPUT] = ~upper_side
        self.can_upper = self.kind != SLACK
        self.can_upper[self.kind == OUTPUT] = upper_side
        #: Rows counted as active constraints (not the slacks' own bounds).
        self.countable = self.kind != SLACK
        #: Rows a first active-set guess holds at their lower bound: the slacks at zero.
        self.slack_rows = self.kind == SLACK

    @staticmethod
    def _row_output(rows: Sequence[slice]) -> NDArray[np.intp]:
        return np.concatenate([np.full(r.stop - r.start, i) for i, r in enumerate(rows)])

    def bounds(
        self, box_lo: FloatArray, box_hi: FloatArray, y_base: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """``(l, u)`` of every row for one sample.

        Args:
            box_lo, box_hi: Bounds of each move (input range around ``u(t−1)``, first
                move's slew limit merged).
            y_base: Base prediction ``Ȳ`` (rows of ``G``).
        """
        if self.box_only:
            return box_lo, box_hi
        yb = y_base[self._out_row]
        lower = np.concatenate([box_lo, self._mid_lo, self._out_lo - yb])
        upper = np.concatenate([box_hi, self._mid_hi, self._out_hi - yb])
        return lower, upper

    def hessian(self, H: FloatArray) -> FloatArray:
        """``P`` of the solidary QP: ``blkdiag(H, diag(ρ))``."""
        P = np.zeros((self.n_x, self.n_x))
        P[: self.n_U, : self.n_U] = H
        P[self.n_U :, self.n_U :] = np.diag(self.weight)
        return P

    def linear_term(self, q_moves: FloatArray) -> FloatArray:
        """``q = [q_U; ρ/2]``."""
        if not self.n_s:
            return q_moves
        return np.concatenate([q_moves, 0.5 * self.weight])

    def game(
        self, M: FloatArray, E: FloatArray, pairing: Sequence[int]
    ) -> tuple[FloatArray, FloatArray, FloatArray, list[int], list[int]]:
        """The game's ``(M_x, E_x, c, var_owner, row_owner)`` over ``x = [U; s]``.

        ``M U = E (R − Ȳ)`` are the unconstrained conditions of
        :func:`~epsac_controller.prediction.selfish_system`; the slack of output ``i``
        belongs to player ``pairing[i]``, whose condition on it is ``ρ_i s_i = −ρ_i/2 +
        …`` (the rows' multipliers), so ``b = E_x (R − Ȳ) + c``.
        """
        n_U, n_x = self.n_U, self.n_x
        M_x = np.zeros((n_x, n_x))
        M_x[:n_U, :n_U] = M
        M_x[n_U:, n_U:] = np.diag(self.weight)
        E_x = np.zeros((n_x, E.shape[1]))
        E_x[:n_U] = E
        c = np.concatenate([np.zeros(n_U), -0.5 * self.weight])
        move_input = self.channel[:n_U].tolist()
        var_owner = move_input + [pairing[i] for i in self.slack_output]
        row_owner = [
            int(ch) if kd in (MOVE, SLEW) else pairing[int(ch)]
            for kd, ch in zip(self.kind.tolist(), self.channel.tolist(), strict=True)
        ]
        return M_x, E_x, c, var_owner, row_owner

    def count_active(self, x: FloatArray, lower: FloatArray, upper: FloatArray) -> int:
        """Constraint rows (not slack bounds) at a finite bound, within ``1e-6``."""
        ax = self.A @ x
        tol = 1e-6 * (1.0 + np.abs(ax))
        hit = (np.abs(ax - lower) <= tol) | (np.abs(ax - upper) <= tol)
        return int(np.count_nonzero(hit & self.countable))
