"""LQR design with integral action: eqs (16)-(17), continuous and discrete.

The plant's linear model ``ẋ = A x + B u`` (deviations from the operating point) is
augmented with the integrals of the tracking errors of the outputs ``y = C x``:
``ż = y − r``. The augmented state is ``[x, z]`` (for the helicopter
``[θ, ψ, θ̇, ψ̇, ∫e_θ, ∫e_ψ]``) and the control law ``u = −K [x − x_ref; z]``.

- ``"continuous"``: the design of the paper, eq (16): ``K = R⁻¹BₐᵀP`` with ``P`` the
  continuous algebraic Riccati solution for ``(Aₐ, Bₐ, Q, R)``.
- ``"discrete"``: the same weights on the sampled cost (``Q·Ts``, ``R·Ts``) with the
  discrete Riccati equation of the model the controller actually runs: ZOH of
  ``(A, B)`` at ``Ts`` and the integrals by forward Euler, ``z⁺ = z + Ts (C x − r)``
  (:func:`augmented_discrete`).

Run at ``Ts = 0.01 s`` on that sampled model, the continuous gains of (16)-(17) give an
unstable loop (spectral radius ≈ 1.42, docs/paper-errata.md §11), the discrete design a stable
one (≈ 0.98): :func:`closed_loop_spectral_radius` computes both.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from heli_contract.lti import zoh

__all__ = [
    "augmented_continuous",
    "augmented_discrete",
    "closed_loop_spectral_radius",
    "continuous_gain",
    "discrete_gain",
]

FloatArray = NDArray[np.float64]


def augmented_continuous(
    A: FloatArray, B: FloatArray, C: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``(Aₐ, Bₐ)`` of ``d/dt [x; z] = [[A, 0], [C, 0]] [x; z] + [B; 0] u``."""
    n_x, n_u, n_y = A.shape[0], B.shape[1], C.shape[0]
    Aa = np.zeros((n_x + n_y, n_x + n_y))
    Aa[:n_x, :n_x] = A
    Aa[n_x:, :n_x] = C
    Ba = np.zeros((n_x + n_y, n_u))
    Ba[:n_x] = B
    return Aa, Ba


def augmented_discrete(
    A: FloatArray, B: FloatArray, C: FloatArray, Ts: float
) -> tuple[FloatArray, FloatArray]:
    """``(Φₐ, Γₐ)`` of the sampled loop as the controller implements it.

    ``x⁺ = A_d x + B_d u`` (ZOH, :func:`heli_contract.lti.zoh`) and
    ``z⁺ = z + Ts C x`` (forward Euler of ``ż = y − r``; ``r`` enters as an input).
    """
    n_x, n_u, n_y = A.shape[0], B.shape[1], C.shape[0]
    Ad, Bd = zoh(A, B, Ts)
    Phi = np.eye(n_x + n_y)
    Phi[:n_x, :n_x] = Ad
    Phi[n_x:, :n_x] = Ts * C
    Gam = np.zeros((n_x + n_y, n_u))
    Gam[:n_x] = Bd
    return Phi, Gam


def continuous_gain(
    A: FloatArray, B: FloatArray, C: FloatArray, Q: FloatArray, R: FloatArray
) -> FloatArray:
    """``K = R⁻¹BₐᵀP`` minimising ∫(XᵀQX + UᵀRU) dt, eq (16), for the augmented model."""
    Aa, Ba = augmented_continuous(A, B, C)
    P = scipy.linalg.solve_continuous_are(Aa, Ba, Q, R)
    return np.linalg.solve(R, Ba.T @ P)


def discrete_gain(
    A: FloatArray, B: FloatArray, C: FloatArray, Q: FloatArray, R: FloatArray, Ts: float
) -> FloatArray:
    """``K = (R Ts + ΓₐᵀPΓₐ)⁻¹ΓₐᵀPΦₐ`` for the sampled cost Σ Ts (XᵀQX + UᵀRU)."""
    Phi, Gam = augmented_discrete(A, B, C, Ts)
    Qd, Rd = Q * Ts, R * Ts
    P = scipy.linalg.solve_discrete_are(Phi, Gam, Qd, Rd)
    return np.linalg.solve(Rd + Gam.T @ P @ Gam, Gam.T @ P @ Phi)


def closed_loop_spectral_radius(
    K: FloatArray, A: FloatArray, B: FloatArray, C: FloatArray, Ts: float
) -> float:
    """Spectral radius of ``Φₐ − ΓₐK``: the gain ``K`` run at ``Ts`` (< 1: stable)."""
    Phi, Gam = augmented_discrete(A, B, C, Ts)
    return float(np.max(np.abs(np.linalg.eigvals(Phi - Gam @ K))))
