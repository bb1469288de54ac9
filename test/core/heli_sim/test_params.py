"""Parameter sets and their validation (issue 2: named sets, overrides, refusals)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from heli_contract import paper
from heli_sim import PARAMETER_SETS, HeliParams, parameter_set
from heli_sim.params import identified_from_eq15

FIELDS = HeliParams.field_names()
POSITIVE = ("J_eqp", "J_eqy", "m_heli", "l_cm", "g")
DAMPING = ("B_p", "B_y")
GAINS = ("K_pp", "K_py", "K_yp", "K_yy")
GEOMETRY = ("J_eqp", "J_eqy", "m_heli", "l_cm", "g")


def test_names_of_the_sets() -> None:
    assert PARAMETER_SETS == ("table_i", "identified")


def test_table_i_is_the_printed_table() -> None:
    assert parameter_set("table_i").as_dict() == dict(paper.TABLE_I)


def test_identified_keeps_table_i_geometry() -> None:
    ident, table = parameter_set("identified"), parameter_set("table_i")
    for name in GEOMETRY:
        assert getattr(ident, name) == getattr(table, name)


def test_identified_gains_are_those_of_the_reading_notes() -> None:
    # docs/paper-errata.md §2: K_pp ≈ 0.1432, K_py ≈ 0.00682, K_yp ≈ 0.0232, K_yy ≈ 0.0558 N·m/V.
    p = parameter_set("identified")
    expected = {"K_pp": 0.1432, "K_py": 0.00682, "K_yp": 0.0232, "K_yy": 0.0558}
    for name, value in expected.items():
        assert getattr(p, name) == pytest.approx(value, rel=2e-3), name
    # Damping = pole · inertia: close to Table I's, since the poles agree (docs/paper-errata.md §2).
    assert p.B_p == pytest.approx(paper.EQ15_POLE[0] * (0.0384 + 1.3872 * 0.186**2))
    assert p.B_y == pytest.approx(paper.EQ15_POLE[1] * (0.0432 + 1.3872 * 0.186**2))


def test_total_inertias_of_the_notes() -> None:
    p = parameter_set("table_i")
    assert p.J_pitch == pytest.approx(0.08639, abs=1e-5)
    assert p.J_yaw(0.0) == pytest.approx(0.09119, abs=1e-5)
    assert p.J_yaw(math.pi / 2) == pytest.approx(p.J_eqy)


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "abc", None, True])
def test_non_finite_or_non_numeric_refused_naming_the_field(name: str, bad: object) -> None:
    values = dict(paper.TABLE_I, **{name: bad})
    with pytest.raises(ValueError, match=rf"^{name}:"):
        HeliParams(**values)


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("bad", [0.0, -1e-3])
def test_non_positive_inertia_mass_length_g_refused(name: str, bad: float) -> None:
    with pytest.raises(ValueError, match=rf"^{name}: must be > 0"):
        parameter_set("table_i", **{name: bad})


@pytest.mark.parametrize("name", DAMPING)
def test_negative_damping_refused_zero_accepted(name: str) -> None:
    with pytest.raises(ValueError, match=rf"^{name}: must be >= 0"):
        parameter_set("identified", **{name: -0.1})
    assert getattr(parameter_set("identified", **{name: 0}), name) == 0.0


@pytest.mark.parametrize("name", GAINS)
def test_gains_may_take_either_sign(name: str) -> None:
    # A reversed motor is a valid plant: gains are only required to be finite.
    assert getattr(parameter_set("table_i", **{name: -0.05}), name) == -0.05


def test_values_are_stored_as_floats() -> None:
    p = parameter_set("table_i", m_heli=2)
    assert type(p.m_heli) is float and p.m_heli == 2.0


def test_unknown_field_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"^K_zz: unknown parameter"):
        parameter_set("table_i", K_zz=1.0)
    with pytest.raises(ValueError, match=r"^mass: unknown parameter"):
        parameter_set("table_i").replace(mass=1.0)


def test_unknown_set_refused() -> None:
    with pytest.raises(ValueError, match=r"unknown set 'table_ii'.*table_i, identified"):
        parameter_set("table_ii")


def test_refused_replace_leaves_the_original_whole() -> None:
    p = parameter_set("table_i")
    before = p.as_dict()
    with pytest.raises(ValueError, match=r"^J_eqp"):
        p.replace(K_pp=0.3, J_eqp=-1.0)
    assert p.as_dict() == before
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.K_pp = 0.3  # type: ignore[misc]


def test_overrides_replace_final_values_without_rederiving() -> None:
    base = parameter_set("identified")
    heavier = parameter_set("identified", m_heli=1.5)
    assert heavier.m_heli == 1.5
    assert heavier.K_pp == base.K_pp and heavier.B_y == base.B_y


def test_identified_from_eq15_rederives_for_a_new_geometry() -> None:
    geometry = parameter_set("table_i", m_heli=1.5, J_eqp=0.05)
    p = identified_from_eq15(geometry)
    assert p.m_heli == 1.5 and p.J_eqp == 0.05
    assert p.K_pp / p.J_pitch == pytest.approx(paper.EQ15_NUM[0][0])
    assert p.K_yy / p.J_yaw(0.0) == pytest.approx(paper.EQ15_NUM[1][1])


def test_mapping_round_trip_and_refusals() -> None:
    p = parameter_set("identified")
    assert HeliParams.from_mapping(p.as_dict()) == p
    values = p.as_dict()
    del values["g"]
    with pytest.raises(ValueError, match=r"^g: missing"):
        HeliParams.from_mapping(values)
    with pytest.raises(ValueError, match=r"^extra: unknown"):
        HeliParams.from_mapping({**p.as_dict(), "extra": 1.0})
