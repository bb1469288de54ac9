"""Numbers printed in the paper, in SI units, each with where it is printed.

This module is the project's single source for the paper's constants. It holds values
exactly as printed (units corrected where Table I is wrong, see
``docs/model.md`` and ``docs/paper-errata.md`` §1); anything *derived* from them (trim
voltages, implied gains, linearisations) is computed by the model code, never stored
here.

Paper: "Evaluation of Constrained Multivariable EPSAC Predictive Control
Methodologies" (2-DOF Quanser helicopter).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

#: Table I, as printed, with its unit typos fixed: ``l_cm`` is metres (printed "cm"),
#: ``B_p`` and ``B_y`` are viscous damping in N·m·s/rad (printed "N/V").
#: Inertias kg·m², mass kg, thrust gains N·m/V, ``g`` m/s².
TABLE_I: Mapping[str, float] = MappingProxyType(
    {
        "J_eqp": 0.0384,
        "J_eqy": 0.0432,
        "m_heli": 1.3872,
        "l_cm": 0.186,
        "K_pp": 0.204,
        "K_py": 0.0068,
        "K_yp": 0.0219,
        "K_yy": 0.072,
        "B_p": 0.8,
        "B_y": 0.318,
        "g": 9.81,
    }
)

#: Input ranges of Table I and Section III-D, volts: ``V_mp`` in [0, 20], ``V_my`` in [-10, 10].
V_MIN: tuple[float, float] = (0.0, -10.0)
V_MAX: tuple[float, float] = (20.0, 10.0)

#: Sampling time of Section III-B, seconds.
TS: float = 0.01

#: Operating point of eq (15): outputs (theta, psi) = (0, 0) rad, inputs in volts.
OPERATING_POINT_Y: tuple[float, float] = (0.0, 0.0)
OPERATING_POINT_U: tuple[float, float] = (18.05, -7.5)

#: Eq (15): every entry is ``b_ij / (s (s + a_i))``; both entries of a row share ``a_i``.
#: ``EQ15_NUM[i][j]`` is ``b_ij`` in rad/(s²·V); ``EQ15_POLE[i]`` is ``a_i`` in 1/s.
#: Row 0 is pitch (theta), row 1 is yaw (psi); column 0 is V_mp, column 1 is V_my.
EQ15_NUM: tuple[tuple[float, float], tuple[float, float]] = ((1.657, 0.07898), (0.2542, 0.6121))
EQ15_POLE: tuple[float, float] = (9.275, 3.496)

#: EPSAC tuning of Section III-C: per output ``N1``, ``N2``; per input ``Nu``.
EPSAC_N1: tuple[int, int] = (1, 1)
EPSAC_N2: tuple[int, int] = (10, 10)
EPSAC_NU: tuple[int, int] = (1, 1)

#: LQR weights of eq (17), states ``[theta, psi, theta_dot, psi_dot, int e_theta, int e_psi]``.
LQR_Q_DIAG: tuple[float, ...] = tuple(1000.0 * q for q in (100.0, 100.0, 1.0, 1.0, 400.0, 500.0))
LQR_R_DIAG: tuple[float, float] = (0.05, 0.05)

#: Table II: performance indices over the zoomed window around the yaw step at 10.5 s.
TABLE_II: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {
        "solidary-clipping": MappingProxyType({"ISE": 4.9713, "IAE": 17.4560, "ITAE": 191.3585}),
        "selfish-constrained": MappingProxyType({"ISE": 4.7258, "IAE": 15.7619, "ITAE": 172.2839}),
        "solidary-constrained": MappingProxyType({"ISE": 4.5815, "IAE": 16.3843, "ITAE": 179.0239}),
    }
)

#: Time of the yaw setpoint step that Table II and Figs 7-8 zoom on, seconds.
TABLE_II_YAW_STEP_TIME: float = 10.5
