"""``--controller SPEC``: the controller that replaces a recorded run's in ``heli-experiments
counterfactual`` and ``rerun``, and the recorded scenario with it in place.

The grammar (``docs/experiments.md``, "What if: counterfactual and rerun")::

    SPEC  = BASE [":" NAME "=" VALUE {"," NAME "=" VALUE}]
    BASE  = FILE.yaml           a controller file: one entry {name, type[, params][, label]}
                                as in a scenario's ``controllers`` list
          | RECORDED            the recorded run's controller (its name), full configuration
          | TYPE                ``epsac`` or ``lqr``: that type's defaults
          | SCENARIO/CONTROLLER a controller of a scenario (a shipped scenario's name, a
                                scenario file or a bag directory), e.g.
                                ``exp2_constrained/selfish-constrained``

tried in that order. ``NAME=VALUE`` set the controller's ROS 2 parameters, by the names
its node declares (``config.as_parameters()``: ``strategy``, ``N2``,
``model_num.theta.v_mp``; the names a scenario's ``parameters`` events use), in their
parameters' types (:func:`~experiments.parameter_changes.parameter_value`). A ``VALUE`` is
``true``/``false``, an integer, a number (``1e-3``, ``inf``), a list ``[v, v, ...]`` or a
string (quotes optional). The controller always runs at the recorded run's ``Ts``.

A refusal is a :class:`ControllerChoiceError`, one line that begins
``--controller SPEC:`` and names the field or parameter.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from experiments.parameter_changes import changed_fields, typed_values
from experiments.runner import plain
from experiments.scenario import ControllerSpec, Scenario, ScenarioError
from experiments.scenario_file import (
    is_name,
    load_controller_file,
    resolve_scenario,
    scenario_from_mapping,
    shipped_scenarios,
)
from heli_contract.controller import CONTROLLER_TYPES, make_controller
from heli_contract.validation import FieldError

__all__ = [
    "ControllerChoiceError",
    "choose_controller",
    "parse_value",
    "split_spec",
    "with_controller",
]

_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")
_TRUE, _FALSE = ("true", "True", "TRUE"), ("false", "False", "FALSE")


class ControllerChoiceError(FieldError):
    """A refused ``--controller SPEC`` (or ``--name``): the message is the one-line reason,
    ``--controller SPEC: FIELD: REASON``; :attr:`field` names the field or parameter."""


def _refuse(text: str, reason: str, field: str = "", value: object = None
            ) -> ControllerChoiceError:
    return ControllerChoiceError(field, f"--controller {text}: {reason}", value)


def _split_top(text: str) -> list[str]:
    """``text`` split at the commas outside brackets.

    Raises:
        ValueError: The brackets do not pair up.
    """
    parts, depth, start = [], 0, 0
    for i, char in enumerate(text):
        if char == "[":
            depth += 1
        elif char == "]":
            depth -= 1
            if depth < 0:
                raise ValueError("a ']' without its '['")
        elif char == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    if depth:
        raise ValueError("a '[' without its ']'")
    parts.append(text[start:])
    return parts


def split_spec(text: str) -> tuple[str, list[tuple[str, str]]]:
    """``SPEC`` as its base and its ``(NAME, VALUE)`` texts, in order.

    Raises:
        ControllerChoiceError: No base, an assignment without ``=`` or with an empty name,
            a parameter given twice, unpaired brackets.
    """
    base, sep, rest = text.partition(":")
    base = base.strip()
    if not base:
        raise _refuse(text, "expected BASE[:NAME=VALUE,...] (BASE: a controller file, the"
                            " recorded controller, a controller type or SCENARIO/CONTROLLER)")
    if not sep:
        return base, []
    try:
        items = _split_top(rest)
    except ValueError as err:
        raise _refuse(text, f"parameters: {err}") from None
    pairs: list[tuple[str, str]] = []
    for item in items:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise _refuse(text, f"{item.strip() or '(empty)'}: expected NAME=VALUE (a ROS 2"
                                " parameter of the controller, e.g. strategy=selfish)",
                          name)
        if any(name == seen for seen, _ in pairs):
            raise _refuse(text, f"{name}: given twice", name)
        pairs.append((name, value.strip()))
    return base, pairs


def _scalar(text: str) -> Any:
    text = text.strip()
    if not text:
        raise ValueError("an empty value")
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if text.startswith("[") or text.endswith("]"):
        raise ValueError(f"{text!r}: a list inside a list (parameters are flat)")
    return text


def parse_value(text: str) -> Any:
    """A parameter value as typed on the command line: ``true``/``false``, an integer, a
    number, a list ``[v, v, ...]`` of those, or a string (quotes optional).

    Raises:
        ValueError: An empty value, a nested list, unpaired brackets.
    """
    text = text.strip()
    if text.startswith("["):
        if not text.endswith("]"):
            raise ValueError(f"{text!r}: a list ends with ']'")
        inner = text[1:-1].strip()
        return [_scalar(item) for item in _split_top(inner)] if inner else []
    return _scalar(text)


def _suffix(pairs: list[tuple[str, str]]) -> str:
    """The default name's part for the parameters set: ``_strategy-selfish_N2-20-20``."""
    return "".join(f"_{name}-" + _UNSAFE.sub("-", value.strip("[] ")) for name, value in pairs)


def _shipped_hint(name: str) -> str:
    """``; did you mean SCENARIO/NAME?`` when ``name`` is a controller of shipped scenarios."""
    found = []
    for scenario_name, path in shipped_scenarios().items():
        try:
            scenario = resolve_scenario(path)
        except ScenarioError:
            continue
        if any(c.name == name for c in scenario.controllers):
            found.append(f"{scenario_name}/{name}")
    return f"; did you mean {' or '.join(found)}?" if found else ""


def _base_spec(text: str, base: str, recorded: ControllerSpec | None) -> ControllerSpec:
    """The controller ``BASE`` names (its ``params`` as given there)."""
    path = Path(base)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise _refuse(text, f"{base}: no such controller file", "", base)
        try:
            return load_controller_file(path)
        except ScenarioError as err:
            raise _refuse(text, str(err), err.field, err.value) from None
    if recorded is not None and base == recorded.name:
        return recorded
    if base in CONTROLLER_TYPES:
        return ControllerSpec(name=base, type=base, params={})
    if "/" in base:
        where, _, name = base.rpartition("/")
        try:
            scenario = resolve_scenario(where)
        except ScenarioError as err:
            raise _refuse(text, f"{where}: not a scenario: {err}") from None
        try:
            return scenario.controller(name)
        except KeyError:
            known = ", ".join(c.name for c in scenario.controllers)
            raise _refuse(text, f"{name}: not a controller of {where} (has: {known})",
                          "name", name) from None
    own = f"the recorded controller ({recorded.name}), " if recorded is not None else ""
    raise _refuse(text, f"{base}: not {own}a controller type ({', '.join(CONTROLLER_TYPES)}),"
                        " SCENARIO/CONTROLLER or a controller file (.yaml)"
                        f"{_shipped_hint(base)}", "name", base)


def choose_controller(text: str, *, Ts: float, recorded: ControllerSpec | None = None,
                      name: str | None = None) -> ControllerSpec:
    """The controller of ``--controller text``, with its full configuration as ``params``
    (``config.as_dict()``, ``Ts`` the recorded run's).

    Args:
        text: The ``SPEC`` (module docstring).
        Ts: The recorded run's sampling time, s.
        recorded: The recorded run's controller (what ``RECORDED`` names), if known.
        name: ``--name``: the controller's name (default: the base's, with the parameters
            set appended, ``epsac_strategy-selfish``).

    Raises:
        ControllerChoiceError: Naming the field or parameter refused, and why.
    """
    base, pairs = split_spec(text)
    spec = _base_spec(text, base, recorded)
    fields = dict(spec.params)
    if "Ts" in fields and fields["Ts"] != Ts:
        raise _refuse(text, f"Ts: {fields['Ts']!r} s differs from the recorded run's"
                            f" Ts={Ts!r} s (the controller runs at the bag's samples)",
                      "Ts", fields["Ts"])
    fields["Ts"] = Ts
    try:
        controller = make_controller(spec.type, fields)
    except (TypeError, ValueError) as err:
        raise _refuse(text, f"{spec.name} ({spec.type}): {err}",
                      getattr(err, "field", ""), getattr(err, "value", None)) from None
    if pairs:
        values: dict[str, Any] = {}
        for key, raw in pairs:
            try:
                values[key] = parse_value(raw)
            except ValueError as err:
                raise _refuse(text, f"{key}: {err}", key, raw) from None
        try:
            changed = changed_fields(controller.config,
                                     typed_values(controller.config, values))
            controller = make_controller(spec.type, {**controller.config.as_dict(), **changed})
        except (TypeError, ValueError) as err:
            raise _refuse(text, f"{spec.name} ({spec.type}): {err}",
                          getattr(err, "field", ""), getattr(err, "value", None)) from None
    chosen = name if name is not None else spec.name + _suffix(pairs)
    if not is_name(chosen):
        raise ControllerChoiceError("name", f"--name {chosen}: not a valid controller name"
                                    " (letters, digits, '_', '-', '.'; no leading punctuation)",
                                    chosen)
    return ControllerSpec(name=chosen, type=spec.type, params=plain(controller.config.as_dict()),
                          label=None if pairs else spec.label)


def with_controller(scenario: Scenario, spec: ControllerSpec, text: str, *,
                    parameter_changes: bool = True, description: str | None = None) -> Scenario:
    """``scenario`` (a recorded run's) with ``spec`` as its one controller, validated again.

    Its scheduled parameter changes stay, now meant for ``spec`` (refused when ``spec``
    would refuse them), unless ``parameter_changes`` is false; ``description`` replaces
    the scenario's description.

    Raises:
        ControllerChoiceError: A scheduled change ``spec`` refuses (naming the event's
            field), with the hint to leave the changes out.
    """
    doc: dict[str, Any] = scenario.as_dict()
    doc["controllers"] = [spec.as_dict()]
    if not parameter_changes:
        doc["events"] = [ev for ev in doc["events"] if ev.get("kind") != "parameters"]
    if description is not None:
        doc["description"] = description
    try:
        return scenario_from_mapping(doc, source=scenario.source)
    except ScenarioError as err:
        if err.field.startswith("events"):
            reason = (f"the recorded run's scheduled parameter changes do not apply: {err}"
                      " (--no-parameter-changes leaves them out)")
        else:
            reason = f"the recorded scenario with this controller is refused: {err}"
        raise _refuse(text, reason, err.field, err.value) from None

