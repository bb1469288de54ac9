"""Helpers for the EPSAC core tests: an independent exact QP solver and a closed loop."""

from __future__ import annotations

import itertools

import numpy as np
import pytest


def enumerate_qp(P, q, A, lower, upper, tol=1e-9):
    """Exact solution of ``min ½xᵀPx + qᵀx, l ≤ Ax ≤ u`` (P ≻ 0) by active-set enumeration.

    Pure numpy, independent of OSQP: tries every set of at most ``n`` active rows
    (each at its lower or upper bound; a nondegenerate optimum has at most ``n``),
    solves the equality-constrained KKT system and returns the first point that is
    feasible with multipliers of the right sign. Combinatorial: small instances only.
    """
    P, q, A = np.asarray(P, float), np.asarray(q, float), np.asarray(A, float)
    n, m = P.shape[0], A.shape[0]
    finite_lo = np.isfinite(lower)
    finite_hi = np.isfinite(upper)
    for act, assign in _active_sets(m, n, finite_lo, finite_hi):
        if act:
            Aa = A[act]
            b = np.array([lower[k] if assign[k] < 0 else upper[k] for k in act])
            kkt = np.block([[P, Aa.T], [Aa, np.zeros((len(act), len(act)))]])
            try:
                sol = np.linalg.solve(kkt, np.concatenate([-q, b]))
            except np.linalg.LinAlgError:
                continue
            x, mu = sol[:n], sol[n:]
        else:
            x, mu = np.linalg.solve(P, -q), np.zeros(0)
        ax = A @ x
        scale = 1.0 + np.abs(ax)
        if np.any(ax < lower - tol * scale) or np.any(ax > upper + tol * scale):
            continue
        signs = np.array([assign[k] for k in act])
        # gradient + Aᵀmu = 0: mu >= 0 at an upper bound, <= 0 at a lower bound
        if act and (np.any(mu[signs > 0] < -1e-9) or np.any(mu[signs < 0] > 1e-9)):
            continue
        return x
    raise AssertionError("enumerate_qp: no KKT point (infeasible instance?)")


def _active_sets(m, n, finite_lo, finite_hi):
    """Every (rows, {row: -1 lower / +1 upper}) with at most ``n`` rows, smallest first."""
    for size in range(0, min(m, n) + 1):
        for rows in itertools.combinations(range(m), size):
            sides = [([-1] if finite_lo[k] else []) + ([1] if finite_hi[k] else []) for k in rows]
            for choice in itertools.product(*sides):
                assign = dict(zip(rows, choice, strict=True))
                yield list(rows), assign


@pytest.fixture
def qp_oracle():
    return enumerate_qp


def run_closed_loop(controller, params_name, reference, steps, plant_config=None):
    """Closed loop ``y = plant.measure(); v = ctrl.step(y, r); plant.step(v)``.

    ``reference(k)`` gives the setpoint at sample ``k``. Returns ``(y, v, requested)``
    arrays over the run (``y`` before each step).
    """
    from heli_sim import HeliPlant, PlantConfig, parameter_set

    plant = HeliPlant(parameter_set(params_name), plant_config or PlantConfig())
    ys, vs, reqs = [], [], []
    for k in range(steps):
        y = plant.measure()
        v = controller.step(y, reference(k))
        reqs.append(np.array(controller.diagnostics.requested))
        plant.step(v)
        ys.append(y)
        vs.append(v)
    return np.array(ys), np.array(vs), np.array(reqs)


@pytest.fixture
def closed_loop():
    return run_closed_loop
