"""``epsac_node``: MIMO EPSAC as a node of the graph (``docs/graph.md``), the shared
controller binding :class:`heli_nodes.controller_node.ControllerNode` given the
``epsac`` controller type and its parameters (:mod:`epsac_controller.parameters`)."""

from __future__ import annotations

from epsac_controller.config import EpsacConfig
from epsac_controller.parameters import PARAMETERS
from heli_nodes.controller_node import ControllerNode

__all__ = ["EpsacNode", "main"]


class EpsacNode(ControllerNode, controller_type="epsac", config_table=PARAMETERS,
                config_class=EpsacConfig):
    """MIMO EPSAC: solidary or selfish strategy (eqs 5-10), clipping or constrained inputs
    (eqs 11-12). Answers each joint_states (the angles) with motor_voltages and
    diagnostics, using the setpoint of its sample (docs/graph.md). Every parameter may
    change while the loop runs, except the read-only ones."""


#: The ``console_scripts`` entry point: runs the node until shutdown (exit status).
main = EpsacNode.main
