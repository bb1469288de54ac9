"""EPSAC prediction matrices (eq 4) and the unconstrained optima (eqs 5-11).

Notation of the paper: for output ``i`` the predictions over ``k = N1_i … N2_i`` are
``Y_i = Ȳ_i + Σ_j G_ij U_j`` (eq 4), ``U_j = [δu_j(t|t) … δu_j(t+Nu_j−1|t)]ᵀ`` the
optimising moves around the base scenario ``u_base(t+k|t) = u(t−1)``. The last move is
held (a step), the others act for one sample (pulses), so ``G_ij`` holds impulse
coefficients ``h`` in its first ``Nu_j − 1`` columns and step coefficients ``g`` in the
last.

The solidary cost (5) is ``J = UᵀHU + 2fᵀU + c`` with, correcting eq (7)
(docs/paper-errata.md §5), ``H = Σ_i G_iᵀG_i`` and ``f = −Σ_i G_iᵀ(R_i − Ȳ_i)``, where
``G_i = [G_i1 … G_in_u]``; so ``U* = −H⁻¹f`` (11) is linear in ``R − Ȳ``. The selfish
game (8)-(10) has player ``j = pairing[i]`` minimise output ``i``'s cost over ``U_j``;
its unconstrained Nash point solves the stacked first-order conditions
``G_ijᵀ(R_i − Ȳ_i − G_i U) = 0``, also linear in ``R − Ȳ``. The optional
move-suppression term ``λ_j ‖Δ_j U_j‖²`` (not in the paper) adds ``λ_j Δ_jᵀΔ_j`` to the
Hessian of the solidary cost and of player ``j``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from heli_contract.validation import FieldError

__all__ = [
    "block_offsets",
    "difference_matrix",
    "dynamic_matrix",
    "move_penalty",
    "prediction_matrix",
    "selfish_gain",
    "selfish_system",
    "solidary_gain",
    "solidary_hessian",
]

FloatArray = NDArray[np.float64]


def dynamic_matrix(g: ArrayLike, n1: int, n2: int, nu: int) -> FloatArray:
    """``G_ij`` of eq (4) from step-response coefficients ``g[k]``, ``k = 0…``.

    Row ``r`` is prediction step ``k = n1 + r``; column ``m < nu−1`` is the pulse
    coefficient ``h_{k−m} = g_{k−m} − g_{k−m−1}``, the last column the step coefficient
    ``g_{k−nu+1}``; coefficients of non-positive index are zero. ``g`` must reach
    ``g[n2]``.
    """
    g = np.asarray(g, dtype=float)
    if len(g) <= n2:
        raise ValueError(f"need step coefficients up to g[{n2}], got {len(g) - 1}")

    def gk(k: int) -> float:
        return float(g[k]) if k > 0 else 0.0

    out = np.zeros((n2 - n1 + 1, nu))
    for r, k in enumerate(range(n1, n2 + 1)):
        for m in range(nu - 1):
            out[r, m] = gk(k - m) - gk(k - m - 1)
        out[r, nu - 1] = gk(k - nu + 1)
    return out


def block_offsets(sizes: Sequence[int]) -> list[slice]:
    """Slices of consecutive blocks of the given sizes."""
    out, start = [], 0
    for size in sizes:
        out.append(slice(start, start + size))
        start += size
    return out


def prediction_matrix(
    g: FloatArray, n1: Sequence[int], n2: Sequence[int], nu: Sequence[int]
) -> FloatArray:
    """The compound ``G`` whose block ``(i, j)`` is ``G_ij`` (eq 4).

    ``g`` has shape ``(K+1, n_y, n_u)`` (see :func:`~epsac_controller.model.
    step_response_coefficients`);
    rows are the outputs' horizons stacked, columns the inputs' moves stacked.
    """
    rows = block_offsets([b - a + 1 for a, b in zip(n1, n2, strict=True)])
    cols = block_offsets(list(nu))
    out = np.zeros((rows[-1].stop, cols[-1].stop))
    for i in range(len(n1)):
        for j in range(len(nu)):
            out[rows[i], cols[j]] = dynamic_matrix(g[:, i, j], n1[i], n2[i], nu[j])
    return out


def difference_matrix(nu: int) -> FloatArray:
    """``Δ`` with ``Δ U_j = [u(t)−u(t−1), u(t+1)−u(t), …]`` for moves around ``u(t−1)``."""
    return np.eye(nu) - np.eye(nu, k=-1)


def move_penalty(nu: Sequence[int], weight: Sequence[float]) -> FloatArray:
    """Block-diagonal ``Λ = diag(λ_j Δ_jᵀΔ_j)`` of the move-suppression term."""
    cols = block_offsets(list(nu))
    out = np.zeros((cols[-1].stop, cols[-1].stop))
    for j, w in enumerate(weight):
        d = difference_matrix(nu[j])
        out[cols[j], cols[j]] = w * (d.T @ d)
    return out


def solidary_hessian(G: FloatArray, penalty: FloatArray) -> FloatArray:
    """``H = GᵀG + Λ`` (eq 7 corrected: ``Σ_i G_iᵀG_i``, plus the optional move penalty)."""
    return G.T @ G + penalty


def solidary_gain(G: FloatArray, penalty: FloatArray) -> FloatArray:
    """``K`` with ``U* = K (R − Ȳ)``: eq (11) ``U* = −H⁻¹f``, ``f = −Gᵀ(R − Ȳ)``.

    Raises ``FieldError`` (``N2``) when ``H`` is not positive definite (a move that no predicted
    output sees, e.g. ``Nu`` beyond what ``N1..N2`` observe, and no move weight).
    """
    H = solidary_hessian(G, penalty)
    try:
        chol = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        raise FieldError(
            "N2",
            "N2: the solidary Hessian GᵀG is singular (some move affects no predicted "
            "output); lengthen N2, shorten Nu, or set move_weight > 0"
        ) from None
    if np.linalg.cond(chol) ** 2 > 1e12:
        raise FieldError(
            "N2",
            f"N2: the solidary Hessian is ill-conditioned (cond {np.linalg.cond(H):.3g}); "
            "lengthen N2, shorten Nu, or set move_weight > 0"
        )
    return cast(FloatArray, np.linalg.solve(H, G.T))


def selfish_system(
    G: FloatArray,
    n1: Sequence[int],
    n2: Sequence[int],
    nu: Sequence[int],
    pairing: Sequence[int],
    penalty: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """``(M, E)`` with the unconstrained Nash point solving ``M U = E (R − Ȳ)``.

    Player ``j = pairing[i]`` sets the gradient of its cost (8)-(10) to zero:
    ``G_ijᵀ(G_i U − (R_i − Ȳ_i)) + λ_j Δ_jᵀΔ_j U_j = 0``; the rows of ``M`` and ``E`` are
    these conditions in input order.
    """
    rows = block_offsets([b - a + 1 for a, b in zip(n1, n2, strict=True)])
    cols = block_offsets(list(nu))
    n_rows, n_cols = G.shape
    M = np.zeros((n_cols, n_cols))
    E = np.zeros((n_cols, n_rows))
    for i, j in enumerate(pairing):
        G_ij = G[rows[i], cols[j]]
        M[cols[j], :] = G_ij.T @ G[rows[i], :]
        M[cols[j], cols[j]] += penalty[cols[j], cols[j]]
        E[cols[j], rows[i]] = G_ij.T
    return M, E


def selfish_gain(
    G: FloatArray,
    n1: Sequence[int],
    n2: Sequence[int],
    nu: Sequence[int],
    pairing: Sequence[int],
    penalty: FloatArray,
) -> FloatArray:
    """``K`` with the unconstrained selfish Nash point ``U* = K (R − Ȳ)`` (eqs 9-11).

    Raises ``FieldError`` (``N2``, ``pairing``) when a player's own Hessian
    ``G_ijᵀG_ij + λ_j Δ_jᵀΔ_j`` is singular or the stacked conditions have no unique
    solution.
    """
    rows = block_offsets([b - a + 1 for a, b in zip(n1, n2, strict=True)])
    cols = block_offsets(list(nu))
    for i, j in enumerate(pairing):
        G_ij = G[rows[i], cols[j]]
        own = G_ij.T @ G_ij + penalty[cols[j], cols[j]]
        if np.linalg.matrix_rank(own) < own.shape[0]:
            raise FieldError(
                "N2",
                f"N2[{i}]: the selfish player of input {j} cannot move output {i} with all "
                f"its Nu[{j}] moves (singular own Hessian); lengthen N2 or shorten Nu"
            )
    M, E = selfish_system(G, n1, n2, nu, pairing, penalty)
    if np.linalg.cond(M) > 1e12:
        raise FieldError(
            "pairing",
            "pairing: the selfish game has no unique unconstrained Nash point for this "
            f"model and pairing (cond {np.linalg.cond(M):.3g})"
        )
    return cast(FloatArray, np.linalg.solve(M, E))
