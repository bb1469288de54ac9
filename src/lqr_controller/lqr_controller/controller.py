"""The LQR with integral action: :class:`LqrController`.

Per sample ``k`` (state ``x_k`` measured at ``t_k``, reference ``r_k``):

    u_k = u_op − K_x (x_k − x_ref) − K_z z_k,   x_ref = C⁺ r_k,
    z_{k+1} = z_k + Ts (C x_k − r_k),

then ``u_k`` is saturated to the input range. ``x_ref`` is the least-norm state with
``C x_ref = r`` (for the helicopter ``[θ_ref, ψ_ref, 0, 0]``). With ``anti_windup`` the
integrators are frozen in samples where an input saturates. The gain comes from
:mod:`lqr_controller.design` (discrete by default, the paper's continuous on request).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from heli_contract.controller import Measurement
from heli_contract.validation import FieldError, as_vector
from lqr_controller.config import LqrConfig
from lqr_controller.design import closed_loop_spectral_radius, continuous_gain, discrete_gain

__all__ = ["LqrController", "LqrDiagnostics", "controller_from_fields"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LqrDiagnostics:
    """Diagnostics of the last :meth:`LqrController.step`.

    Attributes:
        constraints: ``"clipping"`` or ``"anti-windup"``.
        requested: Absolute input of the control law before saturation, V.
        applied: Saturated input returned, V.
        integral: The integrator states ``z`` after the step (rad·s).
        solve_time_s: Time of the control law, s.
        step_time_s: Time of the whole step, s.
        saturated: Number of saturated inputs (``active_constraints``).
        integrating: Whether the integrators ran this sample (``False`` when frozen).
        step: Steps since the last reset.
    """

    constraints: str
    requested: FloatArray
    applied: FloatArray
    integral: FloatArray
    solve_time_s: float
    step_time_s: float
    saturated: int
    integrating: bool
    step: int
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    controller: str = "lqr"
    strategy: str = "lqr"

    def as_dict(self) -> dict[str, float | int | str]:
        """Flat, JSON-friendly view with the keys the EPSAC diagnostics have in common
        with a fixed-gain law (``controller`` … ``fallbacks``, ``step``), plus
        ``integral_<output>`` and ``integrating``.

        The solver fields are neutral: ``solver_status="none"``, ``iterations=0``,
        ``nash_iterations=0``, ``nash_residual=0.0``, ``qp_solved=0``, ``fallbacks=0``.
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
            out[f"integral_{name}"] = float(self.integral[k])
        out.update(
            {
                "solve_time_s": float(self.solve_time_s),
                "step_time_s": float(self.step_time_s),
                "solver_status": "none",
                "iterations": 0,
                "nash_iterations": 0,
                "nash_residual": 0.0,
                "active_constraints": int(self.saturated),
                "qp_solved": 0,
                "fallback": "",
                "fallbacks": 0,
                "integrating": int(self.integrating),
                "step": int(self.step),
            }
        )
        return out


class _Design:
    """Gain and matrices of one configuration (built before it replaces the old one)."""

    def __init__(self, cfg: LqrConfig) -> None:
        A, B, C, Q, R = cfg.matrices()
        try:
            if cfg.design == "continuous":
                K = continuous_gain(A, B, C, Q, R)
            else:
                K = discrete_gain(A, B, C, Q, R, cfg.Ts)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise FieldError(
                "q_diag",
                f"q_diag: the {cfg.design} Riccati equation has no stabilising solution for "
                f"this model and weights ({exc})"
            ) from None
        if not np.all(np.isfinite(K)):
            raise FieldError("q_diag", f"q_diag: the {cfg.design} design gave a non-finite gain",
                             cfg.q_diag)
        self.cfg = cfg
        self.A, self.B, self.C = A, B, C
        self.K = K
        n_x = cfg.n_x
        self.K_x, self.K_z = K[:, :n_x], K[:, n_x:]
        self.C_pinv = scipy.linalg.pinv(C)
        self.K_ref = self.K_x @ self.C_pinv  # u gets + K_x x_ref = K_ref r
        self.u_op = np.array(cfg.u_op, dtype=float)
        self.u_min = np.array(cfg.u_min, dtype=float)
        self.u_max = np.array(cfg.u_max, dtype=float)
        self.spectral_radius = closed_loop_spectral_radius(K, A, B, C, cfg.Ts)


class LqrController:
    """LQR with integral action (paper Section III-C, eqs 16-17).

    Args:
        config: Tuning and model; default :class:`LqrConfig` (the paper's weights,
            discrete design).

    It implements :class:`heli_contract.controller.Controller` and measures the state
    ``[θ, ψ, θ̇, ψ̇]``.

    Example:
        >>> from lqr_controller import LqrController
        >>> ctrl = LqrController()
        >>> v = ctrl.step([0.0, 0.0, 0.0, 0.0], [0.1, 0.2])  # volts, saturated
        >>> ctrl.gain.shape
        (2, 6)
    """

    #: What :meth:`step` takes as ``x``: the state.
    measurement: ClassVar[Measurement] = "state"

    def __init__(self, config: LqrConfig | None = None) -> None:
        cfg = LqrConfig() if config is None else config
        if not isinstance(cfg, LqrConfig):
            raise FieldError("config", f"config: expected an LqrConfig, got {type(cfg).__name__}",
                             cfg)
        self._design = _Design(cfg)
        self.reset()

    @property
    def config(self) -> LqrConfig:
        return self._design.cfg

    @property
    def gain(self) -> FloatArray:
        """``K`` (``n_u × (n_x + n_y)``; 2×6 for the helicopter): ``u = u_op − K [x̃; z]``."""
        return self._design.K.copy()

    @property
    def spectral_radius(self) -> float:
        """Spectral radius of the sampled closed loop on the linear model (< 1: stable)."""
        return self._design.spectral_radius

    @property
    def integral(self) -> FloatArray:
        """The integrator states ``z`` (rad·s)."""
        return self._z.copy()

    @property
    def diagnostics(self) -> LqrDiagnostics:
        """Diagnostics of the last step (``step = 0`` before any)."""
        return self._diag

    def reset(self) -> None:
        """Integrators to zero; diagnostics cleared."""
        d = self._design
        self._z = np.zeros(d.cfg.n_y)
        self._steps = 0
        self._diag = LqrDiagnostics(
            constraints="anti-windup" if d.cfg.anti_windup else "clipping",
            requested=d.u_op.copy(),
            applied=d.u_op.copy(),
            integral=self._z.copy(),
            solve_time_s=0.0,
            step_time_s=0.0,
            saturated=0,
            integrating=True,
            step=0,
            input_names=d.cfg.input_names,
            output_names=d.cfg.output_names,
        )

    def reconfigure(self, **fields: Any) -> None:
        """Change fields at run time; the integrators are kept (bumpless in ``z``), or
        zeroed if the number of tracked outputs changes.

        A refused change raises :class:`~heli_contract.validation.FieldError` naming the
        field (``.field``); nothing changes.
        """
        new_cfg = self._design.cfg.replace(**fields)
        design = _Design(new_cfg)
        z = self._z if len(self._z) == new_cfg.n_y else np.zeros(new_cfg.n_y)
        self._design, self._z = design, z

    def step(self, x: ArrayLike, r: ArrayLike) -> FloatArray:
        """One sample: state ``x`` (``[θ, ψ, θ̇, ψ̇]``) and reference ``r`` → volts.

        Raises:
            ValueError: ``x`` or ``r`` of the wrong shape or not finite (nothing changes).
        """
        t0 = time.perf_counter()
        d = self._design
        xv = as_vector("x", x, d.cfg.n_x)
        rv = as_vector("r", r, d.cfg.n_y)
        requested = d.u_op - d.K_x @ xv + d.K_ref @ rv - d.K_z @ self._z
        solve_time = time.perf_counter() - t0
        applied: FloatArray = np.minimum(np.maximum(requested, d.u_min), d.u_max)
        saturated = int(np.count_nonzero(applied != requested))
        integrating = not (d.cfg.anti_windup and saturated)
        if integrating:
            self._z = self._z + d.cfg.Ts * (d.C @ xv - rv)
        self._steps += 1
        self._diag = LqrDiagnostics(
            constraints="anti-windup" if d.cfg.anti_windup else "clipping",
            requested=requested,
            applied=applied.copy(),
            integral=self._z.copy(),
            solve_time_s=solve_time,
            step_time_s=time.perf_counter() - t0,
            saturated=saturated,
            integrating=integrating,
            step=self._steps,
            input_names=d.cfg.input_names,
            output_names=d.cfg.output_names,
        )
        return applied


def controller_from_fields(fields: Mapping[str, Any]) -> LqrController:
    """The controller configured with ``fields`` (:class:`LqrConfig` keyword arguments;
    absent fields keep the paper's defaults): the factory of the ``"lqr"`` controller type
    (:data:`heli_contract.controller.CONTROLLER_FACTORIES`)."""
    return LqrController(LqrConfig(**fields))


if TYPE_CHECKING:  # mypy checks the class against the controller interface
    from heli_contract.controller import Controller

    _IMPLEMENTS: type[Controller] = LqrController
