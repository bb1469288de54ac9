"""The scenario node's parameters: one table, the source of its declarations, of
``config/scenario_node.yaml`` and of :func:`experiments.player.load_node_parameters`.

Rows are :class:`heli_contract.parameters.ParameterInfo`; the node declares them through
``heli_nodes.parameters.parameter_specs`` (``docs/graph.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from experiments.scenario_pacing import MODES
from heli_contract.parameters import ParameterInfo, parameter_map
from heli_contract.topics import DISTURBANCE, SETPOINT

__all__ = ["CONTROLLER_NODE_NAMES", "LOOKAHEAD_MAX", "SCENARIO_NODE_PARAMETERS"]

#: The largest ``lookahead``: ``setpoint`` and ``disturbance`` keep
#: ``heli_contract.topics.LOOKAHEAD_QOS.depth`` samples, which must hold ``lookahead + 1``.
LOOKAHEAD_MAX = min(SETPOINT.qos.depth, DISTURBANCE.qos.depth) - 1

#: Node name of each controller type's node, the default of ``controller_node``.
CONTROLLER_NODE_NAMES: Mapping[str, str] = MappingProxyType({"epsac": "epsac", "lqr": "lqr"})

SCENARIO_NODE_PARAMETERS: tuple[ParameterInfo, ...] = (
    ParameterInfo("scenario", "exp2_constrained",
                  "shipped scenario name (smoke, exp1_lqr_vs_clipping, exp2_constrained,"
                  " switch_strategy) or a path to a scenario file", read_only=True),
    ParameterInfo("controller", "",
                  "which of the scenario's controllers this graph runs (its parameter changes"
                  " and run name); empty: the scenario's first", read_only=True),
    ParameterInfo("controller_node", "",
                  "node whose parameters the scheduled changes set, e.g. /epsac (relative"
                  " names resolve in this node's namespace); empty: the controller type's"
                  f" node ({', '.join(f'{k}: {v}' for k, v in CONTROLLER_NODE_NAMES.items())})",
                  read_only=True),
    ParameterInfo("mode", "lockstep",
                  f"{' or '.join(MODES)}: publish ahead of the clock and wait for the"
                  " controller at scheduled changes, or publish each sample at its sim time",
                  read_only=True),
    ParameterInfo("lookahead", 10,
                  "lockstep: samples published ahead of the sim time seen on clock",
                  range=(1, LOOKAHEAD_MAX)),
    ParameterInfo("wait_timeout", 10.0,
                  "s of wall time to wait for a node it needs (the clock, the subscribers of"
                  " setpoint and disturbance, the controller's answer, parameter service and"
                  " reply) before exiting with an error", range=(0.1, 3600.0)),
)

parameter_map(SCENARIO_NODE_PARAMETERS)  # a name listed twice fails at import
