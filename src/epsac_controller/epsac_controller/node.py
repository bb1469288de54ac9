"""``epsac_node``: MIMO EPSAC as a node of the graph (``docs/graph.md``), the shared
controller binding :class:`heli_nodes.controller_node.ControllerNode` given the
``epsac`` controller type and its parameters (:mod:`epsac_controller.parameters`)."""

from __future__ import annotations

import node_runtime as rt
from epsac_controller.config import EpsacConfig
from epsac_controller.parameters import PARAMETERS
from heli_nodes.controller_node import ControllerNode

__all__ = ["EpsacNode", "main"]


class EpsacNode(ControllerNode, controller_type="epsac", config_table=PARAMETERS,
                config_class=EpsacConfig):
    """MIMO EPSAC (solidary | selfish, clipping | constrained): answers each joint_states
    with motor_voltages and diagnostics, using the setpoint of its sample (docs/graph.md).
    Every parameter may change while the loop runs, except the read-only ones."""


def main(args: list[str] | None = None) -> int:
    return rt.run_node(EpsacNode, args)
