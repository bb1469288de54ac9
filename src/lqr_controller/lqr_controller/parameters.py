"""The ROS 2 parameters of an LQR controller: one row per flat parameter of
:meth:`LqrConfig.as_parameters`, the one source of the node's declarations, its
parameter file ``config/lqr.yaml`` and the parameter table of ``docs/controllers.md``.

Defaults are ``LqrConfig()``'s (eqs 15-17, discrete design), read from the class.
Read-only: ``Ts``, the model matrices (their sizes fix the state the node measures,
``[pitch, yaw, pitch_rate, yaw_rate]``) and the channel names; the design, weights,
limits and anti-windup may change while the loop runs (the integrators are kept).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from heli_contract.parameters import FieldInfo, ParameterInfo, config_table
from lqr_controller.config import LqrConfig

__all__ = ["FIELDS", "PARAMETERS"]

#: How each :class:`LqrConfig` field's parameter is described.
FIELDS: Mapping[str, FieldInfo] = MappingProxyType({
    "design": FieldInfo("discrete | continuous: Riccati design on the sampled model with "
                        "Q Ts, R Ts (stable at 100 Hz), or eq (16) as printed"),
    "Ts": FieldInfo("sampling time, s, > 0 (the graph's sample period)", read_only=True),
    "a_matrix": FieldInfo("A of x' = A x + B (u - u_op), row-major n_x x n_x, x = [theta, "
                          "psi, theta_dot, psi_dot] (eq 15)", read_only=True),
    "b_matrix": FieldInfo("B, row-major n_x x n_u, rad/(V s^2) in its lower rows (eq 15)",
                          read_only=True),
    "c_matrix": FieldInfo("C of the tracked outputs y = C x, row-major n_y x n_x, one "
                          "integrator each", read_only=True),
    "q_diag": FieldInfo("diagonal of Q over [x, integral of e], n_x + n_y entries, each >= 0 "
                        "(eq 17)"),
    "r_diag": FieldInfo("diagonal of R, one per input, each > 0 (eq 17)"),
    "u_op": FieldInfo("input operating point, V, one per input"),
    "u_min": FieldInfo("lower input limits, V, one per input, each < u_max"),
    "u_max": FieldInfo("upper input limits, V, one per input"),
    "anti_windup": FieldInfo("freeze the integrators while an input saturates (off in the "
                             "paper)"),
    "input_names": FieldInfo("names of the inputs (diagnostic keys)", read_only=True),
    "output_names": FieldInfo("names of the tracked outputs (diagnostic keys)",
                              read_only=True),
})

#: Every parameter of an LQR controller, with ``LqrConfig()``'s defaults.
PARAMETERS: tuple[ParameterInfo, ...] = config_table(LqrConfig().as_parameters(), FIELDS,
                                                     "LqrConfig")
