"""Helpers shared by the ``heli_sim`` core tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from heli_sim import HeliParams, dynamics, parameter_set


def _reference(
    params: HeliParams, x0: np.ndarray, volts: np.ndarray, torques: np.ndarray, ts: float
) -> np.ndarray:
    """States after each sample, by ``solve_ivp`` (DOP853, rtol = atol = 1e-12) per sample.

    Each sample is integrated separately with its input held (zero-order hold), so the
    adaptive solver never steps across an input discontinuity.
    """
    x = np.asarray(x0, dtype=float)
    out = np.empty((len(volts), 4))
    for k, (v, tau) in enumerate(zip(volts, torques, strict=True)):
        sol = solve_ivp(
            lambda _t, y, v=v, tau=tau: dynamics(y, v, tau, params),
            (0.0, ts), x, method="DOP853", rtol=1e-12, atol=1e-12,
        )
        assert sol.success, sol.message
        x = sol.y[:, -1]
        out[k] = x
    return out


@pytest.fixture(scope="session")
def reference_solution() -> Callable[..., np.ndarray]:
    """``f(params, x0, volts, torques, ts)``: the tight ``solve_ivp`` reference trajectory."""
    return _reference


@pytest.fixture(params=["table_i", "identified"])
def params(request: pytest.FixtureRequest) -> HeliParams:
    """Each named parameter set in turn."""
    return parameter_set(request.param)
