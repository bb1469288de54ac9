"""Fixed-step integration of eqs (13)-(14) over one sample with zero-order-hold inputs.

The scheme is the classic fourth-order Runge-Kutta (RK4), written on Python floats
with the parameters bound once into a closure: with four states the per-step cost is
interpreter overhead, which numpy arrays would add to (``docs/model.md`` gives the
measured cost of both against ``solve_ivp``).

Inputs (voltages and disturbance torques) are held constant over the sample (ZOH), so
the generalised forces ``K v + tau`` are computed once per sample. Yaw ``ψ`` does not
enter the right-hand side and is integrated by quadrature of ``ψ̇``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from heli_contract.validation import as_int
from heli_sim.params import HeliParams

__all__ = ["StepFunction", "make_rk4_step"]

#: ``step(θ, ψ, θ̇, ψ̇, V_mp, V_my, τ_p, τ_y) -> (θ, ψ, θ̇, ψ̇)`` after one sample.
StepFunction = Callable[
    [float, float, float, float, float, float, float, float],
    tuple[float, float, float, float],
]


def make_rk4_step(
    params: HeliParams,
    ts: float,
    substeps: int,
    pitch_limits: tuple[float, float] | None = None,
) -> StepFunction:
    """A function advancing eqs (13)-(14) by ``ts`` seconds with ``substeps`` RK4 steps.

    Args:
        params: Physical parameters (bound into the returned closure).
        ts: Sample time, s.
        substeps: Number of RK4 steps per sample (step ``h = ts / substeps``).
        pitch_limits: ``(θ_min, θ_max)`` end stops in rad, or ``None``. When set, after
            every RK4 step a pitch beyond a stop is clamped to it and any pitch rate into
            the stop is zeroed (a perfectly inelastic stop); a pitch rate away from the
            stop is kept.

    Returns:
        The step function, operating on Python floats.
    """
    n = as_int("substeps", substeps, minimum=1, strict=True)
    p = params
    ml2 = p.m_heli * p.l_cm**2
    two_ml2 = 2.0 * ml2
    mgl = p.m_heli * p.g * p.l_cm
    inv_jp = 1.0 / (p.J_eqp + ml2)
    j_y0 = p.J_eqy
    b_p, b_y = p.B_p, p.B_y
    k_pp, k_py, k_yp, k_yy = p.K_pp, p.K_py, p.K_yp, p.K_yy
    h = ts / n
    h2 = 0.5 * h
    h6 = h / 6.0
    cos, sin = math.cos, math.sin
    lo, hi = pitch_limits if pitch_limits is not None else (-math.inf, math.inf)
    has_stops = pitch_limits is not None

    def step(
        th: float, ps: float, thd: float, psd: float,
        vp: float, vy: float, tp: float, ty: float,
    ) -> tuple[float, float, float, float]:
        fp = k_pp * vp + k_py * vy + tp
        fy = k_yp * vp + k_yy * vy + ty
        for _ in range(n):
            # Stage 1 at (th, thd, psd).
            c = cos(th)
            cs = c * sin(th)
            a1 = (fp - b_p * thd - ml2 * psd * psd * cs - mgl * c) * inv_jp
            b1 = (fy - b_y * psd + two_ml2 * cs * psd * thd) / (j_y0 + ml2 * c * c)
            # Stage 2.
            t2 = th + h2 * thd
            d2 = thd + h2 * a1
            p2 = psd + h2 * b1
            c = cos(t2)
            cs = c * sin(t2)
            a2 = (fp - b_p * d2 - ml2 * p2 * p2 * cs - mgl * c) * inv_jp
            b2 = (fy - b_y * p2 + two_ml2 * cs * p2 * d2) / (j_y0 + ml2 * c * c)
            # Stage 3.
            t3 = th + h2 * d2
            d3 = thd + h2 * a2
            p3 = psd + h2 * b2
            c = cos(t3)
            cs = c * sin(t3)
            a3 = (fp - b_p * d3 - ml2 * p3 * p3 * cs - mgl * c) * inv_jp
            b3 = (fy - b_y * p3 + two_ml2 * cs * p3 * d3) / (j_y0 + ml2 * c * c)
            # Stage 4.
            t4 = th + h * d3
            d4 = thd + h * a3
            p4 = psd + h * b3
            c = cos(t4)
            cs = c * sin(t4)
            a4 = (fp - b_p * d4 - ml2 * p4 * p4 * cs - mgl * c) * inv_jp
            b4 = (fy - b_y * p4 + two_ml2 * cs * p4 * d4) / (j_y0 + ml2 * c * c)
            # Combine: derivatives of θ and ψ are the stage rates.
            th += h6 * (thd + 2.0 * (d2 + d3) + d4)
            ps += h6 * (psd + 2.0 * (p2 + p3) + p4)
            thd += h6 * (a1 + 2.0 * (a2 + a3) + a4)
            psd += h6 * (b1 + 2.0 * (b2 + b3) + b4)
            if has_stops:
                if th < lo:
                    th = lo
                    if thd < 0.0:
                        thd = 0.0
                elif th > hi:
                    th = hi
                    if thd > 0.0:
                        thd = 0.0
        return th, ps, thd, psd

    return step
