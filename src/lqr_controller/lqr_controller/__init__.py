"""LQR with integral action for the 2-DOF helicopter, the paper's reference controller.

Pure Python (numpy, scipy; no middleware)::

    from lqr_controller import LqrConfig, LqrController

    ctrl = LqrController(LqrConfig())          # discrete design (default), eq (17) weights
    v = ctrl.step(x=[theta, psi, theta_dot, psi_dot], r=[theta_ref, psi_ref])
    ctrl.gain                                  # the 2x6 matrix

Modules: :mod:`~lqr_controller.config` (:class:`LqrConfig`), :mod:`~lqr_controller.design`
(augmented models, continuous and discrete Riccati designs, closed-loop spectral radius),
:mod:`~lqr_controller.controller` (:class:`LqrController`, :class:`LqrDiagnostics`).
Why the default design is discrete: ``docs/controllers.md``.
"""

from lqr_controller.config import DESIGNS, LqrConfig
from lqr_controller.controller import LqrController, LqrDiagnostics

__all__ = ["DESIGNS", "LqrConfig", "LqrController", "LqrDiagnostics"]
