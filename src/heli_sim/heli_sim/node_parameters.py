"""The simulator node's ROS parameters: the table (the one source) and its mapping to the
core.

:data:`PARAMETERS` lists every parameter of ``heli_sim_node`` once, as
:class:`~heli_contract.parameters.ParameterInfo` rows: the plant's (the values of
``config/heli_sim.yaml``) and the step loop's (``docs/graph.md``: mode, lockstep resend
and timeout, watchdog, start-up, clock, diagnostics). The node declares them from this
table, ``--help`` lists it, and the parameter file holds its defaults
(:data:`DEFAULT_PARAMETERS`, a test checks the file).

ROS 2 parameters cannot be ``None``, so each optional feature of :class:`PlantConfig` is
an ``*_enabled`` flag next to its values. This module is pure (no middleware):
:func:`plant_from_parameters` and :func:`loop_settings_from_parameters` validate a
mapping of parameter values and build the plant's and the loop's configuration; a
refused value raises :class:`~heli_contract.validation.FieldError` whose ``.field`` is
the parameter, and nothing is built.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from heli_contract import paper
from heli_contract.parameters import ParameterInfo, defaults, parameter_map
from heli_contract.validation import FieldError, as_choice, as_int, as_vector
from heli_sim.params import PARAMETER_SETS, HeliParams, parameter_set
from heli_sim.plant import DEFAULT_SUBSTEPS, PlantConfig
from heli_sim.sim_loop import MODES, LoopSettings

__all__ = [
    "DEFAULT_PARAMETERS",
    "LOOP_PARAMETERS",
    "PARAMETERS",
    "PLANT_PARAMETERS",
    "loop_settings_from_parameters",
    "plant_config_from_parameters",
    "plant_from_parameters",
]

_LONG = 3600.0  # s: the upper end of every wall-time range (an hour)

#: The plant's parameters: sampling, actuators, sensors, initial state.
PLANT_PARAMETERS: tuple[ParameterInfo, ...] = (
    ParameterInfo("parameter_set", "identified",
                  f"plant parameters: {' or '.join(PARAMETER_SETS)} (identified: eq 15's "
                  "plant; table_i: Table I as printed)", read_only=True),
    ParameterInfo("Ts", paper.TS, "sample time, s (Section III-B)", range=(1e-4, 1.0),
                  read_only=True),
    ParameterInfo("substeps", DEFAULT_SUBSTEPS, "RK4 steps per sample", range=(1, 100),
                  read_only=True),
    ParameterInfo("v_min", list(paper.V_MIN), "[V_mp, V_my] lower voltage limits, V (Table I)"),
    ParameterInfo("v_max", list(paper.V_MAX), "[V_mp, V_my] upper voltage limits, V (Table I)"),
    ParameterInfo("initial_state", [0.0, 0.0, 0.0, 0.0],
                  "[theta, psi, theta_dot, psi_dot] at t = 0, rad and rad/s", read_only=True),
    ParameterInfo("pitch_limits_enabled", False, "pitch end stops (inelastic) on"),
    ParameterInfo("pitch_limits", [-0.7, 0.7],
                  "[theta_min, theta_max] end stops, rad, when enabled (project's choice)"),
    ParameterInfo("quantisation_enabled", False, "encoder quantisation of the measured angles on"),
    ParameterInfo("encoder_resolution", [2.0 * math.pi / 4096, 2.0 * math.pi / 8192],
                  "[pitch, yaw] encoder step, rad/count, when enabled (2 pi/4096, 2 pi/8192)"),
    ParameterInfo("noise_enabled", False, "additive Gaussian measurement noise on"),
    ParameterInfo("noise_std", [0.001, 0.001], "[pitch, yaw] noise deviation, rad, when enabled"),
    ParameterInfo("seed", 0, "noise seed (>= 0); -1 for a fresh, unreproducible one",
                  range=(-1, 2**31 - 1), read_only=True),
)

#: The step loop's parameters (``docs/graph.md``, "Lockstep", "Real time", "Faults").
LOOP_PARAMETERS: tuple[ParameterInfo, ...] = (
    ParameterInfo("mode", "lockstep",
                  f"{' or '.join(MODES)}: step once the command and disturbance stamped t_k "
                  "are held, or on a wall-clock timer of period Ts", read_only=True),
    ParameterInfo("lockstep_timeout", 1.0,
                  "lockstep: wall s without the sample's command and disturbance before it "
                  "steps anyway with the held ones (counted as a timeout)", range=(1e-3, _LONG)),
    ParameterInfo("lockstep_resend", 0.1,
                  "lockstep: wall s without an answer before joint_states(k) is published "
                  "again", range=(1e-3, _LONG)),
    ParameterInfo("watchdog_timeout", 0.5,
                  "wall s without any command before safe_voltages are applied",
                  range=(1e-3, _LONG)),
    ParameterInfo("safe_voltages", [0.0, 0.0],
                  "[V_mp, V_my] applied when commands stop, V (the lab amplifiers: motors off)"),
    ParameterInfo("publish_clock", True, "publish clock (sim time t_k) every sample"),
    ParameterInfo("startup_timeout", 10.0,
                  "wall s to wait, before sample 0, for a joint_states subscriber and "
                  "(lockstep) the disturbance stamped 0; 0 starts at once",
                  range=(0.0, _LONG)),
    ParameterInfo("diagnostics_period", 0.1,
                  "wall s between the simulator's diagnostics messages", range=(0.01, 60.0)),
)

#: Every parameter of ``heli_sim_node``, in ``--help`` order.
PARAMETERS: tuple[ParameterInfo, ...] = PLANT_PARAMETERS + LOOP_PARAMETERS

_TABLE = parameter_map(PARAMETERS)

#: Defaults of every node parameter (the values of ``config/heli_sim.yaml``).
DEFAULT_PARAMETERS: Mapping[str, Any] = MappingProxyType(defaults(PARAMETERS))


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise FieldError(name, f"{name}: expected true or false, got {value!r}", value)
    return bool(value)


def _resolved(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` over the defaults; a name the table does not hold is refused."""
    unknown = sorted(set(values) - set(_TABLE))
    if unknown:
        raise FieldError(unknown[0], f"{unknown[0]}: unknown heli_sim parameter",
                         values[unknown[0]])
    return {**DEFAULT_PARAMETERS, **values}


def plant_config_from_parameters(values: Mapping[str, Any]) -> PlantConfig:
    """The :class:`PlantConfig` of node parameters (missing ones take the defaults).

    Raises:
        FieldError: the first refused parameter (``.field``) and why.
    """
    v = _resolved(values)
    seed = as_int("seed", v["seed"], minimum=-1, strict=True)
    return PlantConfig(
        Ts=v["Ts"],
        substeps=v["substeps"],
        v_min=v["v_min"],
        v_max=v["v_max"],
        pitch_limits=v["pitch_limits"]
        if _flag("pitch_limits_enabled", v["pitch_limits_enabled"]) else None,
        encoder_resolution=v["encoder_resolution"]
        if _flag("quantisation_enabled", v["quantisation_enabled"]) else None,
        noise_std=v["noise_std"] if _flag("noise_enabled", v["noise_enabled"]) else None,
        seed=None if seed == -1 else seed,
    )


def plant_from_parameters(
    values: Mapping[str, Any],
) -> tuple[str, HeliParams, PlantConfig, np.ndarray]:
    """Validate node parameters and build ``(set name, params, config, initial state)``.

    Missing parameters take :data:`DEFAULT_PARAMETERS`; an unknown one is refused; the
    loop's parameters are accepted and not looked at.

    Raises:
        FieldError: the first refused parameter (``.field``) and why.
    """
    v = _resolved(values)
    name = as_choice("parameter_set", v["parameter_set"], PARAMETER_SETS)
    params = parameter_set(name)
    config = plant_config_from_parameters(v)
    x0 = as_vector("initial_state", v["initial_state"], 4)
    lim = config.pitch_limits
    if lim is not None and not lim[0] <= x0[0] <= lim[1]:
        raise FieldError("initial_state",
                         f"initial_state: pitch {x0[0]} rad is outside pitch_limits {lim}",
                         v["initial_state"])
    return name, params, config, x0


def loop_settings_from_parameters(values: Mapping[str, Any]) -> LoopSettings:
    """The :class:`~heli_sim.sim_loop.LoopSettings` of node parameters (missing ones take
    the defaults; the plant's are accepted and not looked at).

    Raises:
        FieldError: the first refused parameter (``.field``) and why.
    """
    v = _resolved(values)
    return LoopSettings(
        mode=v["mode"],
        lockstep_timeout=v["lockstep_timeout"],
        lockstep_resend=v["lockstep_resend"],
        watchdog_timeout=v["watchdog_timeout"],
        safe_voltages=v["safe_voltages"],
        startup_timeout=v["startup_timeout"],
    )
