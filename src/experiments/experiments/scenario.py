"""Scenario files: schema, loading with ``yaml.safe_load`` and validation.

A scenario is one experiment: duration, sampling time, plant, initial state, timed
events (setpoints and disturbance torques), the controllers to compare and named metric
windows. Every key is documented in ``docs/experiments.md``. Validation runs before
anything else and refuses, with the file, the field and the line, any unknown key, wrong
type, event at or after the end, negative duration, unknown window and so on. A refused
file yields no :class:`Scenario` at all: nothing is half-applied.

Units are SI and radians (REP-103): angles rad, torques N·m, times s.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = [
    "AXES",
    "CONTROLLER_TYPES",
    "PARAMETER_SET_NAMES",
    "ControllerSpec",
    "Event",
    "PlantSpec",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "parse_scenario",
    "scenario_from_mapping",
    "scenario_signals",
]

#: Axis names, in the order of every two-vector (``[pitch, yaw]``).
AXES: tuple[str, str] = ("pitch", "yaw")
#: Controller families a scenario may name.
CONTROLLER_TYPES: tuple[str, ...] = ("epsac", "lqr")
#: Plant parameter sets offered by :mod:`heli_sim` (checked again when the plant is built).
PARAMETER_SET_NAMES: tuple[str, ...] = ("identified", "table_i")
EVENT_KINDS: tuple[str, ...] = ("setpoint", "disturbance")

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_Path = tuple[str | int, ...]


class ScenarioError(ValueError):
    """A scenario refused by the validator.

    The message reads ``FILE:LINE: FIELD: REASON`` (``LINE`` where YAML gives it).

    Attributes:
        source: The file (or ``"<string>"``) the scenario came from.
        field: Dotted path of the offending field, e.g. ``events[2].at``.
        line: 1-based line of the field in the file, or ``None``.
        reason: What is wrong.
    """

    def __init__(self, source: str, field: str, reason: str, line: int | None = None):
        self.source = source
        self.field = field
        self.line = line
        self.reason = reason
        where = f"{source}:{line}" if line is not None else source
        super().__init__(f"{where}: {field}: {reason}" if field else f"{where}: {reason}")

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across worker processes
        return (type(self), (self.source, self.field, self.reason, self.line))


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
    events: tuple[Event, ...]
    controllers: tuple[ControllerSpec, ...]
    windows: Mapping[str, tuple[float, float]]
    table2_window: str | None = None
    zoom_window: str | None = None
    source: str = "<string>"
    #: Line of each field in the source file (for errors found after validation, such as
    #: a controller parameter refused by its configuration); not part of the scenario.
    lines: Mapping[tuple[str | int, ...], int] = field(default_factory=dict, compare=False,
                                                       repr=False)

    def line_of(self, *path: str | int) -> int | None:
        """The source line of the field at ``path`` (or of its nearest parent), if known."""
        return _line_of(self.lines, path)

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
        """The scenario as plain YAML-able data; :func:`scenario_from_mapping` reads it back."""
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


# --------------------------------------------------------------------------- loading


def _line_map(text: str) -> dict[_Path, int]:
    """Map each key/item path of a YAML document to its 1-based line (from ``yaml.compose``)."""
    lines: dict[_Path, int] = {}
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return lines

    def walk(node: yaml.Node, path: _Path) -> None:
        lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                k = key.value if isinstance(key, yaml.ScalarNode) else str(key.value)
                lines[(*path, k)] = key.start_mark.line + 1
                walk(value, (*path, k))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, (*path, i))

    if root is not None:
        walk(root, ())
    return lines


def _line_of(lines: Mapping[_Path, int], path: _Path) -> int | None:
    """The line of ``path`` in ``lines`` or, failing that, of its nearest parent."""
    for cut in range(len(path), -1, -1):
        line = lines.get(tuple(path[:cut]))
        if line is not None:
            return line
    return None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate the scenario file at ``path``.

    Raises:
        ScenarioError: The file cannot be read, is not YAML, or fails validation.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ScenarioError(str(p), "", f"cannot read file: {err.strerror or err}") from None
    return parse_scenario(text, source=str(p))


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Validate the scenario YAML ``text`` (``source`` names it in errors)."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        problem = getattr(err, "problem", None) or str(err)
        line = mark.line + 1 if mark is not None else None
        raise ScenarioError(source, "", f"not valid YAML: {problem}", line) from None
    return scenario_from_mapping(data, source=source, lines=_line_map(text))


def scenario_from_mapping(
    data: object, source: str = "<mapping>", lines: Mapping[_Path, int] | None = None
) -> Scenario:
    """Validate already-loaded scenario data (e.g. the ``scenario`` entry of a ``run.yaml``)."""
    return _Validator(source, lines or {}).scenario(data)


# --------------------------------------------------------------------------- validation

_TOP_KEYS = {
    "name": True, "description": False, "duration": True, "Ts": True, "plant": False,
    "initial_state": False, "initial_setpoint": False, "events": False,
    "controllers": True, "windows": True, "table2_window": False, "zoom_window": False,
}
_PLANT_KEYS = {"parameter_set": False, "overrides": False, "v_min": False, "v_max": False}
_EVENT_KEYS = {"at": True, "kind": True, "axis": True, "value": True, "duration": False}
_CONTROLLER_KEYS = {"name": True, "type": True, "params": False, "label": False}


def _fmt(path: _Path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


class _Validator:
    def __init__(self, source: str, lines: Mapping[_Path, int]):
        self.source = source
        self.lines = lines

    def fail(self, path: _Path, reason: str) -> ScenarioError:
        return ScenarioError(self.source, _fmt(path), reason, _line_of(self.lines, path))

    # -- primitive checks
    def mapping(self, value: object, path: _Path, keys: Mapping[str, bool]) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(path, f"expected a mapping, got {_typename(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.fail(path, f"keys must be strings, got {key!r}")
            if key not in keys:
                raise self.fail((*path, key), f"unknown key (allowed: {', '.join(keys)})")
        for key, required in keys.items():
            if required and key not in value:
                raise self.fail(path, f"missing required key {key!r}")
        return value

    def number(self, value: object, path: _Path, *, positive: bool = False,
               non_negative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"expected a number, got {_typename(value)} ({value!r})")
        try:
            number = float(value)
        except OverflowError:  # an integer beyond float's range
            raise self.fail(path, "must be finite, got an integer too large for a float") from None
        if not math.isfinite(number):
            raise self.fail(path, f"must be finite, got {number!r}")
        if positive and not number > 0.0:
            raise self.fail(path, f"must be > 0, got {number!r}")
        if non_negative and not number >= 0.0:
            raise self.fail(path, f"must be >= 0, got {number!r}")
        return number

    def string(self, value: object, path: _Path, choices: Sequence[str] | None = None) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"expected a string, got {_typename(value)} ({value!r})")
        if choices is not None and value not in choices:
            raise self.fail(path, f"{value!r} is not one of: {', '.join(choices)}")
        return value

    def vector(self, value: object, path: _Path, n: int) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(path, f"expected a list of {n} numbers, got {_typename(value)}")
        if len(value) != n:
            raise self.fail(path, f"expected {n} numbers, got {len(value)}")
        return tuple(self.number(v, (*path, i)) for i, v in enumerate(value))

    def name(self, value: object, path: _Path) -> str:
        text = self.string(value, path)
        if not _NAME_RE.match(text):
            raise self.fail(path, f"{text!r} is not a valid name (letters, digits, '_', '-', '.';"
                                  " no leading punctuation)")
        return text

    # -- sections
    def scenario(self, data: object) -> Scenario:
        top = self.mapping(data, (), _TOP_KEYS)
        name = self.name(top["name"], ("name",))
        description = self.string(top.get("description", ""), ("description",))
        duration = self.number(top["duration"], ("duration",), positive=True)
        Ts = self.number(top["Ts"], ("Ts",), positive=True)
        steps = duration / Ts
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise self.fail(("duration",), f"must be a whole number of samples Ts={Ts!r}"
                                          f" (duration/Ts = {steps!r})")
        if round(steps) < 1:
            raise self.fail(("duration",), f"must be at least one sample Ts={Ts!r}, got"
                                          f" {duration!r} s")
        plant = self.plant(top.get("plant", {}), ("plant",))
        x0 = self.vector(top.get("initial_state", [0.0] * 4), ("initial_state",), 4)
        r0 = self.vector(top.get("initial_setpoint", [0.0, 0.0]), ("initial_setpoint",), 2)
        events = self.events(top.get("events", []), duration)
        controllers = self.controllers(top["controllers"])
        windows = self.windows(top["windows"], duration)
        refs: dict[str, str | None] = {}
        for key in ("table2_window", "zoom_window"):
            if key in top and top[key] is not None:
                ref = self.string(top[key], (key,))
                if ref not in windows:
                    raise self.fail((key,), f"{ref!r} is not a window of this scenario"
                                            f" (windows: {', '.join(windows)})")
                refs[key] = ref
            else:
                refs[key] = None
        return Scenario(
            name=name, description=description, duration=duration, Ts=Ts, plant=plant,
            initial_state=(x0[0], x0[1], x0[2], x0[3]), initial_setpoint=(r0[0], r0[1]),
            events=events, controllers=controllers, windows=windows,
            table2_window=refs["table2_window"], zoom_window=refs["zoom_window"],
            source=self.source, lines=dict(self.lines),
        )

    def plant(self, value: object, path: _Path) -> PlantSpec:
        spec = self.mapping(value, path, _PLANT_KEYS)
        pset = self.string(spec.get("parameter_set", "identified"), (*path, "parameter_set"),
                           PARAMETER_SET_NAMES)
        overrides_raw = spec.get("overrides", {})
        if overrides_raw is None:
            overrides_raw = {}
        if not isinstance(overrides_raw, Mapping):
            raise self.fail((*path, "overrides"), "expected a mapping of parameter: value,"
                                                  f" got {_typename(overrides_raw)}")
        overrides: dict[str, float] = {}
        for key, val in overrides_raw.items():
            overrides[str(key)] = self.number(val, (*path, "overrides", str(key)))
        v_min = v_max = None
        if spec.get("v_min") is not None:
            lo = self.vector(spec["v_min"], (*path, "v_min"), 2)
            v_min = (lo[0], lo[1])
        if spec.get("v_max") is not None:
            hi = self.vector(spec["v_max"], (*path, "v_max"), 2)
            v_max = (hi[0], hi[1])
        if v_min is not None and v_max is not None:
            for i, axis in enumerate(("V_mp", "V_my")):
                if not v_min[i] < v_max[i]:
                    raise self.fail((*path, "v_max", i), f"{axis}: v_max ({v_max[i]!r}) must be"
                                                         f" > v_min ({v_min[i]!r})")
        return PlantSpec(parameter_set=pset, overrides=overrides, v_min=v_min, v_max=v_max)

    def events(self, value: object, duration: float) -> tuple[Event, ...]:
        if value is None:
            return ()
        if not isinstance(value, list):
            raise self.fail(("events",), f"expected a list of events, got {_typename(value)}")
        out = []
        for i, raw in enumerate(value):
            path: _Path = ("events", i)
            ev = self.mapping(raw, path, _EVENT_KEYS)
            at = self.number(ev["at"], (*path, "at"), non_negative=True)
            if at >= duration:
                raise self.fail((*path, "at"), f"{at!r} s is at or after the end of the scenario"
                                               f" (duration {duration!r} s)")
            kind = self.string(ev["kind"], (*path, "kind"), EVENT_KINDS)
            axis = self.string(ev["axis"], (*path, "axis"), AXES)
            val = self.number(ev["value"], (*path, "value"))
            dur: float | None = None
            if kind == "disturbance":
                if "duration" not in ev:
                    raise self.fail(path, "a disturbance needs a 'duration' (s)")
                dur = self.number(ev["duration"], (*path, "duration"))
                if dur < 0.0:
                    raise self.fail((*path, "duration"), f"must be >= 0 s, got {dur!r}")
            elif "duration" in ev:
                raise self.fail((*path, "duration"), "only a disturbance has a duration"
                                                     " (a setpoint is held until the next one)")
            out.append(Event(at=at, kind=kind, axis=axis, value=val, duration=dur))
        # Two setpoints on the same axis at the same time would be ambiguous.
        seen: dict[tuple[float, str], int] = {}
        for i, ev in enumerate(out):
            if ev.kind == "setpoint":
                key = (ev.at, ev.axis)
                if key in seen:
                    raise self.fail(("events", i), f"second {ev.axis} setpoint at {ev.at!r} s"
                                                   f" (events[{seen[key]}] is the first)")
                seen[key] = i
        return tuple(sorted(out, key=lambda e: e.at))

    def controllers(self, value: object) -> tuple[ControllerSpec, ...]:
        if not isinstance(value, list) or not value:
            raise self.fail(("controllers",), "expected a non-empty list of controllers")
        out: list[ControllerSpec] = []
        for i, raw in enumerate(value):
            path: _Path = ("controllers", i)
            spec = self.mapping(raw, path, _CONTROLLER_KEYS)
            name = self.name(spec["name"], (*path, "name"))
            if any(c.name == name for c in out):
                raise self.fail((*path, "name"), f"duplicate controller name {name!r}")
            ctype = self.string(spec["type"], (*path, "type"), CONTROLLER_TYPES)
            params = spec.get("params", {})
            if params is None:
                params = {}
            if not isinstance(params, Mapping):
                raise self.fail((*path, "params"), f"expected a mapping, got {_typename(params)}")
            for key in params:
                if not isinstance(key, str):
                    raise self.fail((*path, "params"), f"keys must be strings, got {key!r}")
            label = spec.get("label")
            if label is not None:
                label = self.string(label, (*path, "label"))
            out.append(ControllerSpec(name=name, type=ctype, params=dict(params), label=label))
        return tuple(out)

    def windows(self, value: object, duration: float) -> dict[str, tuple[float, float]]:
        if not isinstance(value, Mapping) or not value:
            raise self.fail(("windows",), "expected a non-empty mapping name: [t0, t1]")
        out: dict[str, tuple[float, float]] = {}
        for key, raw in value.items():
            name = self.name(key, ("windows",))
            path: _Path = ("windows", name)
            t0, t1 = self.vector(raw, path, 2)
            if t0 < 0.0:
                raise self.fail((*path, 0), f"start must be >= 0 s, got {t0!r}")
            if not t1 > t0:
                raise self.fail((*path, 1), f"end ({t1!r} s) must be after start ({t0!r} s)")
            if t1 > duration + 1e-12:
                raise self.fail((*path, 1), f"{t1!r} s is after the end of the scenario"
                                            f" (duration {duration!r} s)")
            out[name] = (t0, t1)
        return out


def _typename(value: object) -> str:
    if value is None:
        return "null"
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a mapping"}.get(type(value), type(value).__name__)


# --------------------------------------------------------------------------- signals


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
        axis = AXES.index(ev.axis)
        k0 = event_index(ev.at, scenario.Ts)
        if ev.kind == "setpoint":
            r[k0:, axis] = ev.value
        else:
            assert ev.duration is not None
            k1 = min(event_index(ev.at + ev.duration, scenario.Ts), n + 1)
            tau[k0:k1, axis] += ev.value
    return t, r, tau
