"""Scenarios: what one experiment is, and the held signals it defines.

A scenario is one experiment: duration, sampling time, plant, initial state, timed
events (setpoints and disturbance torques), the controllers to compare and named metric
windows. The dataclasses here hold a validated scenario (every key is documented in
``docs/experiments.md``); :mod:`experiments.scenario_file` reads and validates scenario
files. :func:`scenario_signals` turns the events into the held setpoint and disturbance
of each sample, :func:`change_steps` into the samples at which they are published.
Scheduled parameter changes (:class:`ParameterEvent`) change a controller's
configuration at one sample (:mod:`experiments.parameter_changes`).

Units are SI and radians (REP-103): angles rad, torques N·m, times s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heli_contract.controller import CONTROLLER_TYPES
from heli_contract.validation import FieldError

__all__ = [
    "AXES",
    "CONTROLLER_TYPES",
    "EVENT_KINDS",
    "PARAMETER_SET_NAMES",
    "ControllerSpec",
    "Event",
    "FieldPath",
    "ParameterEvent",
    "PlantSpec",
    "Scenario",
    "ScenarioError",
    "change_steps",
    "event_index",
    "line_of",
    "scenario_signals",
]

#: Axis names, in the order of every two-vector (``[pitch, yaw]``).
AXES: tuple[str, str] = ("pitch", "yaw")
#: Plant parameter sets offered by :mod:`heli_sim` (checked again when the plant is built).
PARAMETER_SET_NAMES: tuple[str, ...] = ("identified", "table_i")
#: Kinds of timed event: the held signals, and scheduled parameter changes.
EVENT_KINDS: tuple[str, ...] = ("setpoint", "disturbance", "parameters")

#: Path of a field in a scenario document: keys and list indices (``("events", 2, "at")``).
FieldPath = tuple[str | int, ...]


class ScenarioError(FieldError):
    """A scenario (or a scenario node's parameter) refused by the validator.

    The message reads ``FILE:LINE: FIELD: REASON`` (``LINE`` where YAML gives it).

    Attributes:
        source: The file (or ``"<string>"``) the scenario came from.
        field: Dotted path of the offending field, e.g. ``events[2].at`` (empty when the
            whole document is refused).
        line: 1-based line of the field in the file, or ``None``.
        reason: What is wrong.
        value: The refused value, where one value is refused (else ``None``).
    """

    def __init__(self, source: str, field: str, reason: str, line: int | None = None,
                 value: object = None) -> None:
        where = f"{source}:{line}" if line is not None else source
        super().__init__(field, f"{where}: {field}: {reason}" if field else f"{where}: {reason}",
                         value)
        self.source = source
        self.line = line
        self.reason = reason

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across worker processes
        return (type(self), (self.source, self.field, self.reason, self.line, self.value))


@dataclass(frozen=True)
class Event:
    """One timed event. Setpoints are held until the next setpoint on the same axis;
    a disturbance torque acts over ``[at, at + duration)`` and is zero otherwise.

    Attributes:
        at: Time the event takes effect, s (applied from the first sample ``t_k >= at``).
        kind: ``"setpoint"`` (rad) or ``"disturbance"`` (N·m).
        axis: ``"pitch"`` or ``"yaw"``.
        value: Setpoint angle in rad, or disturbance torque in N·m.
        duration: Length of a disturbance, s (``None`` for a setpoint).
    """

    at: float
    kind: str
    axis: str
    value: float
    duration: float | None = None

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"at": self.at, "kind": self.kind, "axis": self.axis,
                               "value": self.value}
        if self.duration is not None:
            out["duration"] = self.duration
        return out


@dataclass(frozen=True)
class ParameterEvent:
    """A scheduled change of controller parameters, taking effect at one sample.

    The controller computes sample ``k = at / Ts`` and every later one with the new
    values (in process through ``reconfigure`` before step ``k``; in the graph through
    the controller node's parameter service, ``docs/graph.md``).

    Attributes:
        at: Time of the change, s: a sample time ``k·Ts``.
        values: The controller's ROS 2 parameters to set, by the names its node declares
            (``config.as_parameters()``: ``strategy``, ``N2``, ``u_max``, ...).
        controllers: The names of the scenario's controllers it applies to (``None``:
            every controller of the scenario).
    """

    at: float
    values: Mapping[str, Any]
    controllers: tuple[str, ...] | None = None

    @property
    def kind(self) -> str:
        return "parameters"

    def applies_to(self, controller: str) -> bool:
        """Whether the change is meant for the controller named ``controller``."""
        return self.controllers is None or controller in self.controllers

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"at": self.at, "kind": self.kind, "values": dict(self.values)}
        if self.controllers is not None:
            out["controllers"] = list(self.controllers)
        return out


@dataclass(frozen=True)
class PlantSpec:
    """Which plant runs: a named parameter set of :mod:`heli_sim` plus overrides.

    Attributes:
        parameter_set: ``"identified"`` (eq 15's plant) or ``"table_i"`` (Table I).
        overrides: Parameter values replacing the set's (SI units).
        v_min: Lower input limits ``[V_mp, V_my]``, V (``None``: the plant's default).
        v_max: Upper input limits ``[V_mp, V_my]``, V (``None``: the plant's default).
    """

    parameter_set: str = "identified"
    overrides: Mapping[str, float] = field(default_factory=dict)
    v_min: tuple[float, float] | None = None
    v_max: tuple[float, float] | None = None

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"parameter_set": self.parameter_set,
                               "overrides": dict(self.overrides)}
        if self.v_min is not None:
            out["v_min"] = list(self.v_min)
        if self.v_max is not None:
            out["v_max"] = list(self.v_max)
        return out


@dataclass(frozen=True)
class ControllerSpec:
    """One controller to run.

    Attributes:
        name: Run label, unique in the scenario (Table II names: ``solidary-clipping``,
            ``selfish-constrained``, ``solidary-constrained``).
        type: ``"epsac"`` or ``"lqr"``.
        params: Keyword arguments of ``EpsacConfig`` / ``LqrConfig`` (validated by them).
        label: Legend text in figures (defaults to ``name``).
    """

    name: str
    type: str
    params: Mapping[str, Any] = field(default_factory=dict)
    label: str | None = None

    @property
    def legend(self) -> str:
        return self.label or self.name

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "type": self.type, "params": dict(self.params)}
        if self.label is not None:
            out["label"] = self.label
        return out


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring and ``docs/experiments.md``)."""

    name: str
    description: str
    duration: float
    Ts: float
    plant: PlantSpec
    initial_state: tuple[float, float, float, float]
    initial_setpoint: tuple[float, float]
    events: tuple[Event | ParameterEvent, ...]
    controllers: tuple[ControllerSpec, ...]
    windows: Mapping[str, tuple[float, float]]
    table2_window: str | None = None
    zoom_window: str | None = None
    source: str = "<string>"
    #: Line of each field in the source file (for errors found after validation, such as
    #: a controller parameter refused by its configuration); not part of the scenario.
    lines: Mapping[FieldPath, int] = field(default_factory=dict, compare=False, repr=False)

    def line_of(self, *path: str | int) -> int | None:
        """The source line of the field at ``path`` (or of its nearest parent), if known."""
        return line_of(self.lines, path)

    @property
    def n_steps(self) -> int:
        """Number of control steps ``N = duration / Ts`` (states at ``t_0 .. t_N``)."""
        return round(self.duration / self.Ts)

    def controller(self, name: str) -> ControllerSpec:
        for spec in self.controllers:
            if spec.name == name:
                return spec
        known = ", ".join(c.name for c in self.controllers)
        raise KeyError(f"controller {name!r} not in scenario {self.name!r} (has: {known})")

    def as_dict(self) -> dict[str, Any]:
        """The scenario as plain YAML-able data; ``scenario_from_mapping``
        (:mod:`experiments.scenario_file`) reads it back."""
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "duration": self.duration,
            "Ts": self.Ts,
            "plant": self.plant.as_dict(),
            "initial_state": list(self.initial_state),
            "initial_setpoint": list(self.initial_setpoint),
            "events": [e.as_dict() for e in self.events],
            "controllers": [c.as_dict() for c in self.controllers],
            "windows": {k: list(v) for k, v in self.windows.items()},
        }
        if self.table2_window is not None:
            out["table2_window"] = self.table2_window
        if self.zoom_window is not None:
            out["zoom_window"] = self.zoom_window
        return out


def line_of(lines: Mapping[FieldPath, int], path: FieldPath) -> int | None:
    """The line of ``path`` in ``lines`` or, failing that, of its nearest parent."""
    for cut in range(len(path), -1, -1):
        line = lines.get(tuple(path[:cut]))
        if line is not None:
            return line
    return None


def event_index(t: float, Ts: float) -> int:
    """Index of the first sample ``t_k = k·Ts`` at or after ``t`` (robust to rounding)."""
    return math.ceil(t / Ts - 1e-9)


def scenario_signals(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample times and the held setpoint and disturbance signals of ``scenario``.

    Returns ``(t, r, tau)``: ``t`` shape ``(N+1,)`` s; ``r`` shape ``(N+1, 2)`` the setpoint
    ``[θ_ref, ψ_ref]`` (rad) in force at each ``t_k``; ``tau`` shape ``(N+1, 2)`` the
    disturbance torque ``[τ_pitch, τ_yaw]`` (N·m) held over ``[t_k, t_k+1)``. A setpoint
    event at ``at`` acts from the first sample ``t_k >= at``; a disturbance acts on the
    samples ``at <= t_k < at + duration``; overlapping disturbances on one axis add up.
    """
    n = scenario.n_steps
    t = np.arange(n + 1, dtype=float) * scenario.Ts
    r = np.empty((n + 1, 2))
    r[:] = scenario.initial_setpoint
    tau = np.zeros((n + 1, 2))
    for ev in scenario.events:  # sorted by time: later setpoints overwrite earlier ones
        if not isinstance(ev, Event):
            continue  # a parameter change is no signal
        axis = AXES.index(ev.axis)
        k0 = event_index(ev.at, scenario.Ts)
        if ev.kind == "setpoint":
            r[k0:, axis] = ev.value
        else:
            assert ev.duration is not None
            k1 = min(event_index(ev.at + ev.duration, scenario.Ts), n + 1)
            tau[k0:k1, axis] += ev.value
    return t, r, tau


def change_steps(values: np.ndarray) -> list[int]:
    """The samples at which a held signal (``setpoint``, ``disturbance``) is published:
    ``t_0`` and every sample whose row differs from the previous one (``[]`` if none)."""
    if values.shape[0] == 0:
        return []
    changed = np.any(values[1:] != values[:-1], axis=1)
    return [0, *(np.flatnonzero(changed) + 1).tolist()]
