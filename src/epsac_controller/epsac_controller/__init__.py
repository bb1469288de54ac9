"""MIMO EPSAC predictive control (solidary / selfish, clipping / constrained QP with OSQP).

The core of this package is pure Python (numpy, scipy, osqp; no middleware)::

    from epsac_controller import EpsacConfig, EpsacController

    ctrl = EpsacController(EpsacConfig(strategy="selfish", constraints="constrained"))
    v = ctrl.step(y=[theta, psi], r=[theta_ref, psi_ref])   # absolute volts
    ctrl.diagnostics.as_dict()                              # what the step did

Modules: :mod:`~epsac_controller.config` (:class:`EpsacConfig`),
:mod:`~epsac_controller.controller` (:class:`EpsacController`),
:mod:`~epsac_controller.model` (ZOH internal model), :mod:`~epsac_controller.noise`
(disturbance filters), :mod:`~epsac_controller.prediction` (eq 4 and the unconstrained
optima), :mod:`~epsac_controller.qp` (OSQP with fixed matrices),
:mod:`~epsac_controller.nash` (constrained selfish game),
:mod:`~epsac_controller.diagnostics`. Mathematics and choices: ``docs/controllers.md``.
"""

from epsac_controller.config import CONSTRAINT_MODES, STRATEGIES, EpsacConfig
from epsac_controller.controller import EpsacController
from epsac_controller.diagnostics import EpsacDiagnostics

__all__ = [
    "CONSTRAINT_MODES",
    "STRATEGIES",
    "EpsacConfig",
    "EpsacController",
    "EpsacDiagnostics",
]
