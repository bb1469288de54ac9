"""The MIMO EPSAC controller: :class:`EpsacController`.

One :meth:`EpsacController.step` per sample ``t``:

1. advance the internal model one sample with the input applied over ``[t−1, t)``
   (the model is driven by the *applied*, saturated inputs, in deviation from ``u_op``);
2. ``n(t) = y(t) − y_op − x(t)`` (eq 1), filtered into the disturbance history;
3. base prediction ``Ȳ = y_op + x_base + n̂`` over every output's ``N1…N2``, with the
   base scenario ``u_base(t+k|t) = u(t−1)`` (eq 3): ``x_base = Φ s(t) + Γ ū``, noise
   ``n̂ = Ψ · history`` (:mod:`~epsac_controller.noise`);
4. optimise the moves ``U`` (eqs 5-12) for the configured strategy and constraint mode;
5. apply ``u(t) = u(t−1) + U_j[0]``, saturated to the input range (and slew limits).

All matrices are built once per configuration (:class:`_Plan`); the work per step does
not grow with elapsed time. See ``docs/controllers.md`` for the mathematics and the
paper's typos this code handles on purpose.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from epsac_controller.config import MODEL_FIELDS, EpsacConfig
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
    difference_matrix,
    move_penalty,
    prediction_matrix,
    selfish_gain,
    solidary_gain,
    solidary_hessian,
)
from epsac_controller.qp import FixedQp

__all__ = ["EpsacController"]

FloatArray = NDArray[np.float64]


class _Plan:
    """Everything derived from one configuration: matrices, gains, QPs.

    Built completely before it replaces the previous plan, so a configuration that
    cannot be built (``ValueError``) leaves the controller as it was.
    """

    def __init__(self, cfg: EpsacConfig) -> None:
        self.cfg = cfg
        n_y = cfg.n_y
        self.model: DiscreteModel = discretise_transfer_matrix(cfg.model_num, cfg.model_den, cfg.Ts)
        horizon = max(cfg.N2)
        phi, gam = free_response_matrices(self.model, horizon)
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
        self.first = np.array([c.start for c in self.cols])  # index of U_j[0]
        self.col_in = np.concatenate([np.full(nu, j) for j, nu in enumerate(cfg.Nu)])

        # noise filters
        self.L = history_length(cfg.noise_c, cfg.noise_d)
        self.c_pad = padded(cfg.noise_c, self.L)
        self.d_pad = padded(cfg.noise_d, self.L)
        n_rows = self.rows[-1].stop
        self.psi = np.zeros((n_rows, n_y * 2 * self.L))
        for i in range(n_y):
            self.psi[self.rows[i], i * 2 * self.L : (i + 1) * 2 * self.L] = noise_prediction_matrix(
                cfg.noise_c[i], cfg.noise_d[i], range(cfg.N1[i], cfg.N2[i] + 1), self.L
            )

        # unconstrained optimum (11), solidary and selfish
        self.penalty = move_penalty(cfg.Nu, cfg.move_weight)
        self.K_solidary = solidary_gain(self.G, self.penalty)
        if cfg.strategy == "selfish":
            self.K = selfish_gain(self.G, cfg.N1, cfg.N2, cfg.Nu, cfg.pairing, self.penalty)
        else:
            self.K = self.K_solidary

        # limits
        self.u_min = np.asarray(cfg.u_min, dtype=float)
        self.u_max = np.asarray(cfg.u_max, dtype=float)
        self.slew = np.asarray(cfg.slew_rate, dtype=float) * cfg.Ts  # V per sample
        self.has_slew = bool(np.any(np.isfinite(self.slew)))
        self.y_min = np.asarray(cfg.y_min, dtype=float)
        self.y_max = np.asarray(cfg.y_max, dtype=float)
        self.bounded = [
            bool(math.isfinite(lo) or math.isfinite(hi))
            for lo, hi in zip(cfg.y_min, cfg.y_max, strict=True)
        ]

        # the QP (12): moves U, rows [box; slew of limited inputs; bounded outputs' rows]
        self.qp: FixedQp | None = None
        self.game: NashGame | None = None
        if cfg.constraints == "constrained":
            self._build_constrained(cfg)

    def _build_constrained(self, cfg: EpsacConfig) -> None:
        n_U = self.cols[-1].stop
        blocks = [np.eye(n_U)]
        self.slew_cols: list[int] = []  # inputs with a finite slew limit
        self.slew_mats: list[FloatArray | None] = []
        for j in range(cfg.n_u):
            if math.isfinite(self.slew[j]):
                d = np.zeros((cfg.Nu[j], n_U))
                d[:, self.cols[j]] = difference_matrix(cfg.Nu[j])
                blocks.append(d)
                self.slew_cols.append(j)
                self.slew_mats.append(difference_matrix(cfg.Nu[j]))
            else:
                self.slew_mats.append(None)
        self.out_rows = [i for i in range(cfg.n_y) if self.bounded[i]]
        for i in self.out_rows:
            blocks.append(self.G[self.rows[i], :])
        P = solidary_hessian(self.G, self.penalty)
        self.qp = FixedQp(P, np.vstack(blocks), cfg.qp_eps, cfg.qp_max_iter)
        if cfg.strategy == "selfish":
            self.game = NashGame(
                self.G,
                self.rows,
                self.cols,
                cfg.pairing,
                self.penalty,
                self.slew_mats,
                self.bounded,
                cfg.qp_eps,
                cfg.qp_max_iter,
            )


class EpsacController:
    """MIMO EPSAC predictive controller (paper Section II).

    Args:
        config: The tuning and model; default :class:`EpsacConfig` (the paper's).

    ``step(y, r)`` returns the absolute input voltages to apply over the next sample;
    :attr:`diagnostics` describes the last step; :meth:`reconfigure` changes fields at
    run time without a bump; :meth:`reset` forgets the past.
    """

    def __init__(self, config: EpsacConfig | None = None) -> None:
        cfg = EpsacConfig() if config is None else config
        if not isinstance(cfg, EpsacConfig):
            raise ValueError(f"config: expected an EpsacConfig, got {type(cfg).__name__}")
        self._plan = _Plan(cfg)
        self.reset()

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> EpsacConfig:
        """The configuration in force."""
        return self._plan.cfg

    @property
    def diagnostics(self) -> EpsacDiagnostics:
        """Diagnostics of the last step (``solver_status="not_started"`` before any)."""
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
        return self._u_prev.copy()

    # ------------------------------------------------------------------ life cycle
    def reset(self, u: ArrayLike | None = None) -> None:
        """Forget the past: model at rest at the operating point, no disturbance history.

        Args:
            u: The input applied before the first step (the first base scenario), V;
                default ``u_op``.
        """
        plan = self._plan
        u_prev = plan.u_op.copy() if u is None else self._vector("u", u, plan.cfg.n_u)
        self._state = np.zeros(plan.model.n_states)
        self._propagate = False  # the first step has no previous interval
        self._history: FloatArray | None = None
        self._u_prev = u_prev
        self._fallbacks = 0
        self._steps = 0
        self._last_U = np.zeros(plan.cols[-1].stop)
        self._diag = self._initial_diagnostics()

    def reconfigure(self, **fields: Any) -> None:
        """Change configuration fields at run time, bumplessly.

        The new configuration is validated and every matrix and QP rebuilt *before*
        anything changes; a refused change raises ``ValueError`` naming the field and
        leaves the controller exactly as it was. The model state, the last applied
        input and the disturbance history are kept, so switching strategy, constraint
        mode, horizons, weights or limits mid-run causes no jump beyond what the new
        setting itself asks. Changing the disturbance filters re-derives the filter
        history from the stored ``n`` values. Changing the model (``Ts``,
        ``model_num``, ``model_den``, ``y_op``, ``u_op``) cannot keep the model state:
        it restarts the model at rest (as :meth:`reset` does, keeping the last applied
        input when the number of inputs is unchanged).
        """
        old = self._plan.cfg
        new_cfg = old.replace(**fields)
        plan = _Plan(new_cfg)
        model_changed = any(getattr(old, f) != getattr(new_cfg, f) for f in MODEL_FIELDS)
        noise_changed = (old.noise_c, old.noise_d) != (new_cfg.noise_c, new_cfg.noise_d)
        history = self._history
        if model_changed:
            state = np.zeros(plan.model.n_states)
            propagate = False
            history = None
        else:
            state, propagate = self._state, self._propagate
            if noise_changed and history is not None:
                history = self._rebuilt_history(history, self._plan.L, plan)
        u_prev = self._u_prev if len(self._u_prev) == new_cfg.n_u else plan.u_op.copy()
        # commit
        self._plan = plan
        self._state, self._propagate, self._history, self._u_prev = (
            state,
            propagate,
            history,
            u_prev,
        )
        self._last_U = np.zeros(plan.cols[-1].stop)

    @staticmethod
    def _rebuilt_history(history: FloatArray, old_len: int, plan: _Plan) -> FloatArray:
        """History for new noise filters, replaying the stored ``n`` (oldest first)."""
        n_values = history[:, :old_len]  # n(t), n(t-1), ...
        seq = n_values[:, ::-1]
        new = initial_history(seq[:, 0], plan.c_pad, plan.d_pad)
        for k in range(1, seq.shape[1]):
            new = innovate(new, seq[:, k], plan.c_pad, plan.d_pad)
        return new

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
            The absolute inputs to apply over ``[t, t+1)``, V, within the input range.

        Raises:
            ValueError: ``y``, ``r`` or ``u_prev`` of the wrong shape or not finite
                (nothing is changed).
        """
        t0 = time.perf_counter()
        plan = self._plan
        cfg = plan.cfg
        y = self._vector("y", y, cfg.n_y)
        R = self._reference_rows(r)
        u_last = self._u_prev if u_prev is None else self._vector("u_prev", u_prev, cfg.n_u)

        # 1. model, driven by the applied input over the last interval
        du_last = u_last - plan.u_op
        state = (
            plan.model.A @ self._state + plan.model.B @ du_last if self._propagate else self._state
        )
        x = plan.model.C @ state
        # 2. disturbance estimate and its filter history
        n_now = y - plan.y_op - x
        if self._history is None:
            history = initial_history(n_now, plan.c_pad, plan.d_pad)
        else:
            history = innovate(self._history, n_now, plan.c_pad, plan.d_pad)
        # 3. base prediction over every output's horizon
        y_base = plan.y_op_rows + plan.phi @ state + plan.gam @ du_last + plan.psi @ history.ravel()
        error = R - y_base
        # 4. the moves
        t1 = time.perf_counter()
        U, status, iters, sweeps, residual, active, n_qp, fallback = self._optimise(
            error, y_base, u_last
        )
        solve_time = time.perf_counter() - t1
        # 5. the applied input
        requested = u_last + U[plan.first]
        lo, hi = self._limits(u_last)
        applied = np.minimum(np.maximum(requested, lo), hi)
        if cfg.constraints == "clipping":
            active = int(np.count_nonzero(applied != requested))

        # commit
        self._state = state
        self._propagate = True
        self._history = history
        self._u_prev = applied
        self._last_U = U
        self._steps += 1
        if fallback:
            self._fallbacks += 1
        predicted = y_base + plan.G @ U
        self._diag = EpsacDiagnostics(
            strategy=cfg.strategy,
            constraints=cfg.constraints,
            requested=requested,
            applied=applied.copy(),
            predicted=tuple(predicted[s] for s in plan.rows),
            noise=n_now,
            solve_time_s=solve_time,
            step_time_s=time.perf_counter() - t0,
            solver_status=status,
            iterations=iters,
            nash_iterations=sweeps,
            nash_residual=residual,
            active_constraints=active,
            qp_solved=n_qp,
            fallback=fallback,
            fallbacks=self._fallbacks,
            step=self._steps,
            output_names=cfg.output_names,
            input_names=cfg.input_names,
        )
        return applied.copy()

    def _limits(self, u_last: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Bounds on the applied input: range, and slew around the last input."""
        plan = self._plan
        if not plan.has_slew:
            return plan.u_min, plan.u_max
        return (
            np.maximum(plan.u_min, u_last - plan.slew),
            np.minimum(plan.u_max, u_last + plan.slew),
        )

    def _optimise(
        self, error: FloatArray, y_base: FloatArray, u_last: FloatArray
    ) -> tuple[FloatArray, str, int, int, float, int, int, str]:
        """``(U, status, iterations, sweeps, residual, active, qp_solves, fallback)``."""
        plan = self._plan
        cfg = plan.cfg
        U_free = plan.K @ error
        if cfg.constraints == "clipping":
            return U_free, "unconstrained", 0, 0, 0.0, 0, 0, ""

        box_lo = (plan.u_min - u_last)[plan.col_in]
        box_hi = (plan.u_max - u_last)[plan.col_in]
        if cfg.strategy == "selfish":
            assert plan.game is not None
            box, slew, outb = self._player_bounds(box_lo, box_hi, y_base)
            res: NashResult = plan.game.solve(
                error, U_free, box, slew, outb, cfg.nash_tol, cfg.nash_max_iter
            )
            n_qp = res.sweeps * len(plan.game.players)
            if res.converged:
                status = "interior" if res.status == "interior" else "nash_converged"
                return res.U, status, res.iterations, res.sweeps, res.residual, res.active, n_qp, ""
            # documented fallback 1: the constrained solidary QP
            U, ok, qp_status, iters, active, called = self._solidary_qp(
                error, y_base, box_lo, box_hi
            )
            reason = f"nash_{res.status} (residual {res.residual:.3g} V)"
            if ok:
                return (
                    U,
                    "fallback_solidary",
                    res.iterations + iters,
                    res.sweeps,
                    res.residual,
                    active,
                    n_qp + called,
                    reason,
                )
            return (
                self._clipped(U_free, u_last),
                "fallback_clipping",
                res.iterations + iters,
                res.sweeps,
                res.residual,
                0,
                n_qp + called,
                f"{reason}; qp_{qp_status}",
            )

        U, ok, qp_status, iters, active, called = self._solidary_qp(error, y_base, box_lo, box_hi)
        if ok:
            return U, ("interior" if not called else "solved"), iters, 0, 0.0, active, called, ""
        # documented fallback: the unconstrained optimum, saturated (clipping)
        return (
            self._clipped(U_free, u_last),
            "fallback_clipping",
            iters,
            0,
            0.0,
            0,
            called,
            f"qp_{qp_status}",
        )

    def _solidary_qp(
        self, error: FloatArray, y_base: FloatArray, box_lo: FloatArray, box_hi: FloatArray
    ) -> tuple[FloatArray, bool, str, int, int, int]:
        """QP (12) for the solidary cost: ``(U, ok, status, iterations, active, called)``."""
        plan = self._plan
        assert plan.qp is not None
        lowers, uppers = [box_lo], [box_hi]
        for j in plan.slew_cols:
            n = plan.cfg.Nu[j]
            lowers.append(np.full(n, -plan.slew[j]))
            uppers.append(np.full(n, plan.slew[j]))
        for i in plan.out_rows:
            rows = plan.rows[i]
            lowers.append(plan.y_min[i] - y_base[rows])
            uppers.append(plan.y_max[i] - y_base[rows])
        lower = np.concatenate(lowers) if len(lowers) > 1 else box_lo
        upper = np.concatenate(uppers) if len(uppers) > 1 else box_hi
        res = plan.qp.solve(-(plan.G.T @ error), lower, upper)
        return res.x, res.ok, res.status, res.iterations, res.active, int(res.called_solver)

    def _player_bounds(self, box_lo: FloatArray, box_hi: FloatArray, y_base: FloatArray):
        plan = self._plan
        box, slew, outb = [], [], []
        for j in range(plan.cfg.n_u):
            c = plan.cols[j]
            box.append((box_lo[c], box_hi[c]))
            if math.isfinite(plan.slew[j]):
                n = plan.cfg.Nu[j]
                slew.append((np.full(n, -plan.slew[j]), np.full(n, plan.slew[j])))
            else:
                slew.append(None)
        for i in range(plan.cfg.n_y):
            rows = plan.rows[i]
            outb.append((plan.y_min[i] - y_base[rows], plan.y_max[i] - y_base[rows]))
        return box, slew, outb

    def _clipped(self, U: FloatArray, u_last: FloatArray) -> FloatArray:
        """The moves ``U`` with every future input saturated to the range."""
        plan = self._plan
        lo = (plan.u_min - u_last)[plan.col_in]
        hi = (plan.u_max - u_last)[plan.col_in]
        return np.minimum(np.maximum(U, lo), hi)

    # ------------------------------------------------------------------ helpers
    def _reference_rows(self, r: ArrayLike) -> FloatArray:
        plan = self._plan
        n_y = plan.cfg.n_y
        try:
            ref = np.asarray(r, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"r: expected numbers, got {r!r}") from None
        if ref.ndim == 1 and ref.shape == (n_y,):
            if not np.all(np.isfinite(ref)):
                raise ValueError(f"r: must be finite, got {ref}")
            return ref[plan.row_out]
        if ref.ndim == 2 and ref.shape[1] == n_y and ref.shape[0] >= 1:
            if not np.all(np.isfinite(ref)):
                raise ValueError("r: the reference trajectory must be finite")
            idx = np.minimum(plan.row_k, ref.shape[0]) - 1
            return ref[idx, plan.row_out]
        raise ValueError(
            f"r: expected shape ({n_y},) or (H, {n_y}) (a trajectory r(t+1)…r(t+H)), "
            f"got {ref.shape}"
        )

    @staticmethod
    def _vector(name: str, value: ArrayLike, size: int) -> FloatArray:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected {size} numbers, got {value!r}") from None
        if arr.shape != (size,):
            raise ValueError(f"{name}: expected shape ({size},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: must be finite, got {arr}")
        return arr

    def _initial_diagnostics(self) -> EpsacDiagnostics:
        plan = self._plan
        cfg = plan.cfg
        return EpsacDiagnostics(
            strategy=cfg.strategy,
            constraints=cfg.constraints,
            requested=self._u_prev.copy(),
            applied=self._u_prev.copy(),
            predicted=tuple(
                np.zeros(s.stop - s.start) + plan.y_op[i] for i, s in enumerate(plan.rows)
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
            fallbacks=0,
            step=0,
            output_names=cfg.output_names,
            input_names=cfg.input_names,
        )
