"""Nonlinear 2-DOF helicopter plant of the paper, eqs (13)-(14).

The core (this package's modules, numpy/scipy only, no middleware):

- :mod:`heli_sim.params`: :class:`HeliParams` and the named sets ``table_i`` and
  ``identified`` (:func:`parameter_set`);
- :mod:`heli_sim.model`: :func:`dynamics` of eqs (13)-(14), :func:`trim`,
  :func:`linearize` and :class:`LinearModel`;
- :mod:`heli_sim.integrator`: the fixed-step RK4 with zero-order-hold inputs;
- :mod:`heli_sim.plant`: :class:`HeliPlant` (saturation, end stops, quantisation, noise)
  and :class:`PlantConfig`.

The simulator node on top of it: :mod:`heli_sim.sim_loop` (the step loop of the graph's
lockstep and real-time modes, pure), :mod:`heli_sim.latency`, :mod:`heli_sim.sim_status`
(its diagnostics), :mod:`heli_sim.node_parameters` (the node's parameter table) and
:mod:`heli_sim.node` (``heli_sim_node``, the only module using the middleware, through
``node_runtime``; ``docs/graph.md``).

The paper's printed numbers come from :mod:`heli_contract.paper`. Model, parameters and
the numbers quoted about them: ``docs/model.md``.
"""

from heli_sim.model import (
    Eq15Coefficients,
    LinearModel,
    TransferMatrix,
    dynamics,
    jacobians,
    linearize,
    trim,
)
from heli_sim.params import PARAMETER_SETS, HeliParams, identified_from_eq15, parameter_set
from heli_sim.plant import HeliPlant, PlantConfig

__all__ = [
    "PARAMETER_SETS",
    "Eq15Coefficients",
    "HeliParams",
    "HeliPlant",
    "LinearModel",
    "PlantConfig",
    "TransferMatrix",
    "dynamics",
    "identified_from_eq15",
    "jacobians",
    "linearize",
    "parameter_set",
    "trim",
]
