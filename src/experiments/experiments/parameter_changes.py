"""Scheduled parameter changes: a scenario's ``parameters`` events as controller changes.

A ``parameters`` event (:class:`~experiments.scenario.ParameterEvent`) names controller
parameters by the ROS 2 names the controller nodes declare (``config.as_parameters()``:
``strategy``, ``N2``, ``u_max``, ``model_num.theta.v_mp``, ...), so one event drives both
the in-process runner and the graph (``docs/graph.md``, "Scheduled parameter changes"):

- :func:`parameter_value` checks a value against the parameter's ROS 2 type (what a
  parameter service would accept) and gives it that type (an integer for a double
  parameter becomes a float);
- :func:`typed_values` does that for several parameters of one controller;
- :func:`changed_fields` turns parameter values into the configuration fields that
  ``Controller.reconfigure`` takes, validated by the controller's configuration;
- :func:`typed_events` is the load-time check of a scenario's ``parameters`` events
  (each applied, in time order, to a controller built from the scenario, so a refusal
  names the event's field and line);
- :func:`scheduled_changes` lists a controller's changes by sample.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, cast

from experiments.scenario import (
    ControllerSpec,
    FieldPath,
    ParameterEvent,
    Scenario,
    ScenarioError,
)
from heli_contract.controller import Controller, ControllerConfig
from heli_contract.validation import FieldError

__all__ = [
    "FIXED_PARAMETERS",
    "changed_fields",
    "parameter_value",
    "scheduled_changes",
    "typed_events",
    "typed_values",
]

#: Parameters a scheduled change may not set, and why.
FIXED_PARAMETERS: Mapping[str, str] = {
    "Ts": "the sampling time is the scenario's Ts and cannot change during a run",
}

class _ConfigClass(Protocol):
    """A configuration class: built from its ROS 2 parameters (``EpsacConfig``,
    ``LqrConfig``)."""

    def from_parameters(self, params: Mapping[str, Any]) -> ControllerConfig: ...


_KINDS: tuple[tuple[type, str, str], ...] = (
    (bool, "a boolean", "booleans"), (int, "an integer", "integers"),
    (float, "a number", "numbers"), (str, "a string", "strings"))


def _kind(value: object, plural: bool = False) -> str:
    for cls, one, many in _KINDS:
        if type(value) is cls:
            return many if plural else one
    return type(value).__name__


def _scalar(name: str, value: object, like: object) -> Any:
    """``value`` as the type of ``like`` (bool, int, float or str)."""
    if isinstance(like, bool):
        ok = isinstance(value, bool)
    elif isinstance(like, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(like, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if ok:
            return float(value)  # type: ignore[arg-type]
    else:
        ok = isinstance(value, str)
    if not ok:
        raise FieldError(name.split("[", 1)[0], f"{name}: expected {_kind(like)} (the"
                         f" parameter's type), got {value!r}", value)
    return value


def parameter_value(name: str, value: object, current: object) -> Any:
    """``value`` for the parameter ``name`` whose value now is ``current``, in the
    parameter's ROS 2 type (bool, integer, double, string or an array of one of them;
    an integer is accepted for a double and made a float).

    Raises:
        FieldError: Not of the parameter's type (``.field`` is ``name``).
    """
    if isinstance(current, list | tuple):
        if not isinstance(value, list | tuple) or not value:
            like = current[0] if current else 0.0
            raise FieldError(name, f"{name}: expected a list of {_kind(like, True)} (the"
                             f" parameter is an array, now {list(current)!r}), got {value!r}",
                             value)
        like = current[0] if current else value[0]
        return [_scalar(f"{name}[{i}]", item, like) for i, item in enumerate(value)]
    if isinstance(value, list | tuple):
        raise FieldError(name, f"{name}: expected {_kind(current)} (the parameter's type),"
                         f" got a list {list(value)!r}", value)
    return _scalar(name, value, current)


def typed_values(config: ControllerConfig, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` of parameters of a controller configured with ``config``, each in its
    parameter's type (:func:`parameter_value`); a name it has no parameter of is kept as
    it is, for :func:`changed_fields` to refuse by name.

    Raises:
        FieldError: A value not of its parameter's type (``.field`` names it).
    """
    current = config.as_parameters()
    return {name: parameter_value(name, value, current[name]) if name in current else value
            for name, value in values.items()}


def changed_fields(config: ControllerConfig, values: Mapping[str, Any]) -> dict[str, Any]:
    """The configuration fields (``reconfigure`` keyword arguments) that setting the
    parameters ``values`` on a controller configured with ``config`` changes.

    The configuration is rebuilt from its parameters with ``values`` applied (its
    ``from_parameters``), so every value is checked as the controller node would.

    Raises:
        FieldError: An unknown or fixed parameter (``.field`` names it), or a value the
            configuration refuses (``.field`` names the configuration field).
    """
    current = config.as_parameters()
    for name, value in values.items():
        if name in FIXED_PARAMETERS:
            raise FieldError(name, f"{name}: {FIXED_PARAMETERS[name]}", value)
        if name not in current:
            close = difflib.get_close_matches(name, sorted(current), n=1)
            hint = f"did you mean {close[0]!r}?" if close else \
                f"its parameters: {', '.join(current)}"
            raise FieldError(name, f"{name}: unknown parameter ({hint})", value)
    new = cast(_ConfigClass, type(config)).from_parameters({**current, **values})
    before, after = config.as_dict(), new.as_dict()
    return {name: value for name, value in after.items() if value != before.get(name)}


def scheduled_changes(scenario: Scenario, controller: str) -> dict[int, Mapping[str, Any]]:
    """``{k: values}``: the parameters to set on the controller named ``controller`` before
    it computes sample ``k = at/Ts`` (at most one event per controller and sample: the
    validator refuses two)."""
    out: dict[int, Mapping[str, Any]] = {}
    for event in scenario.events:
        if isinstance(event, ParameterEvent) and event.applies_to(controller):
            out[round(event.at / scenario.Ts)] = event.values
    return out


def _key_of(field: str | None, values: Mapping[str, Any]) -> str | None:
    """The key of ``values`` a configuration's refusal of ``field`` is about."""
    if field is None:
        return None
    if field in values:
        return field
    for key in values:
        if key.split(".", 1)[0] == field:
            return key
    return None


def typed_events(
    scenario: Scenario,
    indexed: Sequence[tuple[int, ParameterEvent]],
    build: Callable[[ControllerSpec], Controller],
    paths: Mapping[tuple[int, str], FieldPath],
) -> Scenario:
    """``scenario`` with its ``parameters`` events checked and their values in their
    parameters' types.

    ``indexed`` holds each ``parameters`` event with its index in the file; ``build``
    builds a controller of the scenario (raising the usual refusal of its ``params``);
    ``paths[(index, name)]`` is the document path of value ``name`` of event ``index``
    (for its line). Each controller an event is meant for is built, and the events are
    applied to it in time order with ``reconfigure``, as the runner applies them.

    Raises:
        ScenarioError: A value the controller's node would refuse (wrong type, unknown
            parameter) or its configuration refuses, naming ``events[i].values.NAME``,
            the controller and the line; an event meant for controllers whose
            parameters have different types.
    """
    typed: dict[int, dict[str, Any]] = {}
    order = sorted(indexed, key=lambda item: (item[1].at, item[0]))
    for spec in scenario.controllers:
        mine = [(i, ev) for i, ev in order if ev.applies_to(spec.name)]
        if not mine:
            continue
        controller = build(spec)
        for i, event in mine:
            values: dict[str, Any] = {}
            try:
                values = typed_values(controller.config, event.values)
                fields = changed_fields(controller.config, values)
                controller.reconfigure(**fields)
            except (FieldError, TypeError, ValueError) as err:
                raise _refusal(scenario, i, event, spec, err, paths) from None
            if i in typed and typed[i] != values:
                raise ScenarioError(
                    scenario.source, f"events[{i}].values",
                    f"the values have different parameter types for the controllers it is"
                    f" meant for ({spec.name} and another): give each its own event",
                    scenario.line_of("events", i, "values"))
            typed[i] = values
    events = tuple(
        dataclasses.replace(ev, values=typed.get(_index(indexed, ev), dict(ev.values)))
        if isinstance(ev, ParameterEvent) else ev
        for ev in scenario.events)
    return dataclasses.replace(scenario, events=events)


def _index(indexed: Sequence[tuple[int, ParameterEvent]], event: ParameterEvent) -> int:
    for i, ev in indexed:
        if ev is event:
            return i
    raise LookupError("event not among the indexed ones")  # the caller's invariant


def _refusal(scenario: Scenario, index: int, event: ParameterEvent, spec: ControllerSpec,
             err: Exception, paths: Mapping[tuple[int, str], FieldPath]) -> ScenarioError:
    field = err.field if isinstance(err, FieldError) else None
    key = _key_of(field, event.values)
    where = f"events[{index}].values" + (f".{key}" if key else "")
    path = paths.get((index, key), ("events", index, "values")) if key else (
        "events", index, "values")
    hint = ""
    if event.controllers is None and len(scenario.controllers) > 1 and \
            "unknown parameter" in str(err):
        hint = (f"; if the change is not meant for {spec.name}, name the controllers it is"
                " for (controllers: [...])")
    value = err.value if isinstance(err, FieldError) else None
    return ScenarioError(scenario.source, where, f"{spec.name} ({spec.type}): {err}{hint}",
                         scenario.line_of(*path), value)
