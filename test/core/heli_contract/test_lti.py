"""heli_contract.lti computes what scipy.signal's tf2ss and ZOH cont2discrete compute,
to the last bit (the controllers' models and designs must not move)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from heli_contract.lti import tf2ss, zoh
from heli_contract.paper import EQ15_NUM, EQ15_POLE

CASES = [
    ([1.0], [1.0, 2.0]),
    ([0.0, 3.0], [2.0, 0.5, 4.0]),
    ([1e-16, 2.0, 1.0], [1.0, 3.0, 2.0]),
    ([0.0, 0.0, 5.0], [0.0, 1.0, 0.7, 0.1]),
    ([2.0, 1.0], [1.0, 1.0]),
    ([4.0], [2.0]),
]


def _paper_entries() -> list[tuple[list[float], list[float]]]:
    """Eq (15)'s entries, b_ij / (s (s + a_i)), as the EPSAC model writes them."""
    return [([b], [1.0, a, 0.0]) for row, a in zip(EQ15_NUM, EQ15_POLE, strict=True)
            for b in row]


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")
@pytest.mark.parametrize(("num", "den"), CASES + _paper_entries())
def test_tf2ss_is_scipy_s_to_the_bit(num, den):
    ours = tf2ss(num, den)
    theirs = scipy.signal.tf2ss(num, den)
    for a, b in zip(ours, theirs, strict=True):
        assert a.shape == b.shape
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("Ts", [0.01, 0.002, 0.3])
def test_zoh_is_scipy_s_to_the_bit(seed, Ts):
    rng = np.random.default_rng(seed)
    n, m = 1 + seed % 4, 1 + seed % 2
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, m))
    Ad, Bd = zoh(A, B, Ts)
    ad, bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(n), np.zeros((n, m))), Ts,
                                            method="zoh")
    np.testing.assert_array_equal(Ad, ad)
    np.testing.assert_array_equal(Bd, bd)


def test_refusals():
    with pytest.raises(ValueError, match="denominator"):
        tf2ss([1.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="improper"):
        tf2ss([1.0, 2.0, 3.0], [1.0, 1.0])


def test_importing_the_controllers_does_not_import_scipy_signal():
    import subprocess
    import sys

    code = ("import sys, epsac_controller, lqr_controller;"
            " print('scipy.signal' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"
