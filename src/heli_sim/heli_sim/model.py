"""The nonlinear model of eqs (13)-(14), its trim and its linearisation.

State ``x = [θ, ψ, θ̇, ψ̇]`` (rad, rad, rad/s, rad/s), input ``v = [V_mp, V_my]`` (V),
disturbance ``tau = [τ_pitch, τ_yaw]`` (N·m) added to the right-hand sides::

    (J_eqp + m l²) θ̈ = K_pp V_mp + K_py V_my − B_p θ̇ − m l² ψ̇² cosθ sinθ − m g l cosθ + τ_p  (13)
    (J_eqy + m l² cos²θ) ψ̈ = K_yp V_mp + K_yy V_my − B_y ψ̇ + 2 m l² cosθ sinθ ψ̇ θ̇ + τ_y    (14)

with ``m = m_heli`` and ``l = l_cm``. All functions here are pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from heli_contract.validation import as_float, as_vector
from heli_sim.params import HeliParams

__all__ = [
    "Eq15Coefficients",
    "LinearModel",
    "TransferMatrix",
    "dynamics",
    "jacobians",
    "linearize",
    "trim",
]

FloatArray = NDArray[np.float64]


def dynamics(
    x: ArrayLike, v: ArrayLike, tau: ArrayLike, params: HeliParams
) -> FloatArray:
    """Time derivative ``ẋ`` of eqs (13)-(14) with additive disturbance torques.

    Args:
        x: State ``[θ, ψ, θ̇, ψ̇]``.
        v: Motor voltages ``[V_mp, V_my]`` (not saturated here: this is the model).
        tau: Disturbance torques ``[τ_pitch, τ_yaw]`` in N·m, added to (13) and (14).
        params: Physical parameters.

    Returns:
        ``[θ̇, ψ̇, θ̈, ψ̈]`` as a new array.
    """
    th, _, thd, psd = np.asarray(x, dtype=float)
    vp, vy = np.asarray(v, dtype=float)
    tp, ty = np.asarray(tau, dtype=float)
    p = params
    ml2 = p.m_heli * p.l_cm**2
    c, s = math.cos(th), math.sin(th)
    thdd = (
        p.K_pp * vp + p.K_py * vy - p.B_p * thd - ml2 * psd * psd * c * s
        - p.m_heli * p.g * p.l_cm * c + tp
    ) / (p.J_eqp + ml2)
    psdd = (p.K_yp * vp + p.K_yy * vy - p.B_y * psd + 2.0 * ml2 * c * s * psd * thd + ty) / (
        p.J_eqy + ml2 * c * c
    )
    return np.array([thd, psd, thdd, psdd])


def jacobians(
    x: ArrayLike, v: ArrayLike, tau: ArrayLike, params: HeliParams
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Analytic Jacobians of :func:`dynamics` at any ``(x, v, tau)``.

    Returns:
        ``(A, B, E)`` with ``A = ∂ẋ/∂x`` (4x4), ``B = ∂ẋ/∂v`` (4x2), ``E = ∂ẋ/∂tau`` (4x2).
    """
    th, _, thd, psd = np.asarray(x, dtype=float)
    vp, vy = np.asarray(v, dtype=float)
    _, ty = np.asarray(tau, dtype=float)  # the pitch torque does not enter A
    p = params
    ml2 = p.m_heli * p.l_cm**2
    mgl = p.m_heli * p.g * p.l_cm
    jp = p.J_eqp + ml2
    c, s = math.cos(th), math.sin(th)
    s2, c2 = 2.0 * s * c, c * c - s * s  # sin 2θ, cos 2θ
    jy = p.J_eqy + ml2 * c * c
    # Yaw numerator of (14) and its θ-derivative; dJy/dθ = −m l² sin 2θ.
    n_y = p.K_yp * vp + p.K_yy * vy - p.B_y * psd + ml2 * s2 * psd * thd + ty
    dn_y = 2.0 * ml2 * c2 * psd * thd

    a = np.zeros((4, 4))
    a[0, 2] = 1.0
    a[1, 3] = 1.0
    a[2, 0] = (-ml2 * psd * psd * c2 + mgl * s) / jp
    a[2, 2] = -p.B_p / jp
    a[2, 3] = -2.0 * ml2 * psd * c * s / jp
    a[3, 0] = dn_y / jy + n_y * ml2 * s2 / jy**2
    a[3, 2] = ml2 * s2 * psd / jy
    a[3, 3] = (-p.B_y + ml2 * s2 * thd) / jy

    b = np.zeros((4, 2))
    b[2] = (p.K_pp / jp, p.K_py / jp)
    b[3] = (p.K_yp / jy, p.K_yy / jy)

    e = np.zeros((4, 2))
    e[2, 0] = 1.0 / jp
    e[3, 1] = 1.0 / jy
    # ``+ 0.0`` turns the signed zeros of products with zero rates into plain zeros.
    return a + 0.0, b + 0.0, e


def trim(params: HeliParams, theta: float = 0.0, psi: float = 0.0) -> FloatArray:
    """Voltages ``[V_mp, V_my]`` holding the helicopter at rest at ``(θ, ψ)``.

    At rest (``θ̇ = ψ̇ = 0``) eqs (13)-(14) reduce to the linear system
    ``K_pp V_mp + K_py V_my = m g l cosθ`` and ``K_yp V_mp + K_yy V_my = 0``; yaw ``ψ``
    does not enter. The result is not saturated: compare it with the actuator range
    yourself (:class:`heli_sim.plant.PlantConfig`).

    Raises:
        ValueError: non-finite angle, or a singular gain matrix (no unique trim).
    """
    theta = as_float("theta", theta)
    as_float("psi", psi)
    p = params
    k = np.array([[p.K_pp, p.K_py], [p.K_yp, p.K_yy]])
    det = p.K_pp * p.K_yy - p.K_py * p.K_yp
    scale = max(abs(p.K_pp * p.K_yy), abs(p.K_py * p.K_yp), np.finfo(float).tiny)
    if abs(det) <= 1e-12 * scale:
        raise ValueError("K_pp, K_py, K_yp, K_yy: gain matrix is singular, no unique trim")
    rhs = np.array([p.m_heli * p.g * p.l_cm * math.cos(theta), 0.0])
    return np.linalg.solve(k, rhs)


class Eq15Coefficients(NamedTuple):
    """Coefficients of eq (15)'s shape ``b_ij / (s (s + a_i))``.

    ``b[i, j]`` in rad/(s²·V) (row ``i``: pitch, yaw; column ``j``: V_mp, V_my) and
    ``a[i]`` in 1/s.
    """

    b: FloatArray
    a: FloatArray


@dataclass(frozen=True)
class TransferMatrix:
    """Continuous transfer matrix from ``[V_mp, V_my]`` to ``[θ, ψ]``.

    ``num[i][j]`` and ``den[i][j]`` are polynomial coefficients in ``s``, highest power
    first (the :mod:`scipy.signal` convention), of the entry from input ``j`` to output
    ``i``. When the linearisation's axes decouple (always the case at rest at the trim),
    each entry is second order, ``b_ij / (s² + a_i s + c_i)`` (``c_i = 0`` at ``θ = 0``);
    otherwise every entry shares the fourth-order characteristic polynomial.
    """

    num: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
    den: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
    decoupled: bool


@dataclass(frozen=True)
class LinearModel:
    """Continuous state-space linearisation ``δẋ = A δx + B δv (+ E δτ)``, ``δy = C δx + D δv``.

    Deviations are taken from ``x_op`` (rest at ``(θ, ψ)``) and ``v_op`` (volts).
    ``E`` is the input matrix of the disturbance torques (N·m).
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    x_op: FloatArray
    v_op: FloatArray
    E: FloatArray = field(default_factory=lambda: np.zeros((4, 2)))

    def transfer(self, atol: float = 1e-12) -> TransferMatrix:
        """Per-entry continuous transfer functions from voltages to angles.

        The model has the mechanical structure ``A = [[0, I], [K, D]]``,
        ``B = [[0], [M]]``, ``C = [I, 0]``, so ``Y(s) = P(s)⁻¹ M V(s)`` with
        ``P(s) = s² I − s D − K``. If the off-diagonal entries of ``K`` and ``D`` vanish
        (within ``atol``) the rows decouple exactly and each entry is
        ``M_ij / P_ii(s)``; otherwise the entries are ``(adj P(s) M)_ij / det P(s)``.
        """
        a, b = self.A, self.B
        if not (
            np.allclose(a[:2], np.hstack([np.zeros((2, 2)), np.eye(2)]), atol=0.0, rtol=0.0)
            and np.all(b[:2] == 0.0)
            and np.allclose(self.C, np.hstack([np.eye(2), np.zeros((2, 2))]), atol=0, rtol=0)
            and np.all(self.D == 0.0)
        ):
            raise ValueError("A, B, C, D: not the mechanical structure of eqs (13)-(14)")
        k, d, m = a[2:, :2], a[2:, 2:], b[2:]
        # P(s) entries as polynomials [s², s, 1].
        p = [
            [np.array([float(i == j), -d[i, j], -k[i, j]]) + 0.0 for j in range(2)]
            for i in range(2)
        ]
        decoupled = bool(
            abs(k[0, 1]) <= atol and abs(k[1, 0]) <= atol
            and abs(d[0, 1]) <= atol and abs(d[1, 0]) <= atol
        )
        if decoupled:
            num = tuple(tuple(np.array([m[i, j]]) for j in range(2)) for i in range(2))
            den = tuple(tuple(p[i][i].copy() for _ in range(2)) for i in range(2))
        else:
            det = np.polysub(np.polymul(p[0][0], p[1][1]), np.polymul(p[0][1], p[1][0]))
            adj = [[p[1][1], -p[0][1]], [-p[1][0], p[0][0]]]
            num_rows, den_rows = [], []
            for i in range(2):
                num_row, den_row = [], []
                for j in range(2):
                    n_ij = np.polyadd(adj[i][0] * m[0, j], adj[i][1] * m[1, j]) + 0.0
                    d_ij = det + 0.0
                    # Cancel the exact common factors s (yaw ψ never enters the forces,
                    # so det P(s) and often the numerator have zero constant terms).
                    while len(n_ij) > 1 and n_ij[-1] == 0.0 and d_ij[-1] == 0.0:
                        n_ij, d_ij = n_ij[:-1], d_ij[:-1]
                    num_row.append(n_ij)
                    den_row.append(d_ij)
                num_rows.append(tuple(num_row))
                den_rows.append(tuple(den_row))
            num, den = tuple(num_rows), tuple(den_rows)
        return TransferMatrix(num=num, den=den, decoupled=decoupled)  # type: ignore[arg-type]

    def eq15_coefficients(self, rtol: float = 1e-9) -> Eq15Coefficients:
        """``(b, a)`` of eq (15)'s shape ``b_ij / (s (s + a_i))``, for comparison with eq (15).

        Raises:
            ValueError: if the model is not of that shape: coupled rows, or a stiffness
                term ``c_i`` in ``s² + a_i s + c_i`` (e.g. gravity at ``θ ≠ 0``) larger
                than ``rtol · a_i²``.
        """
        tf = self.transfer()
        if not tf.decoupled:
            raise ValueError("linear model: rows are coupled, not of eq (15)'s shape")
        b = np.array([[tf.num[i][j][-1] for j in range(2)] for i in range(2)])
        a = np.array([tf.den[i][0][1] for i in range(2)])
        c = np.array([tf.den[i][0][2] for i in range(2)])
        for i, name in enumerate(("pitch", "yaw")):
            if abs(c[i]) > rtol * max(a[i] ** 2, 1.0):
                raise ValueError(
                    f"linear model: {name} row has a stiffness term {c[i]:.6g} 1/s², "
                    "not of eq (15)'s shape b/(s(s+a))"
                )
        return Eq15Coefficients(b=b, a=a)


def linearize(
    params: HeliParams,
    theta: float = 0.0,
    psi: float = 0.0,
    v_op: ArrayLike | None = None,
) -> LinearModel:
    """Linearise eqs (13)-(14) about rest at ``(θ, ψ)`` with voltages ``v_op``.

    ``v_op`` defaults to :func:`trim` at ``θ`` (so the operating point is an equilibrium);
    another ``v_op`` gives the linearisation about a non-equilibrium point (the paper's
    eq (15) is taken at ``(18.05, −7.5) V``, which is the trim only of the ``identified``
    set). At ``θ = 0`` and at rest the result has eq (15)'s shape, see
    :meth:`LinearModel.eq15_coefficients`.
    """
    theta = as_float("theta", theta)
    psi = as_float("psi", psi)
    v = trim(params, theta, psi) if v_op is None else as_vector("v_op", v_op, 2)
    x_op = np.array([theta, psi, 0.0, 0.0])
    a, b, e = jacobians(x_op, v, np.zeros(2), params)
    c = np.hstack([np.eye(2), np.zeros((2, 2))])
    return LinearModel(A=a, B=b, C=c, D=np.zeros((2, 2)), x_op=x_op, v_op=v.copy(), E=e)
