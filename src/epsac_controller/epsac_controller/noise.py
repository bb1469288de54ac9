"""The disturbance model ``n_i = C_i(q⁻¹)/D_i(q⁻¹) · e_i`` and its predictor (eq 2).

``n_i(t) = y_i(t) − x_i(t)`` is what the model does not explain (eq 1). With
``D n = C e`` and white ``e``, the optimal prediction sets future ``e`` to zero:

    n(t+k|t) = −Σ_{m≥1} d_m n̂(t+k−m) + Σ_{m≥k} c_m e(t+k−m),   n̂(τ) = n(τ) for τ ≤ t,

with ``e(t) = n(t) + Σ_{m≥1} d_m n(t−m) − Σ_{m≥1} c_m e(t−m)`` recovered recursively
(``C`` and ``D`` normalised to ``c_0 = d_0 = 1``). Both are linear in a fixed-length
history, so per output the predictions over the horizon are one matrix-vector product
(:func:`noise_prediction_matrix`), and the filter state is that history
(:func:`innovate`). Examples (docs/paper-errata.md §4): ``D = 1 − q⁻¹`` gives
``n(t+k|t) = n(t)``; ``D = (1 − q⁻¹)²`` gives ``n(t+k|t) = n(t) + k (n(t) − n(t−1))``.

History layout, per output: ``[n(t), n(t−1), …, n(t−L+1), e(t), e(t−1), …, e(t−L+1)]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "history_length",
    "initial_history",
    "innovate",
    "noise_prediction_matrix",
    "normalised",
    "padded",
]

FloatArray = NDArray[np.float64]


def normalised(poly: Sequence[float]) -> FloatArray:
    """``poly`` (ascending powers of ``q⁻¹``) divided by its ``q⁰`` coefficient."""
    p = np.asarray(poly, dtype=float)
    out: FloatArray = p / p[0]
    return out


def history_length(c_polys: Sequence[Sequence[float]], d_polys: Sequence[Sequence[float]]) -> int:
    """History length ``L`` that serves every output: ``max(deg C, deg D) + 1``."""
    return max(max(len(p) for p in c_polys), max(len(p) for p in d_polys))


def padded(polys: Sequence[Sequence[float]], length: int) -> FloatArray:
    """Normalised polynomials as rows of an ``(n, length)`` array, zero-padded."""
    out = np.zeros((len(polys), length))
    for i, p in enumerate(polys):
        q = normalised(p)
        out[i, : len(q)] = q
    return out


def noise_prediction_matrix(
    c: Sequence[float], d: Sequence[float], steps: Sequence[int], length: int
) -> FloatArray:
    """``Ψ`` with ``n(t+k|t) = Ψ[r] @ history`` for ``k = steps[r]`` (``k >= 1``).

    ``history`` is ``[n(t) … n(t−L+1), e(t) … e(t−L+1)]`` with ``L = length``
    (at least ``max(deg C, deg D) + 1``). Built by running the predictor of the module
    docstring on each unit history vector, so any ``C``, ``D`` are handled alike.
    """
    cn, dn = normalised(c), normalised(d)
    if max(len(cn), len(dn)) > length:
        raise ValueError("noise history too short for the filter order")
    steps = [int(k) for k in steps]
    kmax = max(steps) if steps else 0
    psi = np.zeros((len(steps), 2 * length))
    for col in range(2 * length):
        hist = np.zeros(2 * length)
        hist[col] = 1.0
        n_past = hist[:length]  # n(t), n(t-1), ...
        e_past = hist[length:]  # e(t), e(t-1), ...
        # n_ext[L-1+k] = n(t+k); indices below L-1 hold the known past
        n_ext = np.concatenate([n_past[::-1], np.zeros(kmax)])
        for k in range(1, kmax + 1):
            value = 0.0
            for m in range(1, len(dn)):
                value -= dn[m] * n_ext[length - 1 + k - m]
            for m in range(k, len(cn)):
                value += cn[m] * e_past[m - k]
            n_ext[length - 1 + k] = value
        psi[:, col] = [n_ext[length - 1 + k] for k in steps]
    return psi


def innovate(
    history: FloatArray, n_now: FloatArray, c_pad: FloatArray, d_pad: FloatArray
) -> FloatArray:
    """The history after measuring ``n(t)``: shift in ``n(t)`` and ``e(t)``.

    ``history`` has shape ``(n_y, 2L)`` (layout of the module docstring, at ``t−1``);
    ``c_pad``/``d_pad`` are :func:`padded` polynomials of shape ``(n_y, L)``. Returns a
    new array; the input is not modified.
    """
    length = c_pad.shape[1]
    new = np.empty_like(history)
    new[:, 1:length] = history[:, : length - 1]
    new[:, 0] = n_now
    new[:, length + 1 :] = history[:, length : 2 * length - 1]
    e_now = np.einsum("ij,ij->i", d_pad, new[:, :length]) - np.einsum(
        "ij,ij->i", c_pad[:, 1:], new[:, length + 1 :]
    )
    new[:, length] = e_now
    return new


def initial_history(n_now: FloatArray, c_pad: FloatArray, d_pad: FloatArray) -> FloatArray:
    """History of a disturbance that has been constant at ``n_now`` forever.

    Every past ``n`` equals ``n_now`` and every ``e`` the constant
    ``D(1)/C(1) · n_now`` that satisfies ``D n = C e`` (zero when ``D`` has an
    integrator), so the first prediction extrapolates no slope.
    """
    length = c_pad.shape[1]
    gain = d_pad.sum(axis=1) / c_pad.sum(axis=1)
    hist = np.empty((len(n_now), 2 * length))
    hist[:, :length] = n_now[:, None]
    hist[:, length:] = (gain * n_now)[:, None]
    return hist
