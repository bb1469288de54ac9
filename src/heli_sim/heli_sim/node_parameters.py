"""The simulator node's ROS parameters (``config/heli_sim.yaml``) mapped to the core.

ROS 2 parameters cannot be ``None``, so each optional feature of :class:`PlantConfig`
is an ``*_enabled`` flag next to its values. This module is pure (no middleware): the
node declares these parameters and calls :func:`plant_from_parameters` to build, or
rebuild, the plant; a refused value raises
:class:`~heli_contract.validation.FieldError` whose ``.field`` is the parameter, and
nothing is built.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from heli_contract import paper
from heli_contract.validation import FieldError, as_choice, as_int, as_vector
from heli_sim.params import PARAMETER_SETS, HeliParams, parameter_set
from heli_sim.plant import DEFAULT_SUBSTEPS, PlantConfig

__all__ = ["DEFAULT_PARAMETERS", "plant_from_parameters"]

#: Defaults of every node parameter (the values of ``config/heli_sim.yaml``).
DEFAULT_PARAMETERS: Mapping[str, Any] = MappingProxyType(
    {
        "parameter_set": "identified",
        "Ts": paper.TS,
        "substeps": DEFAULT_SUBSTEPS,
        "v_min": list(paper.V_MIN),
        "v_max": list(paper.V_MAX),
        "initial_state": [0.0, 0.0, 0.0, 0.0],
        "pitch_limits_enabled": False,
        "pitch_limits": [-0.7, 0.7],
        "quantisation_enabled": False,
        "encoder_resolution": [2.0 * math.pi / 4096, 2.0 * math.pi / 8192],
        "noise_enabled": False,
        "noise_std": [0.001, 0.001],
        "seed": 0,
    }
)


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise FieldError(name, f"{name}: expected true or false, got {value!r}", value)
    return bool(value)


def plant_from_parameters(
    values: Mapping[str, Any],
) -> tuple[str, HeliParams, PlantConfig, np.ndarray]:
    """Validate node parameters and build ``(set name, params, config, initial state)``.

    Missing parameters take :data:`DEFAULT_PARAMETERS`; an unknown one is refused.

    Raises:
        FieldError: the first refused parameter (``.field``) and why.
    """
    unknown = sorted(set(values) - set(DEFAULT_PARAMETERS))
    if unknown:
        raise FieldError(unknown[0], f"{unknown[0]}: unknown heli_sim parameter",
                         values[unknown[0]])
    v = {**DEFAULT_PARAMETERS, **values}
    name = as_choice("parameter_set", v["parameter_set"], PARAMETER_SETS)
    params = parameter_set(name)
    seed = as_int("seed", v["seed"], minimum=-1, strict=True)
    config = PlantConfig(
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
    x0 = as_vector("initial_state", v["initial_state"], 4)
    lim = config.pitch_limits
    if lim is not None and not lim[0] <= x0[0] <= lim[1]:
        raise FieldError("initial_state",
                         f"initial_state: pitch {x0[0]} rad is outside pitch_limits {lim}",
                         v["initial_state"])
    return name, params, config, x0
