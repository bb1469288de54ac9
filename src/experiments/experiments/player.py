"""The scenario as a publisher sees it: what to send on ``setpoint`` and ``disturbance``.

A scenario node (the graph's source of setpoints and disturbances) binds this core to
its topics: at each sample ``t_k`` of sim time it publishes
:meth:`ScenarioPlayer.messages_at` ``(k)``, which is both signals at ``t_0`` and then each
one only when it changes, the same messages the in-process runner records in its bags.
Its ROS 2 parameters (``config/scenario_node.yaml``) map to a scenario with
:func:`scenario_from_parameters`; :mod:`experiments.scenario_node` is that node.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from experiments.scenario import Scenario, ScenarioError, change_steps, scenario_signals
from experiments.scenario_file import resolve_scenario
from experiments.scenario_node_parameters import SCENARIO_NODE_PARAMETERS

__all__ = ["NODE_PARAMETERS", "ScenarioPlayer", "load_node_parameters",
           "scenario_from_parameters"]

#: Parameters of the scenario node: name -> (default, description), from its table
#: (:data:`experiments.scenario_node_parameters.SCENARIO_NODE_PARAMETERS`).
NODE_PARAMETERS: Mapping[str, tuple[Any, str]] = {
    row.name: (row.default, row.description) for row in SCENARIO_NODE_PARAMETERS}


class ScenarioPlayer:
    """The messages of one scenario, sample by sample (pure; no clock, no middleware).

    Args:
        scenario: A validated scenario.

    Example:
        >>> player = ScenarioPlayer(scenario)
        >>> for k in range(player.n_steps + 1):
        ...     for topic, values in player.messages_at(k):
        ...         publish(topic, values)   # at sim time k * player.Ts
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        _, self._r, self._tau = scenario_signals(scenario)
        self._changes: dict[int, list[tuple[str, tuple[float, float]]]] = {}
        for topic, values in (("setpoint", self._r), ("disturbance", self._tau)):
            for k in change_steps(values):
                self._changes.setdefault(k, []).append(
                    (topic, (float(values[k, 0]), float(values[k, 1]))))

    @property
    def Ts(self) -> float:
        """Sampling time, s."""
        return self.scenario.Ts

    @property
    def n_steps(self) -> int:
        """Number of control steps; samples run from ``0`` to ``n_steps``."""
        return self.scenario.n_steps

    def messages_at(self, k: int) -> list[tuple[str, tuple[float, float]]]:
        """``[(topic, values), ...]`` to publish at ``t_k``: ``setpoint`` as ``[θ_ref, ψ_ref]``
        rad, ``disturbance`` as ``[τ_pitch, τ_yaw]`` N·m (empty when nothing changes)."""
        if not 0 <= k <= self.n_steps:
            raise ValueError(f"k: sample {k} is outside 0..{self.n_steps}")
        return list(self._changes.get(k, []))

    def setpoint_at(self, k: int) -> tuple[float, float]:
        """The setpoint in force at ``t_k``, rad."""
        return float(self._r[k, 0]), float(self._r[k, 1])

    def disturbance_at(self, k: int) -> tuple[float, float]:
        """The disturbance torque in force over ``[t_k, t_k+1)``, N·m."""
        return float(self._tau[k, 0]), float(self._tau[k, 1])


def load_node_parameters(path: str | Path, node: str = "scenario_node") -> dict[str, Any]:
    """The ``ros__parameters`` of ``node`` (or of the ``/**`` wildcard) in a ROS 2
    parameter file, completed with the defaults of :data:`NODE_PARAMETERS`.

    Raises:
        ScenarioError: Not a parameter file, or an unknown or mistyped parameter.
    """
    import yaml

    from heli_contract.bounded_yaml import load_yaml, read_yaml_file

    p = Path(path)
    try:
        doc = load_yaml(read_yaml_file(p))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ScenarioError(str(p), "", "cannot read parameter file: "
                            + " ".join(str(err).split())) from None
    if not isinstance(doc, dict):
        raise ScenarioError(str(p), "", "expected a mapping of node: {ros__parameters: ...}")
    body = doc.get(node, doc.get(f"/{node}", doc.get("/**")))
    if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
        raise ScenarioError(str(p), node, "no ros__parameters mapping for this node")
    return _checked(body["ros__parameters"], str(p))


def _checked(params: Mapping[str, Any], source: str) -> dict[str, Any]:
    out = {name: default for name, (default, _) in NODE_PARAMETERS.items()}
    for name, value in params.items():
        if name not in NODE_PARAMETERS:
            raise ScenarioError(source, str(name), "unknown parameter (known: "
                                f"{', '.join(NODE_PARAMETERS)})", value=value)
        default = NODE_PARAMETERS[name][0]
        if not isinstance(value, type(default)) or isinstance(value, bool) != isinstance(
                default, bool):
            raise ScenarioError(source, name, f"expected {type(default).__name__},"
                                f" got {value!r}", value=value)
        out[name] = value
    return out


def scenario_from_parameters(params: Mapping[str, Any], source: str = "<parameters>") -> Scenario:
    """The scenario the scenario node's parameters name (validated like a scenario file)."""
    checked = _checked(params, source)
    return resolve_scenario(checked["scenario"])
