"""What one EPSAC step did: :class:`EpsacDiagnostics`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["EpsacDiagnostics"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EpsacDiagnostics:
    """Diagnostics of the last :meth:`~epsac_controller.EpsacController.step`.

    Attributes:
        strategy: ``"solidary"`` or ``"selfish"``.
        constraints: ``"clipping"`` or ``"constrained"``.
        requested: Absolute input the optimiser asked for (the first move), V.
        applied: Absolute input returned and applied (saturated), V.
        predicted: Per output, the predicted outputs ``y(t+k|t)`` over ``k = N1…N2``
            for the optimised move plan (absolute, rad).
        noise: The disturbance estimate ``n(t) = y(t) − y_op − x(t)`` per output (eq 1,
            ``x`` the model output in deviation from the operating point), rad.
        solve_time_s: Time spent computing the moves (gain product, QP or game), s.
        step_time_s: Time of the whole step, s.
        solver_status: ``"unconstrained"`` (clipping), ``"interior"`` (the unconstrained
            optimum met every constraint), ``"certified"`` (solidary: exact on an active
            set, OSQP not called), ``"solved"`` (solidary: OSQP ran), ``"nash_certified"``
            (selfish: exact equilibrium), ``"nash_converged"`` (selfish: best-response
            sweeps converged to ``nash_tol`` without a certificate),
            ``"fallback_solidary"`` or ``"fallback_clipping"`` (see ``fallback``), or
            ``"not_started"`` before the first step.
        iterations: OSQP iterations summed over the step's QP solves (0 when none ran).
        nash_iterations: Best-response sweeps plus active-set guesses of the
            constrained selfish game.
        nash_residual: Selfish: the players' KKT residual of a certified equilibrium (in
            the variables' units, V for moves: rounding), else the largest change over
            the last sweep; 0 otherwise.
        active_constraints: Constraint rows at a bound in the QP solution; with
            clipping, the number of inputs that were saturated.
        qp_solved: Number of OSQP solves in the step.
        fallback: Why this step's fallback was applied (empty when none).
        fallbacks: Fallbacks applied since the last reset (cumulative).
        step: Steps since the last reset.
        output_names, input_names: Channel names for the flat keys of :meth:`as_dict`.
        certified: Whether the moves are proven optimal for the step's problem (the
            unconstrained optimum, or a KKT certificate of the QP / the equilibrium).
        output_violation: Largest violation of a soft output bound by the plan, rad
            (0 when the bounds hold: the plan then solves the hard-bounded problem).
    """

    strategy: str
    constraints: str
    requested: FloatArray
    applied: FloatArray
    predicted: tuple[FloatArray, ...]
    noise: FloatArray
    solve_time_s: float
    step_time_s: float
    solver_status: str
    iterations: int
    nash_iterations: int
    nash_residual: float
    active_constraints: int
    qp_solved: int
    fallback: str
    fallbacks: int
    step: int
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    certified: bool = False
    output_violation: float = 0.0

    controller: str = "epsac"

    def as_dict(self) -> dict[str, float | int | str]:
        """Flat, JSON-friendly view (one key per scalar).

        Keys: ``controller``, ``strategy``, ``constraints``, ``requested_<input>``,
        ``applied_<input>``, ``predicted_<output>`` (at ``t+N2``), ``noise_<output>``,
        ``solve_time_s``, ``step_time_s``, ``solver_status``, ``iterations``,
        ``nash_iterations``, ``nash_residual``, ``active_constraints``, ``qp_solved``,
        ``fallback``, ``fallbacks``, ``step``, ``certified`` (0/1),
        ``output_violation``. For the helicopter the inputs are named
        ``v_mp``/``v_my`` and the outputs ``theta``/``psi``.
        """
        out: dict[str, float | int | str] = {
            "controller": self.controller,
            "strategy": self.strategy,
            "constraints": self.constraints,
        }
        for k, name in enumerate(self.input_names):
            out[f"requested_{name}"] = float(self.requested[k])
        for k, name in enumerate(self.input_names):
            out[f"applied_{name}"] = float(self.applied[k])
        for k, name in enumerate(self.output_names):
            pred = self.predicted[k]
            out[f"predicted_{name}"] = float(pred[-1]) if len(pred) else float("nan")
        for k, name in enumerate(self.output_names):
            out[f"noise_{name}"] = float(self.noise[k])
        out.update(
            {
                "solve_time_s": float(self.solve_time_s),
                "step_time_s": float(self.step_time_s),
                "solver_status": self.solver_status,
                "iterations": int(self.iterations),
                "nash_iterations": int(self.nash_iterations),
                "nash_residual": float(self.nash_residual),
                "active_constraints": int(self.active_constraints),
                "qp_solved": int(self.qp_solved),
                "fallback": self.fallback,
                "fallbacks": int(self.fallbacks),
                "step": int(self.step),
                "certified": int(self.certified),
                "output_violation": float(self.output_violation),
            }
        )
        return out
