"""``lqr_node``: the LQR with integral action as a node of the graph
(``docs/graph.md``), the shared controller binding
:class:`heli_nodes.controller_node.ControllerNode` given the ``lqr`` controller type and
its parameters (:mod:`lqr_controller.parameters`)."""

from __future__ import annotations

from heli_nodes.controller_node import ControllerNode
from lqr_controller.config import LqrConfig
from lqr_controller.parameters import PARAMETERS

__all__ = ["LqrNode", "main"]


class LqrNode(ControllerNode, controller_type="lqr", config_table=PARAMETERS,
              config_class=LqrConfig):
    """LQR with integral action (eqs 16-17): answers each joint_states (angles and rates)
    with motor_voltages and diagnostics, using the setpoint of its sample (docs/graph.md)."""


#: The ``console_scripts`` entry point: runs the node until shutdown (exit status).
main = LqrNode.main
