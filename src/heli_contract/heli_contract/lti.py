"""Continuous-time LTI models to sampled ones, as both controllers design them.

:func:`tf2ss` (a SISO transfer function in controller canonical form) and :func:`zoh`
(zero-order-hold sampling) compute what :func:`scipy.signal.tf2ss` and
:func:`scipy.signal.cont2discrete` with ``method="zoh"`` compute, with the same
floating-point operations, so the results are identical to the last bit (a test keeps
it). They live here because importing :mod:`scipy.signal` costs about a second of CPU in
every controller process (it pulls in :mod:`scipy.stats`), while these need only
:func:`scipy.linalg.expm`. Used by the EPSAC model, eq (15) sampled, and by the LQR
design, eqs (16)-(17) sampled.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

__all__ = ["tf2ss", "zoh"]

FloatArray = NDArray[np.float64]

#: Leading numerator coefficients at or below this magnitude are dropped (as
#: :func:`scipy.signal.normalize` does).
_NUMERATOR_ZERO = 1e-14


def tf2ss(num: Sequence[float] | FloatArray,
          den: Sequence[float] | FloatArray) -> tuple[FloatArray, FloatArray, FloatArray,
                                                      FloatArray]:
    """``(A, B, C, D)`` of ``num(s) / den(s)`` (coefficients highest power first) in
    controller canonical form: first row of ``A`` is ``-den[1:] / den[0]``, ones on the
    subdiagonal, ``B = e_1``.

    Raises:
        ValueError: ``den`` is all zeros, or the function is improper.
    """
    a = np.atleast_1d(np.asarray(den, dtype=float))
    b = np.atleast_1d(np.asarray(num, dtype=float))
    nonzero = np.flatnonzero(a)
    if nonzero.size == 0:
        raise ValueError("the denominator must have a nonzero coefficient")
    a = a[nonzero[0]:]
    b, a = b / a[0], a / a[0]
    lead = 0
    while lead < b.size and abs(b[lead]) <= _NUMERATOR_ZERO:
        lead += 1
    b = b[min(lead, b.size - 1):]
    if b.size > a.size:
        raise ValueError("improper transfer function: the numerator is longer than the"
                         " denominator")
    b = np.concatenate((np.zeros(a.size - b.size), b))
    D = np.array([[b[0]]])
    if a.size == 1:
        return np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), D
    A = np.vstack((-a[np.newaxis, 1:], np.eye(a.size - 2, a.size - 1)))
    B = np.eye(a.size - 1, 1)
    C = b[np.newaxis, 1:] - np.outer(b[:1], a[1:])
    return A, B, C, D


def zoh(A: FloatArray, B: FloatArray, Ts: float) -> tuple[FloatArray, FloatArray]:
    """``(A_d, B_d)`` of ``dx/dt = A x + B u`` sampled every ``Ts`` with the input held:
    ``A_d = e^{A Ts}``, ``B_d = ∫_0^Ts e^{A t} dt B``, both read off
    ``expm(Ts [[A, B], [0, 0]])``."""
    n, m = A.shape[0], B.shape[1]
    em = np.zeros((n + m, n + m))
    em[:n, :n] = A
    em[:n, n:] = B
    ms = scipy.linalg.expm(Ts * em)
    return ms[:n, :n], ms[:n, n:]
