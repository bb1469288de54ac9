"""Scenario files: reading them, validating them with line numbers, finding shipped ones.

A scenario file is YAML (read with the bounded loader of :mod:`heli_contract.bounded_yaml`,
``yaml.safe_load`` within size, depth and alias-expansion limits; every key in
``docs/experiments.md``). Validation runs before anything else and refuses, with the
file, the field and the line, any unknown key, wrong type, event at or after the end,
negative duration, unknown window and so on. A refused file yields no
:class:`~experiments.scenario.Scenario` at all: nothing is half-applied.

:func:`resolve_scenario` finds a scenario by what a user types: a file, a shipped
scenario's name (``src/experiments/config/scenarios/``), or a bag directory whose
``run.yaml`` repeats that run.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from experiments.parameter_changes import typed_events
from experiments.paths import scenario_hint
from experiments.scenario import (
    AXES,
    CONTROLLER_TYPES,
    EVENT_KINDS,
    PARAMETER_SET_NAMES,
    ControllerSpec,
    Event,
    FieldPath,
    ParameterEvent,
    PlantSpec,
    Scenario,
    ScenarioError,
    line_of,
)
from heli_contract.bounded_yaml import compose_yaml, load_yaml, read_yaml_file

__all__ = [
    "is_name",
    "load_controller_file",
    "load_scenario",
    "parse_scenario",
    "resolve_scenario",
    "scenario_dir",
    "scenario_from_mapping",
    "shipped_scenarios",
]

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def is_name(text: str) -> bool:
    """Whether ``text`` is a valid scenario, controller or window name (letters, digits,
    ``_``, ``-``, ``.``; no leading punctuation)."""
    return bool(_NAME_RE.match(text))


def _line_map(text: str) -> dict[FieldPath, int]:
    """Map each key/item path of a YAML document to its 1-based line (from ``yaml.compose``)."""
    lines: dict[FieldPath, int] = {}
    try:
        root = compose_yaml(text)
    except yaml.YAMLError:
        return lines

    def walk(node: yaml.Node, path: FieldPath) -> None:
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


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate the scenario file at ``path``.

    Raises:
        ScenarioError: The file cannot be read, is not YAML, or fails validation.
    """
    p = Path(path)
    return parse_scenario(_read_text(p), source=str(p))


def _read_text(path: Path) -> str:
    try:
        return read_yaml_file(path)
    except OSError as err:
        raise ScenarioError(str(path), "", f"cannot read file: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise ScenarioError(str(path), "", f"not UTF-8 text: {err}") from None
    except yaml.YAMLError as err:  # too long
        raise ScenarioError(str(path), "", f"refused: {err}") from None


def _yaml_document(text: str, source: str) -> object:
    try:
        return load_yaml(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        problem = " ".join(str(getattr(err, "problem", None) or err).split())
        line = mark.line + 1 if mark is not None else None
        raise ScenarioError(source, "", f"not valid YAML: {problem}", line) from None


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Validate the scenario YAML ``text`` (``source`` names it in errors)."""
    data = _yaml_document(text, source)
    return scenario_from_mapping(data, source=source, lines=_line_map(text))


def scenario_from_mapping(
    data: object, source: str = "<mapping>", lines: Mapping[FieldPath, int] | None = None
) -> Scenario:
    """Validate already-loaded scenario data (e.g. the ``scenario`` entry of a ``run.yaml``)."""
    return _Validator(source, lines or {}).scenario(data)


def load_controller_file(path: str | Path) -> ControllerSpec:
    """Read and validate a controller file: one mapping ``{name, type[, params][, label]}``,
    as an entry of a scenario's ``controllers`` list (``params`` are configuration fields,
    checked when the controller is built).

    Raises:
        ScenarioError: The file cannot be read, is not YAML, or is no controller entry
            (a scenario file is refused with the hint to name one of its controllers).
    """
    p = Path(path)
    text = _read_text(p)
    data = _yaml_document(text, str(p))
    if isinstance(data, Mapping) and "controllers" in data and "type" not in data:
        listed = data["controllers"] if isinstance(data["controllers"], list) else []
        names = [c.get("name") for c in listed if isinstance(c, Mapping)]
        raise ScenarioError(str(p), "", "a scenario file, not a controller entry; name one of"
                            f" its controllers as {p}/NAME (has: {', '.join(map(str, names))})")
    return _Validator(str(p), _line_map(text)).controller(data, ())


_TOP_KEYS = {
    "name": True, "description": False, "duration": True, "Ts": True, "plant": False,
    "initial_state": False, "initial_setpoint": False, "events": False,
    "controllers": True, "windows": True, "table2_window": False, "zoom_window": False,
}
_PLANT_KEYS = {"parameter_set": False, "overrides": False, "v_min": False, "v_max": False}
_EVENT_KEYS = {"at": True, "kind": True, "axis": True, "value": True, "duration": False}
_PARAMETER_EVENT_KEYS = {"at": True, "kind": True, "values": True, "controllers": False}
_CONTROLLER_KEYS = {"name": True, "type": True, "params": False, "label": False}


def _fmt(path: FieldPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


class _Validator:
    def __init__(self, source: str, lines: Mapping[FieldPath, int]):
        self.source = source
        self.lines = lines
        #: Document path of each value of a ``parameters`` event: (event, name) -> path.
        self.value_paths: dict[tuple[int, str], FieldPath] = {}

    def fail(self, path: FieldPath, reason: str, value: object = None) -> ScenarioError:
        return ScenarioError(self.source, _fmt(path), reason, line_of(self.lines, path), value)

    # -- primitive checks
    def mapping(self, value: object, path: FieldPath,
                keys: Mapping[str, bool]) -> Mapping[str, Any]:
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

    def number(self, value: object, path: FieldPath, *, positive: bool = False,
               non_negative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"expected a number, got {_typename(value)} ({value!r})", value)
        try:
            number = float(value)
        except OverflowError:  # an integer beyond float's range
            raise self.fail(path, "must be finite, got an integer too large for a float",
                            value) from None
        if not math.isfinite(number):
            raise self.fail(path, f"must be finite, got {number!r}", value)
        if positive and not number > 0.0:
            raise self.fail(path, f"must be > 0, got {number!r}", value)
        if non_negative and not number >= 0.0:
            raise self.fail(path, f"must be >= 0, got {number!r}", value)
        return number

    def string(self, value: object, path: FieldPath, choices: Sequence[str] | None = None) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"expected a string, got {_typename(value)} ({value!r})", value)
        if choices is not None and value not in choices:
            raise self.fail(path, f"{value!r} is not one of: {', '.join(choices)}", value)
        return value

    def vector(self, value: object, path: FieldPath, n: int) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(path, f"expected a list of {n} numbers, got {_typename(value)}",
                            value)
        if len(value) != n:
            raise self.fail(path, f"expected {n} numbers, got {len(value)}", value)
        return tuple(self.number(v, (*path, i)) for i, v in enumerate(value))

    def name(self, value: object, path: FieldPath) -> str:
        text = self.string(value, path)
        if not _NAME_RE.match(text):
            raise self.fail(path, f"{text!r} is not a valid name (letters, digits, '_', '-', '.';"
                                  " no leading punctuation)", value)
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
        indexed = self.events(top.get("events", []), duration, Ts)
        controllers = self.controllers(top["controllers"])
        self.targets(indexed, controllers)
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
        scenario = Scenario(
            name=name, description=description, duration=duration, Ts=Ts, plant=plant,
            initial_state=(x0[0], x0[1], x0[2], x0[3]), initial_setpoint=(r0[0], r0[1]),
            events=tuple(sorted((ev for _, ev in indexed), key=lambda e: e.at)),
            controllers=controllers, windows=windows,
            table2_window=refs["table2_window"], zoom_window=refs["zoom_window"],
            source=self.source, lines=dict(self.lines),
        )
        changes = [(i, ev) for i, ev in indexed if isinstance(ev, ParameterEvent)]
        if not changes:
            return scenario
        from experiments.runner import build_controller  # builds the controllers to check

        return typed_events(scenario, changes, lambda spec: build_controller(spec, scenario)[0],
                            self.value_paths)

    def plant(self, value: object, path: FieldPath) -> PlantSpec:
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

    def events(self, value: object, duration: float,
               Ts: float) -> list[tuple[int, Event | ParameterEvent]]:
        """The events with their index in the file, in the file's order."""
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(("events",), f"expected a list of events, got {_typename(value)}")
        out: list[tuple[int, Event | ParameterEvent]] = []
        for i, raw in enumerate(value):
            path: FieldPath = ("events", i)
            is_change = isinstance(raw, Mapping) and raw.get("kind") == "parameters"
            ev = self.mapping(raw, path, _PARAMETER_EVENT_KEYS if is_change else _EVENT_KEYS)
            at = self.number(ev["at"], (*path, "at"), non_negative=True)
            if at >= duration:
                raise self.fail((*path, "at"), f"{at!r} s is at or after the end of the scenario"
                                               f" (duration {duration!r} s)")
            kind = self.string(ev["kind"], (*path, "kind"), EVENT_KINDS)
            if kind == "parameters":
                out.append((i, self.parameter_event(ev, path, at, Ts)))
                continue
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
            out.append((i, Event(at=at, kind=kind, axis=axis, value=val, duration=dur)))
        # Two setpoints on the same axis at the same time would be ambiguous.
        seen: dict[tuple[float, str], int] = {}
        for i, event in out:
            if isinstance(event, Event) and event.kind == "setpoint":
                key = (event.at, event.axis)
                if key in seen:
                    raise self.fail(("events", i), f"second {event.axis} setpoint at"
                                                   f" {event.at!r} s (events[{seen[key]}] is"
                                                   " the first)")
                seen[key] = i
        return out

    def parameter_event(self, ev: Mapping[str, Any], path: FieldPath, at: float,
                        Ts: float) -> ParameterEvent:
        """A ``parameters`` event: on a sample; ``values`` a non-empty mapping of parameter
        names (nested mappings flatten to dotted names, as in a ROS 2 parameter file)."""
        steps = at / Ts
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise self.fail((*path, "at"), f"a parameter change takes effect at a sample:"
                                           f" {at!r} s is not a multiple of Ts={Ts!r} s", at)
        raw = ev["values"]
        if not isinstance(raw, Mapping) or not raw:
            raise self.fail((*path, "values"), "expected a non-empty mapping of parameter:"
                                               f" value, got {_typename(raw)}", raw)
        values: dict[str, Any] = {}
        index = path[-1]
        assert isinstance(index, int)

        def flatten(mapping: Mapping[Any, Any], prefix: str, at_path: FieldPath) -> None:
            for key, value in mapping.items():
                if not isinstance(key, str) or not key:
                    raise self.fail(at_path, f"parameter names must be strings, got {key!r}")
                name = f"{prefix}.{key}" if prefix else key
                key_path: FieldPath = (*at_path, key)
                if isinstance(value, Mapping):
                    flatten(value, name, key_path)
                    continue
                if value is None or (isinstance(value, list) and any(
                        isinstance(v, list | Mapping) or v is None for v in value)):
                    raise self.fail(key_path, "expected a parameter value (a boolean, number,"
                                              f" string or a list of one of them), got {value!r}",
                                    value)
                values[name] = value
                self.value_paths[(index, name)] = key_path

        flatten(raw, "", (*path, "values"))
        controllers: tuple[str, ...] | None = None
        if "controllers" in ev:
            names = ev["controllers"]
            if not isinstance(names, list) or not names:
                raise self.fail((*path, "controllers"), "expected a non-empty list of the"
                                                        " scenario's controller names", names)
            for j, name in enumerate(names):
                self.string(name, (*path, "controllers", j))
                if name in names[:j]:
                    raise self.fail((*path, "controllers", j), f"{name!r} listed twice", name)
            controllers = tuple(names)
        return ParameterEvent(at=at, values=values, controllers=controllers)

    def targets(self, indexed: Sequence[tuple[int, Event | ParameterEvent]],
                controllers: Sequence[ControllerSpec]) -> None:
        """Each ``parameters`` event names controllers of the scenario, and no controller
        has two changes at one time."""
        known = [c.name for c in controllers]
        seen: dict[tuple[float, str], int] = {}
        for i, event in indexed:
            if not isinstance(event, ParameterEvent):
                continue
            for j, name in enumerate(event.controllers or ()):
                if name not in known:
                    raise self.fail(("events", i, "controllers", j),
                                    f"{name!r} is not a controller of this scenario"
                                    f" (controllers: {', '.join(known)})", name)
            for name in known:
                if event.applies_to(name):
                    if (event.at, name) in seen:
                        raise self.fail(("events", i), f"second parameters event at"
                                                       f" {event.at!r} s for {name}"
                                                       f" (events[{seen[(event.at, name)]}] is"
                                                       " the first): merge their values")
                    seen[(event.at, name)] = i

    def controllers(self, value: object) -> tuple[ControllerSpec, ...]:
        if not isinstance(value, list) or not value:
            raise self.fail(("controllers",), "expected a non-empty list of controllers")
        out: list[ControllerSpec] = []
        for i, raw in enumerate(value):
            spec = self.controller(raw, ("controllers", i))
            if any(c.name == spec.name for c in out):
                raise self.fail(("controllers", i, "name"),
                                f"duplicate controller name {spec.name!r}")
            out.append(spec)
        return tuple(out)

    def controller(self, value: object, path: FieldPath) -> ControllerSpec:
        """One controller entry ``{name, type[, params][, label]}``."""
        spec = self.mapping(value, path, _CONTROLLER_KEYS)
        name = self.name(spec["name"], (*path, "name"))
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
        return ControllerSpec(name=name, type=ctype, params=dict(params), label=label)

    def windows(self, value: object, duration: float) -> dict[str, tuple[float, float]]:
        if not isinstance(value, Mapping) or not value:
            raise self.fail(("windows",), "expected a non-empty mapping name: [t0, t1]")
        out: dict[str, tuple[float, float]] = {}
        for key, raw in value.items():
            name = self.name(key, ("windows",))
            path: FieldPath = ("windows", name)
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


# --------------------------------------------------------------------------- finding


def scenario_dir() -> Path:
    """Directory of the shipped scenario files (source tree or installed share/)."""
    here = Path(__file__).resolve().parent.parent / "config" / "scenarios"
    if here.is_dir():
        return here
    installed = Path(sys.prefix) / "share" / "experiments" / "config" / "scenarios"
    if installed.is_dir():
        return installed
    try:  # a colcon/ament install
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("experiments")) / "config" / "scenarios"
    except Exception:
        return here


def shipped_scenarios() -> dict[str, Path]:
    """Shipped scenario names and files."""
    return {p.stem: p for p in sorted(scenario_dir().glob("*.yaml"))}


def resolve_scenario(arg: str | Path) -> Scenario:
    """A scenario from a file, a shipped scenario's name, or a bag directory / its
    ``run.yaml`` (which repeats that run).

    Raises:
        ScenarioError: Not found, or refused by the validator.
    """
    path = Path(arg)
    if path.is_dir() and (path / "run.yaml").is_file():
        path = path / "run.yaml"
    if path.is_file() and path.name == "run.yaml":
        try:
            info = load_yaml(read_yaml_file(path))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
            raise ScenarioError(str(path), "", "cannot read run.yaml: "
                                + " ".join(str(err).split())) from None
        if not isinstance(info, dict) or "scenario" not in info:
            raise ScenarioError(str(path), "scenario", "run.yaml has no 'scenario' entry")
        return scenario_from_mapping(info["scenario"], source=f"{path}#scenario")
    shipped = shipped_scenarios()
    hint = scenario_hint(path)  # a directory or a bag's file: which, and what would do
    if path.is_file() and hint is None:
        return load_scenario(path)
    if str(arg) in shipped and not path.is_file():
        return load_scenario(shipped[str(arg)])
    if hint is not None:
        raise ScenarioError(str(arg), "", hint)
    raise ScenarioError(str(arg), "", "no such scenario file, bag directory or shipped scenario"
                                      f" (shipped: {', '.join(shipped)})")
