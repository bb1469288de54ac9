"""The internal model: a transfer matrix discretised with zero-order hold (ZOH).

EPSAC's model output ``x_i(t)`` (eq 1) is the response of row ``i`` of a transfer matrix
to the applied inputs, in deviation from the operating point. Each continuous entry
``num_ij(s)/den_ij(s)`` is realised in state space and discretised with ZOH at ``Ts``
(:mod:`heli_contract.lti`); the entries are stacked into one discrete
state-space model, so one step of the model costs a matrix-vector product whatever the
elapsed time (the history is never re-simulated).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from heli_contract.lti import tf2ss, zoh
from heli_contract.validation import FieldError

__all__ = [
    "DiscreteModel",
    "discretise_transfer_matrix",
    "free_response_matrices",
    "step_response_coefficients",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DiscreteModel:
    """Discrete state-space model ``s(t+1) = A s(t) + B du(t)``, ``x(t) = C s(t)``.

    ``du`` is the input in deviation from the operating point; ``x`` the model output in
    deviation from the output operating point. There is no direct feedthrough: every
    entry is strictly proper, so ``x(t)`` depends on inputs up to ``t-1`` only.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    Ts: float

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    @property
    def n_y(self) -> int:
        return int(self.C.shape[0])

    @property
    def n_u(self) -> int:
        return int(self.B.shape[1])


def discretise_transfer_matrix(
    num: Sequence[Sequence[Sequence[float]]],
    den: Sequence[Sequence[Sequence[float]]],
    Ts: float,
) -> DiscreteModel:
    """ZOH discretisation of the transfer matrix ``num[i][j](s) / den[i][j](s)``.

    Each nonzero entry gets its own state-space block (:func:`heli_contract.lti.tf2ss`,
    then :func:`heli_contract.lti.zoh`, as :mod:`scipy.signal` computes them); the blocks
    are stacked block-diagonally, input ``j`` driving the blocks of column ``j`` and output ``i``
    summing the blocks of row ``i``. Entries must be strictly proper.
    """
    n_y, n_u = len(num), len(num[0])
    blocks: list[tuple[int, int, FloatArray, FloatArray, FloatArray]] = []
    for i in range(n_y):
        for j in range(n_u):
            b = np.atleast_1d(np.asarray(num[i][j], dtype=float))
            a = np.atleast_1d(np.asarray(den[i][j], dtype=float))
            if not np.any(b != 0.0):
                continue
            Ac, Bc, Cc, Dc = tf2ss(b, a)
            if np.any(np.abs(Dc) > 0.0):
                raise FieldError("model_num",
                                 f"model_num[{i}][{j}]: the entry must be strictly proper",
                                 num[i][j])
            Ad, Bd = zoh(Ac, Bc, Ts)
            blocks.append((i, j, Ad, Bd, Cc))
    n_states = sum(blk[2].shape[0] for blk in blocks)
    A = np.zeros((n_states, n_states))
    B = np.zeros((n_states, n_u))
    C = np.zeros((n_y, n_states))
    k = 0
    for i, j, Ad, Bd, Cd in blocks:
        m = Ad.shape[0]
        A[k : k + m, k : k + m] = Ad
        B[k : k + m, j] = Bd[:, 0]
        C[i, k : k + m] = Cd[0, :]
        k += m
    return DiscreteModel(A=A, B=B, C=C, Ts=float(Ts))


def step_response_coefficients(model: DiscreteModel, horizon: int) -> FloatArray:
    """Step-response coefficients ``g[k, i, j]`` for ``k = 0..horizon``.

    ``g[k, i, j]`` is output ``i`` at ``t+k`` after a unit step of input ``j`` applied
    from ``t`` on (held by the ZOH), the model at rest before: ``g_0 = 0`` and
    ``g_k = Σ_{m<k} C A^m B``. The impulse (one-sample pulse) coefficients of eq (4) are
    ``h_k = g_k − g_{k−1}``.
    """
    g = np.zeros((horizon + 1, model.n_y, model.n_u))
    markov = model.B.copy()  # A^m B
    acc = np.zeros((model.n_y, model.n_u))
    for k in range(1, horizon + 1):
        acc = acc + model.C @ markov
        g[k] = acc
        markov = model.A @ markov
    return g


def free_response_matrices(model: DiscreteModel, horizon: int) -> tuple[FloatArray, FloatArray]:
    """Matrices of the base response with the last input held (eq 3, ``y_base``).

    With the state ``s(t)`` and the input deviation ``ū`` held from ``t`` on,
    ``x(t+k|t) = Φ[k] s(t) + Γ[k] ū`` for ``k = 0..horizon``: ``Φ[k] = C A^k`` and
    ``Γ[k] = g_k`` (:func:`step_response_coefficients`). Returned with shapes
    ``(horizon+1, n_y, n_states)`` and ``(horizon+1, n_y, n_u)``.
    """
    phi = np.zeros((horizon + 1, model.n_y, model.n_states))
    power = np.eye(model.n_states)
    for k in range(horizon + 1):
        phi[k] = model.C @ power
        power = model.A @ power
    return phi, step_response_coefficients(model, horizon)
