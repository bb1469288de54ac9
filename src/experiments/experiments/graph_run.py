"""``run.yaml`` of a run recorded from the node graph, from what the graph's nodes say.

The recorder (:mod:`experiments.recorder_node`) reads every node's parameters through
its parameter services; this module, pure, turns them into the ``run.yaml`` that the
in-process runs write (:meth:`experiments.runner.RunResult.run_yaml`: ``format``,
``run``, ``scenario_name``, ``controller_name``, ``semantics``, ``plant``,
``controller``, ``scenario``), so that every analysis command reads a graph run as it
reads an in-process one:

- which node is what: the simulator declares every parameter of
  :data:`heli_sim.node_parameters.DEFAULT_PARAMETERS`; a controller declares parameters
  that only one registered controller type's configuration has
  (:func:`controller_type_of`); a scenario node declares a string ``scenario``;
- ``plant``: :func:`heli_sim.node_parameters.plant_from_parameters` of the simulator's
  parameters, described as :func:`experiments.runner.build_plant` describes a plant;
- ``controller.config``: the configuration class of the registry's type
  (``from_parameters(...).as_dict()``) of the controller's parameters;
- ``scenario``: the scenario the run played, holding this controller only (the one of
  the scenario whose configuration equals the graph's, or the one named), with the
  plant's values and initial state as the simulator has them.

The graph's own record follows: ``graph`` (which node was which, every node's
parameters as last read, what could not be mapped) and ``parameter_changes``, each
change seen after the start as a scenario event would schedule it (``{at, kind:
parameters, node, values}``, ``at`` in s of sim time). ``controller.config`` and
``scenario`` describe the start of the run.
"""

from __future__ import annotations

import array
import dataclasses
import functools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from experiments.runner import RUN_FORMAT, SEMANTICS, build_controller, plain
from experiments.scenario import ControllerSpec, Scenario
from heli_contract.controller import CONTROLLER_TYPES, make_controller

__all__ = [
    "NodeParameters",
    "controller_config",
    "controller_type_of",
    "graph_run_yaml",
    "is_scenario_node",
    "is_simulator",
    "parameter_change",
    "plain_value",
    "plant_description",
]


@dataclass(frozen=True)
class NodeParameters:
    """One node's parameters as read through its services.

    Attributes:
        node: The node's fully qualified name (``/epsac_controller``).
        values: Parameter name -> value (lists for arrays).
    """

    node: str
    values: Mapping[str, Any]


def plain_value(value: Any) -> Any:
    """A parameter value as plain data (arrays of either runtime as lists)."""
    if isinstance(value, array.array | tuple | list):
        return [plain_value(v) for v in value]
    return plain(value)


@functools.cache
def _config_names(type_name: str) -> frozenset[str]:
    """The flat parameter names of a controller type's default configuration."""
    return frozenset(make_controller(type_name, {}).config.as_parameters())


def controller_type_of(names: Iterable[str]) -> str | None:
    """The registered controller type whose configuration alone, of all types, has some of
    ``names`` as parameters; ``None`` if no type or more than one does."""
    names = set(names)
    per_type = {t: _config_names(t) for t in CONTROLLER_TYPES}
    found = []
    for type_name, own in per_type.items():
        others = frozenset().union(*(v for t, v in per_type.items() if t != type_name))
        if names & (own - others):
            found.append(type_name)
    return found[0] if len(found) == 1 else None


def is_simulator(names: Iterable[str]) -> bool:
    """Whether a node with parameters ``names`` is the simulator (it declares every
    parameter of ``heli_sim``'s table)."""
    from heli_sim.node_parameters import DEFAULT_PARAMETERS

    return set(DEFAULT_PARAMETERS) <= set(names)


def is_scenario_node(values: Mapping[str, Any]) -> bool:
    """Whether a node with these parameters plays a scenario (a non-empty string
    ``scenario``)."""
    return isinstance(values.get("scenario"), str) and bool(values["scenario"])


def plant_description(values: Mapping[str, Any]) -> tuple[dict[str, Any], list[float]]:
    """``({"parameter_set", "params", "config"}, initial state)`` of the simulator's
    parameters (the ones of ``heli_sim``'s table; the node's others are ignored).

    Raises:
        FieldError: A value ``heli_sim`` refuses (``.field`` names the parameter).
    """
    from heli_sim.node_parameters import DEFAULT_PARAMETERS, plant_from_parameters

    name, params, config, x0 = plant_from_parameters(
        {k: plain_value(v) for k, v in values.items() if k in DEFAULT_PARAMETERS})
    return ({"parameter_set": name, "params": plain(params.as_dict()),
             "config": plain(dataclasses.asdict(config))}, [float(x) for x in x0])


def controller_config(type_name: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """The full configuration (``config.as_dict()``) that the controller type's
    configuration class builds from a node's parameters (those it knows; a nested
    parameter such as ``model_num.theta.v_mp`` counts by its first part).

    Raises:
        FieldError: A value the configuration refuses.
    """
    default = make_controller(type_name, {}).config
    heads = {name.split(".", 1)[0] for name in default.as_parameters()}
    known = {k: plain_value(v) for k, v in values.items() if k.split(".", 1)[0] in heads}
    config = type(default).from_parameters(known)  # type: ignore[attr-defined]
    return plain(config.as_dict())


def parameter_change(at_s: float, node: str, before: Mapping[str, Any],
                     after: Mapping[str, Any]) -> dict[str, Any] | None:
    """The change from ``before`` to ``after`` as a scheduled-change event (new or
    changed values; a deleted parameter as ``None``), or ``None`` if nothing changed."""
    values = {k: plain_value(v) for k, v in after.items()
              if k not in before or plain_value(before[k]) != plain_value(v)}
    values.update({k: None for k in before if k not in after})
    if not values:
        return None
    return {"at": float(at_s), "kind": "parameters", "node": node,
            "values": dict(sorted(values.items()))}


def _scenario_spec(scenario: Scenario, type_name: str, config: Mapping[str, Any],
                   name: str) -> ControllerSpec | None:
    """The scenario's controller that ran: the one named ``name``, else the one of
    ``type_name`` whose full configuration equals ``config``."""
    if name:
        return next((s for s in scenario.controllers if s.name == name), None)
    for spec in scenario.controllers:
        if spec.type != type_name:
            continue
        try:
            _, full = build_controller(spec, scenario)
        except ValueError:
            continue
        if full == config:
            return spec
    return None


def _limits(scenario: Scenario, config: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario plant's ``v_min``/``v_max`` as the simulator has them: given where the
    scenario gave them or the simulator's differ from ``heli_sim``'s defaults (else left
    unset, as the in-process runs leave them)."""
    from heli_sim.node_parameters import DEFAULT_PARAMETERS

    out = {}
    for key in ("v_min", "v_max"):
        value = [float(v) for v in config[key]]
        if getattr(scenario.plant, key) is not None or value != DEFAULT_PARAMETERS[key]:
            out[key] = tuple(value)
    return out


def graph_run_yaml(run: str, *, sim: NodeParameters | None = None,
                   controller: NodeParameters | None = None, controller_type: str = "",
                   controller_name: str = "", scenario: Scenario | None = None,
                   scenario_node: str | None = None,
                   nodes: Sequence[NodeParameters] = (),
                   changes: Sequence[Mapping[str, Any]] = ()) -> dict[str, Any]:
    """The ``run.yaml`` content of a graph run (see the module docstring).

    Args:
        run: The run's name (the bag directory's).
        sim: The simulator's parameters, if it was found.
        controller: The controller's parameters (at the start of the run), if found.
        controller_type: Its registry type (default: from its parameters).
        controller_name: The run's controller name (default: the scenario's controller
            whose configuration equals the graph's, else the type).
        scenario: The scenario played, if known.
        scenario_node: The node that played it, if one did.
        nodes: Every node's parameters as last read.
        changes: The parameter changes seen after the start.

    A value that cannot be mapped leaves its entry ``None`` and says why in
    ``graph.problems``; nothing raises.
    """
    problems: list[str] = []
    plant: dict[str, Any] | None = None
    x0: list[float] | None = None
    if sim is not None:
        try:
            plant, x0 = plant_description(sim.values)
        except ValueError as err:
            problems.append(f"{sim.node}: plant: {err}")
    ctrl: dict[str, Any] | None = None
    spec: ControllerSpec | None = None
    if controller is not None:
        type_name = controller_type or controller_type_of(controller.values) or ""
        if not type_name:
            problems.append(f"{controller.node}: its parameters are no registered controller"
                            f" type's ({', '.join(CONTROLLER_TYPES)})")
        else:
            try:
                config = controller_config(type_name, controller.values)
            except (ValueError, TypeError) as err:
                problems.append(f"{controller.node}: controller: {err}")
            else:
                spec = _scenario_spec(scenario, type_name, config, controller_name) \
                    if scenario is not None else None
                name = controller_name or (spec.name if spec else type_name)
                ctrl = {"name": name, "type": type_name, "config": config}
    resolved: dict[str, Any] | None = None
    if scenario is not None:
        out = scenario
        if ctrl is not None:
            out = dataclasses.replace(out, controllers=(ControllerSpec(
                name=ctrl["name"], type=ctrl["type"], params=ctrl["config"],
                label=spec.label if spec else None),))
            if ctrl["config"].get("Ts") != scenario.Ts:
                problems.append(f"controller Ts {ctrl['config'].get('Ts')!r} s differs from"
                                f" the scenario's {scenario.Ts!r} s")
        if plant is not None and x0 is not None:
            out = dataclasses.replace(
                out, initial_state=tuple(x0),  # type: ignore[arg-type]
                plant=dataclasses.replace(
                    out.plant, parameter_set=plant["parameter_set"],
                    overrides=dict(plant["params"]), **_limits(out, plant["config"])))
        resolved = plain(out.as_dict())
    return {
        "format": RUN_FORMAT,
        "run": run,
        "scenario_name": scenario.name if scenario is not None else None,
        "controller_name": ctrl["name"] if ctrl is not None else None,
        "semantics": SEMANTICS,
        "plant": plant,
        "controller": ctrl,
        "scenario": resolved,
        "recorded_from": "graph",
        "graph": {
            "simulator": sim.node if sim is not None else None,
            "controller": controller.node if controller is not None else None,
            "scenario_node": scenario_node,
            "nodes": {n.node: {k: plain_value(v) for k, v in sorted(n.values.items())}
                      for n in sorted(nodes, key=lambda n: n.node)},
            "problems": problems,
        },
        "parameter_changes": [dict(c) for c in changes],
    }
