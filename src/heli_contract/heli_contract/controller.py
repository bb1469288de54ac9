"""The controller interface every controller implements, and the registry of their types.

A :class:`Controller` answers one sample: ``step(measurement, setpoint)`` returns the
absolute input voltages ``[V_mp, V_my]`` to apply over the next sample. What it
measures is a class attribute, :attr:`Controller.measurement`:

- ``"outputs"``: the measured angles ``[pitch, yaw]``, rad (EPSAC);
- ``"state"``: ``[pitch, yaw, pitch_rate, yaw_rate]``, rad and rad/s (LQR).

Its configuration is a frozen, validated object (``config.as_dict()``,
``config.as_parameters()``); :meth:`Controller.reconfigure` changes fields at run time,
validate-then-commit: a refused value raises :class:`~heli_contract.validation.FieldError`
naming the field and leaves the controller exactly as it was.

The registry maps a controller type name (``"epsac"``, ``"lqr"``) to the factory that
builds its configuration and controller from configuration fields. The factories are
named by module path and imported on first use, so this module imports no controller
package.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from heli_contract.validation import FieldError

__all__ = [
    "CONTROLLER_FACTORIES",
    "CONTROLLER_TYPES",
    "MEASUREMENTS",
    "Controller",
    "ControllerConfig",
    "ControllerDiagnostics",
    "ControllerFactory",
    "Measurement",
    "controller_factory",
    "make_controller",
]

#: What a controller measures: ``"outputs"`` = ``[pitch, yaw]`` (rad), ``"state"`` =
#: ``[pitch, yaw, pitch_rate, yaw_rate]`` (rad, rad/s).
Measurement = Literal["outputs", "state"]
MEASUREMENTS: tuple[Measurement, ...] = ("outputs", "state")


class ControllerConfig(Protocol):
    """A controller's configuration (frozen and validated on construction)."""

    def as_dict(self) -> dict[str, Any]:
        """Every field as plain Python (lists for tuples), for records of a run."""
        ...

    def as_parameters(self) -> dict[str, Any]:
        """The fields as flat ROS 2 parameters (scalars and flat lists)."""
        ...


class ControllerDiagnostics(Protocol):
    """What a controller's last step did."""

    def as_dict(self) -> dict[str, float | int | str]:
        """A new flat dict, one key per scalar (published by
        :mod:`heli_contract.diagnostics`)."""
        ...


@runtime_checkable
class Controller(Protocol):
    """One controller of the helicopter: a measurement and a setpoint in, volts out."""

    #: What :meth:`step` takes as ``measurement`` (see the module docstring).
    measurement: ClassVar[Measurement]

    @property
    def config(self) -> ControllerConfig:
        """The configuration in force."""
        ...

    @property
    def diagnostics(self) -> ControllerDiagnostics:
        """Diagnostics of the last step (neutral values before the first)."""
        ...

    def step(self, measurement: ArrayLike, setpoint: ArrayLike, /) -> NDArray[np.float64]:
        """One sample: the measurement at ``t_k`` and the setpoint ``[pitch_ref, yaw_ref]``
        (rad) in force then -> the voltages to apply over ``[t_k, t_k+1)``, V, within
        the configured input range. A refused input raises ``ValueError`` and changes
        nothing."""
        ...

    def reset(self) -> None:
        """Forget the past (internal states to their initial values)."""
        ...

    def reconfigure(self, **fields: Any) -> None:
        """Change configuration fields at run time, validate-then-commit."""
        ...


#: Builds a controller from configuration fields (the keyword arguments of the type's
#: configuration class; absent fields keep their defaults).
ControllerFactory = Callable[[Mapping[str, Any]], Controller]

#: Controller type name -> ``"module:function"`` of its :data:`ControllerFactory`.
CONTROLLER_FACTORIES: Mapping[str, str] = MappingProxyType({
    "epsac": "epsac_controller.controller:controller_from_fields",
    "lqr": "lqr_controller.controller:controller_from_fields",
})
#: The controller type names, in registry order.
CONTROLLER_TYPES: tuple[str, ...] = tuple(CONTROLLER_FACTORIES)


def controller_factory(type_name: str) -> ControllerFactory:
    """The factory of the controller type ``type_name`` (its module imported now).

    Raises:
        FieldError: ``type``: not a registered controller type.
    """
    path = CONTROLLER_FACTORIES.get(type_name) if isinstance(type_name, str) else None
    if path is None:
        raise FieldError(
            "type",
            f"type: unknown controller type {type_name!r} (known: {', '.join(CONTROLLER_TYPES)})",
            type_name,
        )
    module, _, name = path.partition(":")
    factory: ControllerFactory = getattr(importlib.import_module(module), name)
    return factory


def make_controller(type_name: str, fields: Mapping[str, Any]) -> Controller:
    """A new controller of type ``type_name`` configured with ``fields``.

    Raises:
        FieldError: Unknown type, or a field its configuration refuses (``.field``
            names it).
    """
    controller = controller_factory(type_name)(fields)
    if not isinstance(controller, Controller):
        raise TypeError(f"{CONTROLLER_FACTORIES[type_name]} did not return a Controller")
    return controller
