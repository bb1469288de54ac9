"""The ROS 2 parameters of an EPSAC controller: one row per flat parameter of
:meth:`EpsacConfig.as_parameters`, the one source of the node's declarations, its
parameter file ``config/epsac.yaml`` and the parameter table of ``docs/controllers.md``.

Defaults are ``EpsacConfig()``'s (the paper's tuning), read from the class, not written
here. Ranges exist for scalars only (ROS 2 descriptors range no arrays) and are closed
(a float range cannot say "> 0": its ends are inclusive, matched with a tolerance); any
other rule is in the description and :class:`EpsacConfig` enforces it (a refusal names
the parameter and why). Read-only: ``Ts`` (the sample period of the whole graph) and the
channel names (they name the nested parameters); every other field may change while the
loop runs, bumplessly (``EpsacController.reconfigure``; a model change restarts the
model).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from epsac_controller.config import EpsacConfig
from heli_contract.parameters import FieldInfo, ParameterInfo, config_table

__all__ = ["FIELDS", "PARAMETERS"]

#: How each :class:`EpsacConfig` field's parameters are described (``{0}``, ``{1}``: the
#: output and input names of a nested parameter).
FIELDS: Mapping[str, FieldInfo] = MappingProxyType({
    "strategy": FieldInfo(
        "solidary | selfish: one cost summed over the outputs (eqs 5-7) or a Nash game, "
        "output i served by input pairing[i] (eqs 8-10)"),
    "constraints": FieldInfo(
        "clipping | constrained: saturate the unconstrained optimum (11), or solve the QP "
        "(12) (selfish: a Nash equilibrium of the players' QPs)"),
    "Ts": FieldInfo("sampling time, s, > 0 (the graph's sample period)", read_only=True),
    "model_num": FieldInfo(
        "numerator of the continuous transfer function from {1} to {0}, coefficients of "
        "s, highest power first (eq 15); a change restarts the internal model"),
    "model_den": FieldInfo(
        "denominator of the transfer function from {1} to {0}, coefficients of s, highest "
        "power first, degree above the numerator's (eq 15); a change restarts the model"),
    "y_op": FieldInfo("output operating point, rad, one per output (eq 15)"),
    "u_op": FieldInfo("input operating point, V, one per input (eq 15)"),
    "N1": FieldInfo("minimum prediction horizon per output, samples, each >= 1 (eq 5)"),
    "N2": FieldInfo("maximum prediction horizon per output, samples, each >= N1 (eq 5)"),
    "Nu": FieldInfo("control horizon per input, samples, each in [1, max(N2)] (eq 4)"),
    "noise_c": FieldInfo(
        "C(q^-1) of {0}'s disturbance model n = C/D e, ascending powers of q^-1, roots "
        "strictly inside the unit circle"),
    "noise_d": FieldInfo(
        "D(q^-1) of {0}'s disturbance model n = C/D e, ascending powers of q^-1, first "
        "coefficient nonzero"),
    "u_min": FieldInfo("lower input limits, V, one per input, each < u_max"),
    "u_max": FieldInfo("upper input limits, V, one per input"),
    "slew_rate": FieldInfo("input slew limits |du/dt|, V/s, one per input, each > 0 "
                           "(.inf: none)"),
    "y_min": FieldInfo("soft lower output bounds over the horizon, rad, one per output "
                       "(-.inf: none; constrained only), each < y_max"),
    "y_max": FieldInfo("soft upper output bounds over the horizon, rad, one per output "
                       "(.inf: none; constrained only)"),
    "output_bound_weight": FieldInfo(
        "rho_i of the soft output bounds (exact penalty rho_i (s_i + s_i^2)), one per "
        "output, each > 0"),
    "move_weight": FieldInfo("move suppression lambda_j on the input increments, one per "
                             "input, each >= 0 (not in the paper)"),
    "pairing": FieldInfo("selfish: the input serving each output, a permutation of "
                         "0..n_u-1"),
    "nash_tol": FieldInfo("constrained selfish: largest move change of a best-response "
                          "sweep at convergence, V, > 0"),
    "nash_max_iter": FieldInfo("constrained selfish: best-response sweeps before the "
                               "documented fallback", range=(1, 10_000)),
    "qp_eps": FieldInfo("OSQP eps_abs = eps_rel, > 0"),
    "qp_max_iter": FieldInfo("OSQP iteration limit per solve", range=(1, 1_000_000)),
    "output_names": FieldInfo("names of the outputs (diagnostic keys, nested parameter "
                              "names)", read_only=True),
    "input_names": FieldInfo("names of the inputs (diagnostic keys, nested parameter "
                             "names)", read_only=True),
})

#: Every parameter of an EPSAC controller, with ``EpsacConfig()``'s defaults.
PARAMETERS: tuple[ParameterInfo, ...] = config_table(EpsacConfig().as_parameters(), FIELDS,
                                                     "EpsacConfig")
