"""The shared validation helpers (heli_contract.validation), used by the plant and both
controllers: numbers are refused unless they are real numbers, with the field's name."""

from __future__ import annotations

import numpy as np
import pytest

from heli_contract.validation import as_array, as_vector


@pytest.mark.parametrize("value", [
    "12",                          # numpy alone reads it as 12.0
    b"12",
    ["1", "2"],                    # ... and these as [1.0, 2.0]
    np.array(["1", "2"]),
    np.array([1 + 2j, 3]),         # ... and this as its real part, with a warning only
    [1 + 0j, 2],
    [1, "a"],
    [[1, 2], [3]],
])
def test_vectors_that_are_not_real_numbers_are_refused_by_name(value) -> None:
    with pytest.raises(ValueError, match=r"^y: expected 2 numbers"):
        as_vector("y", value, 2)


@pytest.mark.parametrize("value", [[1, 2], (1.5, -2), np.array([1, 2], dtype=np.int32),
                                   np.array([1.0, 2.0], dtype=np.float32), [True, 2]])
def test_real_vectors_are_accepted_as_float64(value) -> None:
    arr = as_vector("y", value, 2)
    assert arr.dtype == np.float64 and arr.shape == (2,)
    assert np.array_equal(arr, np.asarray(value, dtype=float))


def test_shape_and_finiteness_are_checked() -> None:
    with pytest.raises(ValueError, match=r"^y: expected shape \(2,\), got \(3,\)"):
        as_vector("y", [1, 2, 3], 2)
    with pytest.raises(ValueError, match=r"^y: must be finite"):
        as_vector("y", [1, float("nan")], 2)


def test_arrays_of_any_shape_refuse_text_and_complex() -> None:
    assert as_array("m", [[1, 2], [3, 4]]).shape == (2, 2)
    for bad in (["a"], np.array([[1j]]), "3"):
        with pytest.raises(ValueError, match=r"^m: expected numbers"):
            as_array("m", bad)
