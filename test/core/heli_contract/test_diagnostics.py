"""A controller's diagnostics as DiagnosticStatus field values, and back."""

from __future__ import annotations

import math

import numpy as np

from heli_contract.diagnostics import (
    DIAGNOSTIC_KEYS,
    HARDWARE_ID,
    LEVEL_OK,
    LEVEL_WARN,
    encode_status,
    status_numbers,
    value_columns,
    value_text,
)

STEP = {"controller": "epsac", "requested_v_mp": 18.05 + 1e-12, "requested_v_my": -7.5,
        "solve_time_s": 1.25e-5, "solver_status": "certified", "fallbacks": 0,
        "certified": 1, "fallback": ""}


def test_a_status_carries_every_key_as_text_and_reads_back_exactly() -> None:
    status = encode_status(STEP, "epsac_controller")
    assert (status.level, status.name, status.message, status.hardware_id) == (
        LEVEL_OK, "epsac_controller", "certified", HARDWARE_ID)
    assert [k for k, _ in status.values] == list(STEP)
    back = status_numbers(status.values)
    assert set(back) == set(DIAGNOSTIC_KEYS)
    assert all(back[k] == STEP[k] for k in DIAGNOSTIC_KEYS)  # floats by repr: exact


def test_level_warns_after_a_fallback_and_tolerates_odd_values() -> None:
    assert encode_status({**STEP, "fallbacks": 2}, "n").level == LEVEL_WARN
    assert encode_status({"fallbacks": "many"}, "n").level == LEVEL_OK
    assert encode_status({}, "n").message == ""


def test_value_texts() -> None:
    assert value_text(0.1) == "0.1" and value_text(np.float64(0.1)) == "0.1"
    assert (value_text(True), value_text(None), value_text(3)) == ("true", "", "3")
    assert value_text([1.5, np.float32(2.0), "a"]) == "[1.5, 2.0, a]"
    assert value_text(math.inf) == "inf"


def test_a_status_holds_the_value_text_of_every_kind_of_value() -> None:
    step = {"f": -0.0, "i": 7, "b": False, "s": "x", "n": None, "np64": np.float64(2.5),
            "np32": np.float32(0.1), "npi": np.int64(4), "seq": (1.0, "a"), "nan": math.nan}
    assert encode_status(step, "n").values == tuple((k, value_text(v)) for k, v in step.items())
    assert dict(encode_status(step, "n").values)["f"] == "-0.0"


def test_columns_give_the_same_texts_as_one_status_at_a_time() -> None:
    steps = [dict(STEP, requested_v_my=float(k), certified=k % 2, flag=k > 1) for k in range(4)]
    keys, texts = value_columns(steps)
    assert keys == list(steps[0])
    for i, step in enumerate(steps):
        assert [texts[j][i] for j in range(len(keys))] == [
            v for _, v in encode_status(step, "n").values]
    assert value_columns([STEP, {**STEP, "extra": 1}]) is None  # keys differ
    assert value_columns([]) is None


def test_numbers_that_are_not_numbers_are_left_out() -> None:
    values = [("requested_v_mp", "1.5"), ("requested_v_my", "n/a"), ("other", "2")]
    assert status_numbers(values) == {"requested_v_mp": 1.5}
    assert status_numbers(values, keys=("other",)) == {"other": 2.0}
