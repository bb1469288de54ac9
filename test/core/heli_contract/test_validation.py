"""The shared validation helpers (heli_contract.validation), used by the plant and both
controllers: numbers are refused unless they are real numbers, with the field's name, by a
FieldError that carries the field."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from heli_contract.validation import (
    FieldError,
    as_array,
    as_float,
    as_int_tuple,
    as_nested_float,
    as_vector,
    refuse_unknown_fields,
    unknown_field,
)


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


def test_refusals_carry_the_field_and_the_value() -> None:
    with pytest.raises(FieldError) as info:
        as_float("Ts", float("nan"), positive=True, unit="s")
    assert str(info.value) == "Ts: must be finite and > 0 (s), got nan"
    assert info.value.field == "Ts" and np.isnan(info.value.value)
    with pytest.raises(FieldError) as info:
        as_int_tuple("N2", [10, 0], 2, minimum=1)
    assert str(info.value) == "N2[1]: must be >= 1, got 0"
    assert (info.value.field, info.value.value) == ("N2", 0)  # the element's index is in the text
    with pytest.raises(FieldError) as info:
        as_nested_float("model_num", [[[1.0]], [["x"]]], 3)
    assert info.value.field == "model_num" and info.value.value == "x"
    assert str(info.value).startswith("model_num[1][0][0]: expected a number")


def test_a_field_error_is_a_value_error_and_survives_pickling() -> None:
    err = FieldError("u_max", "u_max: must be > u_min", (1.0, 2.0))
    assert isinstance(err, ValueError)
    back = pickle.loads(pickle.dumps(err))
    assert (type(back), back.field, back.value, str(back)) == (
        FieldError, "u_max", (1.0, 2.0), "u_max: must be > u_min")


def test_unknown_fields_are_refused_by_name_with_the_closest_or_the_list() -> None:
    @refuse_unknown_fields("Demo")
    @dataclasses.dataclass(frozen=True)
    class Demo:
        gain: float = 1.0
        horizon: int = 10

    assert Demo(gain=2.0) == Demo(2.0, 10)
    with pytest.raises(FieldError) as info:
        Demo(gian=2.0)
    assert (info.value.field, info.value.value) == ("gian", 2.0)
    assert str(info.value) == "gian: unknown Demo field (did you mean 'gain'?)"
    with pytest.raises(FieldError, match=r"^zzz: unknown Demo field \(known: gain, horizon\)$"):
        Demo(zzz=1)
    assert unknown_field("hor", "X", ("gain", "horizon")).field == "hor"
