"""Bulk CDR encoders and decoders agree with their one-message counterparts.

(Both are checked against rosbags' serialiser and deserialiser in
test/integration/experiments/test_bag_roundtrip.py.)
"""

from __future__ import annotations

import numpy as np
import pytest

from experiments.cdr import (
    decode_fixed,
    encode_diagnostic_array,
    encode_diagnostic_arrays,
    encode_fixed,
    layout_float64_multiarray,
)

# A Float64MultiArray with no dims, data_offset 0 and two values, little-endian CDR.
F64_TEMPLATE = bytes.fromhex("00010000" "00000000" "00000000" "02000000" "00000000") + bytes(16)


@pytest.mark.parametrize("frame_id", ["", "base", "abc"])
def test_batch_diagnostics_encoder_equals_the_one_message_encoder(frame_id):
    rng = np.random.default_rng(1)
    keys = ["k", "ünïcode", "", "a" * 13, "requested_v_mp", "xy"]
    m = 40
    columns = [["".join(rng.choice(list("ab.-1é"), size=rng.integers(0, 9))) for _ in range(m)]
               for _ in keys]
    stamps = (rng.integers(0, 5 * 10**9, size=m)).tolist()
    levels = rng.integers(0, 3, size=m).tolist()
    messages = [("ok" * int(i % 4)) for i in range(m)]
    batch = encode_diagnostic_arrays(stamps, levels, "node", messages, "heli", keys, columns,
                                     frame_id=frame_id)
    single = [encode_diagnostic_array(ns, lvl, "node", msg, "heli",
                                      list(zip(keys, row, strict=True)), frame_id=frame_id)
              for ns, lvl, msg, row in zip(stamps, levels, messages, zip(*columns, strict=True),
                                           strict=True)]
    assert batch == single


def test_batch_diagnostics_encoder_checks_columns():
    with pytest.raises(ValueError, match="columns"):
        encode_diagnostic_arrays([0, 1], [0, 0], "n", ["", ""], "", ["a"], [["x"]])
    assert encode_diagnostic_arrays([], [], "n", [], "", ["a"], [[]]) == []


def test_fixed_layout_round_trip_and_refusal():
    layout = layout_float64_multiarray(F64_TEMPLATE)
    assert layout.arrays == {"data": (20, 2)}
    values = np.array([[1.5, -2.0], [np.pi, 1e-300], [0.0, -0.0]])
    rows = encode_fixed(F64_TEMPLATE, layout, None, {"data": values})
    decoded = decode_fixed(rows, layout)
    assert decoded is not None and np.array_equal(decoded["data"], values)
    rows[1, 8] = 1  # a non-numeric byte (data_offset) differs: not one layout
    assert decode_fixed(rows, layout) is None
