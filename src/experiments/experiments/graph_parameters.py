"""The node parameters that make the graph run one controller of a scenario as the
in-process runner does (``docs/graph.md``, "Running the whole loop").

:func:`loop_parameters` gives, for each node of the loop, the ROS 2 parameters that
reproduce :func:`experiments.runner.run_controller`'s run of a scenario's controller:

- ``heli_sim``: the scenario's plant (``parameter_set``, ``Ts``, ``initial_state`` and the
  voltage limits it sets), as :func:`experiments.runner.build_plant` builds it;
- the controller node (``epsac`` or ``lqr``, by the controller's type): the controller's
  configuration as :func:`experiments.runner.build_controller` resolves it, as the
  parameters the node declares (``config.as_parameters()``: ``Ts`` and every value that
  differs from the node's default);
- ``scenario_node``: the scenario, the controller's name;

and ``mode`` and ``use_sim_time`` for each. :func:`parameter_file_text` writes them as a
ROS 2 parameter file with one section per node (``--params-file``), which the composition
executable ``heli_loop`` reads before the command line's own ``-p NODE:NAME:=VALUE``
(later ones win). Pure: no middleware, no clock.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import yaml

from experiments.runner import build_controller, plain
from experiments.scenario import Scenario, ScenarioError
from experiments.scenario_file import resolve_scenario
from experiments.scenario_node_parameters import CONTROLLER_NODE_NAMES
from heli_contract.controller import make_controller
from heli_contract.validation import FieldError

__all__ = ["MODES", "SCENARIO_NODE_NAME", "SIM_NODE_NAME", "loop_parameters",
           "parameter_file_text", "plant_parameters"]

#: Default node names of the simulator and scenario nodes (their classes' ``NODE_NAME``).
SIM_NODE_NAME = "heli_sim"
SCENARIO_NODE_NAME = "scenario_node"
#: The loop's modes (every node of the loop has the ``mode`` parameter).
MODES = ("lockstep", "realtime")


def plant_parameters(scenario: Scenario) -> dict[str, Any]:
    """``heli_sim_node``'s plant parameters for the scenario's plant (eqs 13-14).

    Raises:
        ScenarioError: The plant overrides a value of its parameter set, which the
            simulator node has no parameter for (``plant.overrides``).
    """
    from heli_sim import parameter_set
    from heli_sim.node_parameters import plant_from_parameters

    spec = scenario.plant
    if spec.overrides:
        try:
            named = parameter_set(spec.parameter_set).as_dict()
        except (KeyError, ValueError) as err:
            raise ScenarioError(scenario.source, "plant.parameter_set", str(err)) from None
        changed = sorted(k for k, v in spec.overrides.items() if named.get(k) != v)
        if changed:
            raise ScenarioError(
                scenario.source, "plant.overrides",
                f"heli_sim_node has no parameter for overriding {', '.join(changed)} of the "
                f"'{spec.parameter_set}' set: the graph cannot run this plant (run it in "
                "process)", scenario.line_of("plant", "overrides"))
    params: dict[str, Any] = {"parameter_set": spec.parameter_set, "Ts": float(scenario.Ts),
                              "initial_state": [float(x) for x in scenario.initial_state]}
    for name, limit in (("v_min", spec.v_min), ("v_max", spec.v_max)):
        if limit is not None:
            params[name] = [float(v) for v in limit]
    try:
        plant_from_parameters(params)
    except FieldError as err:
        raise ScenarioError(scenario.source, f"plant ({err.field})", str(err),
                            scenario.line_of("plant"), err.value) from None
    return params


def _controller_parameters(scenario: Scenario, name: str) -> tuple[str, dict[str, Any]]:
    """The controller node's name and the parameters of the controller ``name``."""
    spec = scenario.controller(name)
    controller, _ = build_controller(spec, scenario)
    values = plain(controller.config.as_parameters())
    defaults = plain(make_controller(spec.type, {}).config.as_parameters())
    params = {k: v for k, v in values.items() if k == "Ts" or v != defaults.get(k)}
    return CONTROLLER_NODE_NAMES.get(spec.type, spec.type), params


def loop_parameters(scenario_ref: str, controller: str = "",
                    mode: str = "lockstep") -> dict[str, dict[str, Any]]:
    """``{node name: {parameter: value}}`` for the simulator, the controller node and the
    scenario node running ``controller`` of the scenario ``scenario_ref`` (a shipped
    name or a file, as ``scenario_node``'s ``scenario`` takes it; ``controller`` empty:
    the scenario's first) in ``mode``.

    Raises:
        ScenarioError: The scenario cannot be read, has no such controller, or the graph
            cannot run its plant or controller (the message names the field).
    """
    if mode not in MODES:
        raise ScenarioError("<arguments>", "mode",
                            f"must be one of {', '.join(MODES)}, got {mode!r}", value=mode)
    scenario = resolve_scenario(scenario_ref)
    names = [c.name for c in scenario.controllers]
    if controller and controller not in names:
        raise ScenarioError(scenario.source, "controller",
                            f"{controller!r} is not a controller of scenario {scenario.name!r}"
                            f" (controllers: {', '.join(names)})", value=controller)
    chosen = controller or names[0]
    node, control = _controller_parameters(scenario, chosen)
    common = {"mode": mode, "use_sim_time": True}
    return {
        SIM_NODE_NAME: {**plant_parameters(scenario), **common},
        node: {**control, **common},
        SCENARIO_NODE_NAME: {"scenario": str(scenario_ref), "controller": chosen, **common},
    }


def _nested(params: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted parameter names as nested mappings (``model_num.theta.v_mp``), as ROS 2
    parameter files write them."""
    out: dict[str, Any] = {}
    for name, value in params.items():
        *levels, leaf = name.split(".")
        level = out
        for part in levels:
            level = level.setdefault(part, {})
        level[leaf] = value
    return out


def parameter_file_text(nodes: Mapping[str, Mapping[str, Any]], comment: str = "") -> str:
    """A ROS 2 parameter file with a ``NODE: {ros__parameters: ...}`` section per node."""
    doc = {node: {"ros__parameters": _nested(params)} for node, params in nodes.items()}
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + yaml.dump(doc, Dumper=_ParameterFileDumper, sort_keys=False)


class _ParameterFileDumper(yaml.SafeDumper):
    """Mappings in block style, lists (array parameters) in flow style: ``[0.0, 0.0]``."""


_ParameterFileDumper.add_representer(
    list, lambda dumper, value: dumper.represent_sequence(
        "tag:yaml.org,2002:seq", value, flow_style=True))
