"""heli_contract.parameters: a configuration's flat parameters as table rows."""

from __future__ import annotations

import pytest

from heli_contract.parameters import FieldInfo, ParameterInfo, config_table, defaults, parameter_map

FIELDS = {
    "gain": FieldInfo("loop gain", range=(0.0, 10.0)),
    "model": FieldInfo("numerator from {1} to {0}", read_only=True),
}


def test_rows_follow_the_parameters_with_their_field_descriptions():
    params = {"gain": 1.5, "model.theta.v_mp": [1.0], "model.psi.v_my": [2.0, 3.0]}
    rows = config_table(params, FIELDS, "Demo")
    assert rows == (
        ParameterInfo("gain", 1.5, "loop gain", (0.0, 10.0), False),
        ParameterInfo("model.theta.v_mp", [1.0], "numerator from v_mp to theta", None, True),
        ParameterInfo("model.psi.v_my", [2.0, 3.0], "numerator from v_my to psi", None, True),
    )
    assert defaults(rows) == params
    assert list(parameter_map(rows)) == list(params)


def test_a_field_without_description_or_a_description_without_field_is_refused():
    with pytest.raises(ValueError, match=r"^offset: Demo parameter of field 'offset' has no "
                                         r"description"):
        config_table({"gain": 1.0, "model.a.b": [1.0], "offset": 0.0}, FIELDS, "Demo")
    with pytest.raises(ValueError, match=r"^model: described, but no Demo parameter"):
        config_table({"gain": 1.0}, FIELDS, "Demo")


def test_a_name_listed_twice_is_refused():
    row = ParameterInfo("gain", 1.0, "loop gain")
    with pytest.raises(ValueError, match=r"^gain: parameter listed twice"):
        parameter_map([row, row])
