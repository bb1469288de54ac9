"""The MIMO EPSAC controller: :class:`EpsacController`.

One :meth:`EpsacController.step` per sample ``t`` (:func:`base_update` states it in
readable form):

1. advance the internal model one sample with the input applied over ``[t−1, t)``
   (the model is driven by the *applied*, saturated inputs, in deviation from ``u_op``);
2. ``n(t) = y(t) − y_op − x(t)`` (eq 1), filtered into the disturbance history;
3. base prediction ``Ȳ = y_op + x_base + n̂`` over every output's ``N1…N2``, with the
   base scenario ``u_base(t+k|t) = u(t−1)`` (eq 3): ``x_base = Φ s(t) + Γ ū``, noise
   ``n̂ = Ψ · history`` (:mod:`~epsac_controller.noise`);
4. optimise the moves ``U`` (eqs 5-12) for the configured strategy and constraint mode;
5. apply ``u(t) = u(t−1) + U_j[0]``, saturated to the input range and the slew limits
   (the range wins where ``u(t−1)`` lies beyond the slew limit's reach of it:
   :func:`slew_window`).

Steps 1-3 are affine in ``z = [s(t−1), history(t−1), u(t−1), y(t), 1]``; the controller
evaluates them as one precomputed matrix product ``W z``, where ``W`` is built once per
configuration by applying :func:`base_update` to the unit vectors (so the readable
function *is* the definition). All matrices and QPs are built once per configuration
(:class:`_Plan`); the work per step does not grow with elapsed time. The mathematics and
the paper's typos handled on purpose: ``docs/controllers.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from epsac_controller.config import MODEL_FIELDS, EpsacConfig
from epsac_controller.constraints import ConstraintRows
from epsac_controller.diagnostics import EpsacDiagnostics
from epsac_controller.model import (
    DiscreteModel,
    discretise_transfer_matrix,
    free_response_matrices,
)
from epsac_controller.nash import NashGame, NashResult
from epsac_controller.noise import (
    history_length,
    initial_history,
    innovate,
    noise_prediction_matrix,
    padded,
)
from epsac_controller.prediction import (
    block_offsets,
    move_penalty,
    prediction_matrix,
    selfish_gain,
    selfish_system,
    solidary_gain,
    solidary_hessian,
)
from epsac_controller.qp import INFTY, FixedQp, QpResult
from heli_contract.controller import Measurement
from heli_contract.validation import FieldError, as_array, as_vector

__all__ = ["EpsacController", "base_update", "controller_from_fields", "slew_window"]

FloatArray = NDArray[np.float64]


def slew_window(
    lo: FloatArray, hi: FloatArray, slew_lo: FloatArray, slew_hi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The range ``[lo, hi]`` within the slew window ``[slew_lo, slew_hi]``, per input.

    Where the two do not meet (the last input lies outside the range by more than one
    sample's slew, e.g. after ``reconfigure`` narrowed the range or an external
    ``u_prev``), the range wins: the window shrinks to the range's end nearest to the
    slew window, so the input returned is always within its range.
    """
    return np.minimum(np.maximum(lo, slew_lo), hi), np.maximum(np.minimum(hi, slew_hi), lo)


def base_update(
    plan: _Plan,
    state: FloatArray,
    history: FloatArray,
    u_last: FloatArray,
    y: FloatArray,
    first: bool,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Steps 1-3 of the module docstring: ``(s(t), history(t), Ȳ)``.

    Args:
        plan: The configuration's matrices.
        state: Model state ``s(t−1)`` (``s(0)`` on the first step).
        history: Disturbance history at ``t−1``, shape ``(n_y, 2L)`` (ignored on the
            first step).
        u_last: Absolute input applied over ``[t−1, t)`` (the base scenario), V.
        y: Measured outputs ``y(t)``.
        first: First step after a reset: the model is not advanced and the disturbance
            is taken as constant so far (:func:`~epsac_controller.noise.initial_history`).
    """
    du = u_last - plan.u_op
    s = state if first else plan.model.A @ state + plan.model.B @ du
    n_now = y - plan.y_op - plan.model.C @ s
    if first:
        hist = initial_history(n_now, plan.c_pad, plan.d_pad)
    else:
        hist = innovate(history, n_now, plan.c_pad, plan.d_pad)
    y_base = plan.y_op_rows + plan.phi @ s + plan.gam @ du + plan.psi @ hist.ravel()
    return s, hist, y_base


class _Plan:
    """Everything derived from one configuration: matrices, gains, QPs.

    Built completely before it replaces the previous plan, so a configuration that
    cannot be built (``FieldError``) leaves the controller as it was.
    """

    def __init__(self, cfg: EpsacConfig) -> None:
        self.cfg = cfg
        n_y, n_u = cfg.n_y, cfg.n_u
        self.model: DiscreteModel = discretise_transfer_matrix(cfg.model_num, cfg.model_den, cfg.Ts)
        phi, gam = free_response_matrices(self.model, max(cfg.N2))
        self.rows = block_offsets([b - a + 1 for a, b in zip(cfg.N1, cfg.N2, strict=True)])
        self.cols = block_offsets(list(cfg.Nu))
        self.row_out = np.concatenate(
            [np.full(b - a + 1, i) for i, (a, b) in enumerate(zip(cfg.N1, cfg.N2, strict=True))]
        )
        self.row_k = np.concatenate(
            [np.arange(a, b + 1) for a, b in zip(cfg.N1, cfg.N2, strict=True)]
        )
        self.phi = phi[self.row_k, self.row_out, :]  # (n_Y, n_states)
        self.gam = gam[self.row_k, self.row_out, :]  # (n_Y, n_u)
        self.y_op = np.asarray(cfg.y_op, dtype=float)
        self.u_op = np.asarray(cfg.u_op, dtype=float)
        self.y_op_rows = self.y_op[self.row_out]
        self.G = prediction_matrix(gam, cfg.N1, cfg.N2, cfg.Nu)
        self.neg_GT = np.ascontiguousarray(-self.G.T)  # q of QP (12) is −Gᵀ(R − Ȳ)
        self.n_Y, self.n_U = self.G.shape
        self.first = np.array([c.start for c in self.cols])  # index of U_j[0]
        self.col_in = np.concatenate([np.full(nu, j) for j, nu in enumerate(cfg.Nu)])

        # disturbance filters
        self.L = history_length(cfg.noise_c, cfg.noise_d)
        self.c_pad = padded(cfg.noise_c, self.L)
        self.d_pad = padded(cfg.noise_d, self.L)
        self.psi = np.zeros((self.n_Y, n_y * 2 * self.L))
        for i in range(n_y):
            self.psi[self.rows[i], i * 2 * self.L : (i + 1) * 2 * self.L] = noise_prediction_matrix(
                cfg.noise_c[i], cfg.noise_d[i], range(cfg.N1[i], cfg.N2[i] + 1), self.L
            )

        # the affine steps 1-3: out = W z, z = [s, history, u_last, y, 1]
        ns, nh = self.model.n_states, n_y * 2 * self.L
        self.n_z = ns + nh + n_u + n_y + 1
        self.sl_state = slice(0, ns)
        self.sl_carry = slice(0, ns + nh)  # state and history: carried to the next step
        self.sl_u = slice(ns + nh, ns + nh + n_u)
        self.sl_y = slice(ns + nh + n_u, ns + nh + n_u + n_y)
        self.sl_base = slice(ns + nh, ns + nh + self.n_Y)  # of the output of W
        self.W = self._affine(first=False)
        self.W0 = self._affine(first=True)

        # the unconstrained optimum (11)
        self.penalty = move_penalty(cfg.Nu, cfg.move_weight)
        self.K_solidary = solidary_gain(self.G, self.penalty)
        if cfg.strategy == "selfish":
            self.K = selfish_gain(self.G, cfg.N1, cfg.N2, cfg.Nu, cfg.pairing, self.penalty)
        else:
            self.K = self.K_solidary
        self.K_first = self.K[self.first]

        # limits
        self.u_min = np.asarray(cfg.u_min, dtype=float)
        self.u_max = np.asarray(cfg.u_max, dtype=float)
        self.slew = np.asarray(cfg.slew_rate, dtype=float) * cfg.Ts  # V per sample
        self.has_slew = bool(np.any(np.isfinite(self.slew)))
        self.slew_q = np.minimum(self.slew, INFTY)
        self.ones_per_move = all(nu == 1 for nu in cfg.Nu)

        self.qp: FixedQp | None = None
        self.game: NashGame | None = None
        self.cons: ConstraintRows | None = None
        if cfg.constraints == "constrained":
            self._build_constrained(cfg)

    def _affine(self, first: bool) -> FloatArray:
        """Matrix of :func:`base_update` on ``z`` (columns from the unit vectors)."""
        cfg = self.cfg
        ns, L = self.model.n_states, self.L

        def f(z: FloatArray) -> FloatArray:
            s = z[self.sl_state]
            hist = z[ns : ns + cfg.n_y * 2 * L].reshape(cfg.n_y, 2 * L)
            s_new, h_new, yb = base_update(self, s, hist, z[self.sl_u], z[self.sl_y], first)
            return np.concatenate([s_new, h_new.ravel(), yb])

        # f is affine in z without its last (constant-one) entry: probe around zero
        # with u_last = u_op and y = y_op, where every constant term cancels, then put
        # the constant part in the last column.
        origin = np.zeros(self.n_z)
        origin[self.sl_u] = self.u_op
        origin[self.sl_y] = self.y_op
        f0 = f(origin)
        W = np.zeros((f0.size, self.n_z))
        for k in range(self.n_z - 1):
            z = origin.copy()
            z[k] += 1.0
            W[:, k] = f(z) - f0
        W[:, -1] = f0 - W[:, :-1] @ origin[:-1]
        return W

    def _build_constrained(self, cfg: EpsacConfig) -> None:
        """QP (12) and, for the selfish strategy, the game (:mod:`.constraints` rows)."""
        self.cons = ConstraintRows(
            self.G, self.rows, self.cols, self.slew, cfg.y_min, cfg.y_max,
            cfg.output_bound_weight,
        )
        H = solidary_hessian(self.G, self.penalty)
        slack = range(self.cons.n_U, self.cons.n_x)
        self.qp = FixedQp(self.cons.hessian(H), self.cons.A, cfg.qp_eps, cfg.qp_max_iter, slack)
        self.qp.precompute(self.cons.can_lower, self.cons.can_upper)
        if cfg.strategy == "selfish":
            M, E = selfish_system(self.G, cfg.N1, cfg.N2, cfg.Nu, cfg.pairing, self.penalty)
            M_x, self.game_E, self.game_c, var_owner, row_owner = self.cons.game(
                M, E, cfg.pairing
            )
            self.game = NashGame(
                M_x, self.cons.A, var_owner, row_owner, cfg.qp_eps, cfg.qp_max_iter, slack
            )
            self.game.precompute(self.cons.can_lower, self.cons.can_upper)


#: Sentinels of ``_Record.active``: counted when the diagnostics are read.
_COUNT_SATURATED = -1  # clipping: inputs whose request was saturated
_COUNT_QP_ROWS = -2  # OSQP solution: constraint rows at a bound


class _Record:
    """What a step computed, turned into :class:`EpsacDiagnostics` only when read."""

    __slots__ = (
        "U",
        "active",
        "applied",
        "bounds",
        "certified",
        "error",
        "fallback",
        "fallbacks",
        "iterations",
        "noise",
        "plan",
        "qp_solves",
        "requested",
        "residual",
        "solve_time",
        "status",
        "step",
        "step_time",
        "sweeps",
        "violation",
        "x_full",
        "y_base",
    )

    U: FloatArray | None  # the moves (computed from ``error`` when read, for clipping)
    active: int  # active rows, or one of the _COUNT_* sentinels
    applied: FloatArray
    bounds: tuple[FloatArray, FloatArray]
    certified: bool
    error: FloatArray
    fallback: str
    fallbacks: int
    iterations: int
    noise: FloatArray
    plan: _Plan
    qp_solves: int
    requested: FloatArray
    residual: float | NashResult
    solve_time: float
    status: str
    step: int
    step_time: float
    sweeps: int
    violation: float
    x_full: FloatArray
    y_base: FloatArray


class EpsacController:
    """MIMO EPSAC predictive controller (paper Section II).

    Args:
        config: The tuning and model; default :class:`EpsacConfig` (the paper's).

    ``step(y, r)`` returns the absolute input voltages to apply over the next sample;
    :attr:`diagnostics` describes the last step; :meth:`reconfigure` changes fields at
    run time without a bump; :meth:`reset` forgets the past. It implements
    :class:`heli_contract.controller.Controller` and measures the outputs ``[θ, ψ]``.

    Example:
        >>> from epsac_controller import EpsacConfig, EpsacController
        >>> ctrl = EpsacController(EpsacConfig(strategy="selfish", constraints="constrained"))
        >>> v = ctrl.step([0.0, 0.0], [0.1, 0.2])      # volts, within [0, 20] x [-10, 10]
        >>> ctrl.diagnostics.as_dict()["controller"]
        'epsac'
    """

    #: What :meth:`step` takes as ``y``: the measured outputs.
    measurement: ClassVar[Measurement] = "outputs"

    _plan: _Plan
    _z: FloatArray  # z = [s, history, u_last, y, 1] of the module docstring
    _first: bool
    _fallbacks: int
    _steps: int
    _record: _Record | None
    _diag: EpsacDiagnostics | None

    def __init__(self, config: EpsacConfig | None = None) -> None:
        cfg = EpsacConfig() if config is None else config
        if not isinstance(cfg, EpsacConfig):
            raise FieldError("config", f"config: expected an EpsacConfig, got {type(cfg).__name__}",
                             cfg)
        self._plan = _Plan(cfg)
        self.reset()

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> EpsacConfig:
        """The configuration in force."""
        return self._plan.cfg

    @property
    def diagnostics(self) -> EpsacDiagnostics:
        """Diagnostics of the last step (``solver_status="not_started"`` before any).

        Built on first access after a step (predicted outputs included), so reading
        them costs nothing on the control path.
        """
        if self._diag is None:
            self._diag = self._build_diagnostics(self._record)
        return self._diag

    @property
    def fallbacks(self) -> int:
        """Fallbacks applied since the last reset."""
        return self._fallbacks

    @property
    def model(self) -> DiscreteModel:
        """The discretised internal model (ZOH at ``Ts``)."""
        return self._plan.model

    @property
    def prediction_matrix(self) -> FloatArray:
        """The compound ``G`` of eq (4): rows ``[Y_1; …; Y_ny]``, columns ``[U_1; …]``."""
        return self._plan.G.copy()

    @property
    def last_applied(self) -> FloatArray:
        """The input applied over the current sample (the base of the next step), V."""
        return self._z[self._plan.sl_u].copy()

    @property
    def last_plan(self) -> tuple[FloatArray, FloatArray]:
        """``(R − Ȳ, U)`` of the last step: the free error and the optimised moves."""
        rec = self._record
        if rec is None:
            raise ValueError("last_plan: no step has been taken since the last reset")
        return rec.error.copy(), self._moves(rec).copy()

    # ------------------------------------------------------------------ life cycle
    def reset(self, u: ArrayLike | None = None) -> None:
        """Forget the past: model at rest at the operating point, no disturbance history.

        Args:
            u: The input applied before the first step (the first base scenario), V;
                default ``u_op``.
        """
        plan = self._plan
        u_prev = plan.u_op.copy() if u is None else as_vector("u", u, plan.cfg.n_u)
        self._z = self._fresh_z(plan, u_prev)
        if plan.game is not None:
            plan.game.forget()
        if plan.qp is not None:
            plan.qp.forget()
        self._first = True
        self._fallbacks = 0
        self._steps = 0
        self._record = None
        self._diag = None

    @staticmethod
    def _fresh_z(plan: _Plan, u_prev: FloatArray) -> FloatArray:
        z = np.zeros(plan.n_z)
        z[plan.sl_u] = u_prev
        z[-1] = 1.0
        return z

    def reconfigure(self, **fields: Any) -> None:
        """Change configuration fields at run time, bumplessly.

        The new configuration is validated and every matrix and QP rebuilt *before*
        anything changes; a refused change raises
        :class:`~heli_contract.validation.FieldError` naming the field (``.field``) and
        leaves the controller exactly as it was. The model state, the last applied
        input and the disturbance history are kept, so switching strategy, constraint
        mode, horizons, weights or limits mid-run causes no jump beyond what the new
        setting itself asks. Changing the disturbance filters re-derives the filter
        history from the stored ``n`` values. Changing the model (``Ts``,
        ``model_num``, ``model_den``, ``y_op``, ``u_op``) cannot keep the model state:
        it restarts the model at rest (as :meth:`reset` does, keeping the last applied
        input when the number of inputs is unchanged).
        """
        old_plan = self._plan
        old = old_plan.cfg
        new_cfg = old.replace(**fields)
        plan = _Plan(new_cfg)
        model_changed = any(getattr(old, f) != getattr(new_cfg, f) for f in MODEL_FIELDS)
        u_last = self._z[old_plan.sl_u]
        u_keep = u_last.copy() if len(u_last) == new_cfg.n_u else plan.u_op.copy()
        z = self._fresh_z(plan, u_keep)
        first = self._first
        if model_changed:
            first = True
        elif not first:
            z[plan.sl_state] = self._z[old_plan.sl_state]
            hist = self._z[old_plan.sl_carry][old_plan.model.n_states :].reshape(
                old.n_y, 2 * old_plan.L
            )
            if (old.noise_c, old.noise_d) != (new_cfg.noise_c, new_cfg.noise_d):
                hist = _rebuilt_history(hist, old_plan.L, plan)
            z[plan.model.n_states : plan.sl_carry.stop] = hist.ravel()
        # commit
        self._plan, self._z, self._first = plan, z, first
        if self._record is None:
            self._diag = None  # "not_started" diagnostics of the new configuration

    # ------------------------------------------------------------------ the step
    def step(self, y: ArrayLike, r: ArrayLike, *, u_prev: ArrayLike | None = None) -> FloatArray:
        """One control step: measured outputs ``y(t)`` and reference → inputs ``u(t)``.

        Args:
            y: Measured outputs, rad (``[θ, ψ]`` for the helicopter).
            r: Reference: shape ``(n_y,)``, held over the horizon, or ``(H, n_y)``, a
                future trajectory whose row ``k−1`` is ``r(t+k)`` (preview; the last
                row is held beyond ``H``).
            u_prev: The input actually applied over ``[t−1, t)`` when it differs from
                what this controller returned (e.g. an external limiter), V.

        Returns:
            The absolute inputs to apply over ``[t, t+1)``, V, within the input range,
            and within the slew limits of ``u(t−1)`` where the range allows.

        Raises:
            ValueError: ``y``, ``r`` or ``u_prev`` of the wrong shape or not finite
                (the controller is left unchanged).
        """
        t0 = time.perf_counter()
        plan = self._plan
        z = self._z.copy()
        # floats of the right shape as they are (finiteness is checked on the prediction
        # below); anything else through as_vector, which converts integers and refuses,
        # naming ``y``, what is not real numbers (numpy alone reads "0.1" and complex)
        try:
            yv = np.asarray(y)
        except (TypeError, ValueError):
            yv = None
        if yv is None or yv.dtype.kind != "f" or yv.shape != (plan.cfg.n_y,):
            yv = as_vector("y", y, plan.cfg.n_y)
        z[plan.sl_y] = yv
        if u_prev is not None:
            z[plan.sl_u] = as_vector("u_prev", u_prev, plan.cfg.n_u)
        out = (plan.W0 if self._first else plan.W) @ z
        y_base = out[plan.sl_base]
        error = self._reference_rows(r) - y_base
        if not math.isfinite(error.sum()):
            as_vector("y", y, plan.cfg.n_y)
            _reference_check(r)
            raise ValueError("y: the measurement makes the prediction overflow")
        u_last = z[plan.sl_u]

        t1 = time.perf_counter()
        rec = _Record()
        rec.plan, rec.error, rec.y_base = plan, error, y_base
        if plan.cfg.constraints == "clipping":
            requested = u_last + plan.K_first @ error
            rec.U, rec.status, rec.iterations, rec.sweeps = None, "unconstrained", 0, 0
            rec.residual, rec.active, rec.qp_solves, rec.fallback = 0.0, _COUNT_SATURATED, 0, ""
            rec.certified, rec.violation = True, 0.0
        else:
            U = self._constrained(rec, error, y_base, u_last)
            requested = u_last + U[plan.first]
        solve_time = time.perf_counter() - t1

        if plan.has_slew:
            lo, hi = slew_window(plan.u_min, plan.u_max, u_last - plan.slew, u_last + plan.slew)
        else:
            lo, hi = plan.u_min, plan.u_max
        applied: FloatArray = np.minimum(np.maximum(requested, lo), hi)

        # commit
        z[plan.sl_carry] = out[plan.sl_carry]
        z[plan.sl_u] = applied
        self._z = z
        self._first = False
        self._steps += 1
        if rec.fallback:
            self._fallbacks += 1
        rec.noise = out[plan.model.n_states : plan.sl_carry.stop : 2 * plan.L]
        rec.requested, rec.applied = requested, applied
        rec.solve_time, rec.step, rec.fallbacks = solve_time, self._steps, self._fallbacks
        self._record = rec
        self._diag = None
        rec.step_time = time.perf_counter() - t0
        return applied.copy()

    def _constrained(
        self, rec: _Record, error: FloatArray, y_base: FloatArray, u_last: FloatArray
    ) -> FloatArray:
        """The moves of the constrained modes; fills ``rec``'s solver fields."""
        plan = self._plan
        cfg = plan.cfg
        cons = plan.cons
        assert cons is not None
        U_free = plan.K @ error
        if plan.ones_per_move:
            box_lo, box_hi = plan.u_min - u_last, plan.u_max - u_last
        else:
            box_lo = (plan.u_min - u_last)[plan.col_in]
            box_hi = (plan.u_max - u_last)[plan.col_in]
        if plan.has_slew:  # the first move's slew limit, merged into its box bounds
            box_lo[plan.first], box_hi[plan.first] = slew_window(
                box_lo[plan.first], box_hi[plan.first], -plan.slew_q, plan.slew_q
            )
        lower, upper = cons.bounds(box_lo, box_hi, y_base)
        rec.bounds = (lower, upper)
        rec.sweeps, rec.residual, rec.violation = 0, 0.0, 0.0
        if cfg.strategy == "selfish":
            assert plan.game is not None
            x_free = U_free if not cons.n_s else np.concatenate([U_free, np.zeros(cons.n_s)])
            b = plan.game_E @ error + plan.game_c
            res: NashResult = plan.game.solve(
                b, x_free, lower, upper, cfg.nash_tol, cfg.nash_max_iter, cons.slack_rows
            )
            rec.sweeps, rec.residual = res.sweeps + res.active_set_iterations, res
            rec.iterations, rec.qp_solves = res.iterations, res.qp_solves
            if res.converged:
                rec.status = {"interior": "interior", "certified": "nash_certified"}.get(
                    res.status, "nash_converged"
                )
                rec.certified = res.certified
                rec.fallback = ""
                rec.active = 0 if res.status == "interior" else _COUNT_QP_ROWS
                return self._keep(rec, res.x)
            # documented fallback: the constrained solidary QP (then clipping)
            reason = f"nash_{res.status} (residual {res.residual:.3g})"
            U = self._solidary_qp(rec, plan.K_solidary @ error, error, lower, upper)
            rec.iterations += res.iterations
            rec.qp_solves += res.qp_solves
            if rec.status != "fallback_clipping":
                rec.status = "fallback_solidary"
                rec.fallback = reason
            else:
                rec.fallback = f"{reason}; {rec.fallback}"
            return U
        return self._solidary_qp(rec, U_free, error, lower, upper)

    def _keep(self, rec: _Record, x: FloatArray) -> FloatArray:
        """Record the plan ``x = [U; s]``; return the moves ``U``."""
        cons = self._plan.cons
        assert cons is not None
        rec.x_full = x
        if cons.n_s:
            rec.violation = max(float(np.max(x[cons.n_U :])), 0.0)
            x = x[: cons.n_U]
        rec.U = x
        return x

    def _solidary_qp(
        self,
        rec: _Record,
        U_free: FloatArray,
        error: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> FloatArray:
        """QP (12) for the solidary cost; fallback: the clipped unconstrained optimum."""
        plan = self._plan
        qp, cons = plan.qp, plan.cons
        assert qp is not None and cons is not None
        rec.fallback = ""
        if cons.box_only:
            x_free = ax = U_free
        else:
            x_free = np.concatenate([U_free, np.zeros(cons.n_s)]) if cons.n_s else U_free
            ax = cons.A @ x_free
        viol_lo = ax < lower
        viol_hi = ax > upper
        if not (viol_lo | viol_hi).any():
            rec.status, rec.iterations, rec.active, rec.qp_solves = "interior", 0, 0, 0
            rec.certified = True
            return self._keep(rec, x_free)
        if cons.n_s:
            viol_lo = viol_lo | (cons.slack_rows & ~viol_hi)
        q = cons.linear_term(plan.neg_GT @ error)
        res: QpResult = qp.solve_constrained(q, lower, upper, viol_lo, viol_hi)
        rec.iterations, rec.qp_solves = res.iterations, int(res.called_solver)
        rec.certified = res.certified
        if res.ok:
            rec.status, rec.active = res.status, _COUNT_QP_ROWS
            return self._keep(rec, res.x)
        n_U = cons.n_U
        U = np.minimum(np.maximum(U_free, lower[:n_U]), upper[:n_U])
        rec.status, rec.active, rec.U, rec.certified = "fallback_clipping", 0, U, False
        rec.fallback = f"qp_{res.status}"
        return U

    # ------------------------------------------------------------------ diagnostics
    @staticmethod
    def _moves(rec: _Record) -> FloatArray:
        if rec.U is None:
            rec.U = rec.plan.K @ rec.error
        return rec.U

    def _build_diagnostics(self, rec: _Record | None) -> EpsacDiagnostics:
        plan = self._plan if rec is None else rec.plan
        cfg = plan.cfg
        if rec is None:
            u = self._z[plan.sl_u].copy()
            return EpsacDiagnostics(
                strategy=cfg.strategy,
                constraints=cfg.constraints,
                requested=u,
                applied=u.copy(),
                predicted=tuple(
                    np.full(s.stop - s.start, plan.y_op[i]) for i, s in enumerate(plan.rows)
                ),
                noise=np.zeros(cfg.n_y),
                solve_time_s=0.0,
                step_time_s=0.0,
                solver_status="not_started",
                iterations=0,
                nash_iterations=0,
                nash_residual=0.0,
                active_constraints=0,
                qp_solved=0,
                fallback="",
                fallbacks=self._fallbacks,
                step=0,
                certified=False,
                output_violation=0.0,
                output_names=cfg.output_names,
                input_names=cfg.input_names,
            )
        predicted = rec.y_base + plan.G @ self._moves(rec)
        active = rec.active
        if active == _COUNT_SATURATED:
            active = int(np.count_nonzero(rec.applied != rec.requested))
        elif active == _COUNT_QP_ROWS:
            assert plan.cons is not None
            active = plan.cons.count_active(rec.x_full, *rec.bounds)
        return EpsacDiagnostics(
            strategy=cfg.strategy,
            constraints=cfg.constraints,
            requested=rec.requested.copy(),
            applied=rec.applied.copy(),
            predicted=tuple(predicted[s] for s in plan.rows),
            noise=np.array(rec.noise),
            solve_time_s=rec.solve_time,
            step_time_s=rec.step_time,
            solver_status=rec.status,
            iterations=rec.iterations,
            nash_iterations=rec.sweeps,
            nash_residual=float(
                rec.residual if isinstance(rec.residual, float) else rec.residual.residual
            ),
            active_constraints=active,
            qp_solved=rec.qp_solves,
            fallback=rec.fallback,
            fallbacks=rec.fallbacks,
            step=rec.step,
            certified=bool(rec.certified),
            output_violation=rec.violation,
            output_names=cfg.output_names,
            input_names=cfg.input_names,
        )

    # ------------------------------------------------------------------ helpers
    def _reference_rows(self, r: ArrayLike) -> FloatArray:
        plan = self._plan
        n_y = plan.cfg.n_y
        # a float array as it is; anything else (lists, arrays of other kinds) converted
        ref: FloatArray = (
            r if isinstance(r, np.ndarray) and r.dtype.kind == "f" else as_array("r", r)
        )
        rows: FloatArray
        if ref.shape == (n_y,):
            rows = ref[plan.row_out]
            return rows
        if ref.ndim == 2 and ref.shape[1] == n_y and ref.shape[0] >= 1:
            if not np.isfinite(ref).all():
                raise ValueError("r: the reference trajectory must be finite")
            idx = np.minimum(plan.row_k, ref.shape[0]) - 1
            rows = ref[idx, plan.row_out].astype(float)
            return rows
        raise ValueError(
            f"r: expected shape ({n_y},) or (H, {n_y}) (a trajectory r(t+1)…r(t+H)), "
            f"got {np.shape(ref)}"
        )


def controller_from_fields(fields: Mapping[str, Any]) -> EpsacController:
    """The controller configured with ``fields`` (:class:`EpsacConfig` keyword arguments;
    absent fields keep the paper's defaults): the factory of the ``"epsac"`` controller
    type (:data:`heli_contract.controller.CONTROLLER_FACTORIES`)."""
    return EpsacController(EpsacConfig(**fields))


if TYPE_CHECKING:  # mypy checks the class against the controller interface
    from heli_contract.controller import Controller

    _IMPLEMENTS: type[Controller] = EpsacController


def _rebuilt_history(history: FloatArray, old_len: int, plan: _Plan) -> FloatArray:
    """History for new noise filters, replaying the stored ``n`` (oldest first)."""
    seq = history[:, :old_len][:, ::-1]  # n(t-L+1) ... n(t)
    new = initial_history(seq[:, 0], plan.c_pad, plan.d_pad)
    for k in range(1, seq.shape[1]):
        new = innovate(new, seq[:, k], plan.c_pad, plan.d_pad)
    return new


def _reference_check(r: ArrayLike) -> None:
    ref = as_array("r", r)
    if not np.isfinite(ref).all():
        raise ValueError(f"r: must be finite, got {ref.tolist()}")
