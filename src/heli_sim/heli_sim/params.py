"""Physical parameters of the 2-DOF helicopter and the two named parameter sets.

Two sets are offered because the paper's Table I and its transfer matrix (15) do not
describe the same plant (``docs/model.md``, docs/paper-errata.md §2-3):

``table_i``
    Table I as printed, with its unit typos fixed (``l_cm`` in metres, ``B_p``/``B_y``
    in N·m·s/rad). This is the plant the paper says its controllers ran on.
``identified``
    Table I's geometry (``J_eqp``, ``J_eqy``, ``m_heli``, ``l_cm``, ``g``) with the thrust
    gains and the damping chosen so that the linearisation of eqs (13)-(14) at
    ``θ = 0`` reproduces eq (15) exactly: ``K_ij = b_ij · J_i`` and ``B_i = a_i · J_i``
    with ``J_pitch = J_eqp + m l²`` and ``J_yaw(θ=0) = J_eqy + m l²``.

Every value is derived at call time from :mod:`heli_contract.paper`; nothing derived is
stored.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from heli_contract import paper
from heli_contract.validation import FieldError, as_float, refuse_unknown_fields

__all__ = ["PARAMETER_SETS", "HeliParams", "identified_from_eq15", "parameter_set"]

# Fields that must be strictly positive, and those that must be non-negative.
_POSITIVE = ("J_eqp", "J_eqy", "m_heli", "l_cm", "g")
_NON_NEGATIVE = ("B_p", "B_y")

_UNITS: Mapping[str, str] = MappingProxyType(
    {
        "J_eqp": "kg·m²",
        "J_eqy": "kg·m²",
        "m_heli": "kg",
        "l_cm": "m",
        "K_pp": "N·m/V",
        "K_py": "N·m/V",
        "K_yp": "N·m/V",
        "K_yy": "N·m/V",
        "B_p": "N·m·s/rad",
        "B_y": "N·m·s/rad",
        "g": "m/s²",
    }
)


@refuse_unknown_fields("HeliParams")
@dataclass(frozen=True)
class HeliParams:
    """Parameters of eqs (13)-(14), SI units (see :data:`UNITS`).

    Attributes:
        J_eqp: Equivalent moment of inertia about the pitch axis, kg·m².
        J_eqy: Equivalent moment of inertia about the yaw axis, kg·m².
        m_heli: Mass of the moving body, kg.
        l_cm: Distance from the pitch axis to the centre of mass, m.
        K_pp: Thrust torque on pitch from the pitch motor, N·m/V.
        K_py: Thrust torque on pitch from the yaw motor, N·m/V.
        K_yp: Thrust torque on yaw from the pitch motor, N·m/V.
        K_yy: Thrust torque on yaw from the yaw motor, N·m/V.
        B_p: Viscous damping about the pitch axis, N·m·s/rad.
        B_y: Viscous damping about the yaw axis, N·m·s/rad.
        g: Gravitational acceleration, m/s².

    Every field must be finite; inertias, mass, length and ``g`` must be positive and
    the damping non-negative. A refused value raises
    :class:`~heli_contract.validation.FieldError` naming the field.
    """

    J_eqp: float
    J_eqy: float
    m_heli: float
    l_cm: float
    K_pp: float
    K_py: float
    K_yp: float
    K_yy: float
    B_p: float
    B_y: float
    g: float

    #: Unit of each field, for reports.
    UNITS = _UNITS

    def __post_init__(self) -> None:
        values = {
            f.name: as_float(
                f.name,
                getattr(self, f.name),
                positive=f.name in _POSITIVE,
                nonneg=f.name in _NON_NEGATIVE,
                unit=_UNITS[f.name],
            )
            for f in dataclasses.fields(self)
        }
        for name, number in values.items():
            object.__setattr__(self, name, number)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the fields, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, float]) -> HeliParams:
        """Build from a mapping holding exactly the fields; unknown or missing ones are refused."""
        names = cls.field_names()
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise FieldError(
                unknown[0], f"{unknown[0]}: unknown parameter (known: {', '.join(names)})",
                values[unknown[0]],
            )
        missing = [n for n in names if n not in values]
        if missing:
            raise FieldError(missing[0], f"{missing[0]}: missing parameter")
        return cls(**{n: values[n] for n in names})

    def replace(self, **fields: float) -> HeliParams:
        """A copy with ``fields`` replaced, validated as a whole (nothing half-applied)."""
        names = self.field_names()
        for name in fields:
            if name not in names:
                raise FieldError(name, f"{name}: unknown parameter (known: {', '.join(names)})",
                                 fields[name])
        return dataclasses.replace(self, **fields)

    def as_dict(self) -> dict[str, float]:
        """The fields as a plain ``dict`` of floats, in declaration order."""
        return {n: float(getattr(self, n)) for n in self.field_names()}

    @property
    def J_pitch(self) -> float:
        """Total pitch inertia ``J_eqp + m l²`` of eq (13), kg·m²."""
        return self.J_eqp + self.m_heli * self.l_cm**2

    def J_yaw(self, theta: float = 0.0) -> float:
        """Total yaw inertia ``J_eqy + m l² cos²θ`` of eq (14) at pitch ``theta``, kg·m²."""
        return self.J_eqy + self.m_heli * self.l_cm**2 * math.cos(theta) ** 2


def _table_i() -> HeliParams:
    """Table I as printed (units fixed, see :data:`heli_contract.paper.TABLE_I`)."""
    return HeliParams.from_mapping(paper.TABLE_I)


def identified_from_eq15(geometry: HeliParams) -> HeliParams:
    """Gains and damping implied by eq (15) for ``geometry`` (docs/paper-errata.md §2).

    Linearising eqs (13)-(14) at rest at ``θ = 0`` gives, per row ``i`` (pitch, yaw),
    ``b_ij = K_ij / J_i`` and ``a_i = B_i / J_i`` with ``J_pitch = J_eqp + m l²`` and
    ``J_yaw = J_eqy + m l²``. Solving for ``K_ij`` and ``B_i`` with eq (15)'s ``b_ij``,
    ``a_i`` gives the returned parameters; the inertias, mass, length and ``g`` are
    those of ``geometry``.
    """
    j_rows = (geometry.J_pitch, geometry.J_yaw(0.0))
    num, pole = paper.EQ15_NUM, paper.EQ15_POLE
    return geometry.replace(
        K_pp=num[0][0] * j_rows[0],
        K_py=num[0][1] * j_rows[0],
        K_yp=num[1][0] * j_rows[1],
        K_yy=num[1][1] * j_rows[1],
        B_p=pole[0] * j_rows[0],
        B_y=pole[1] * j_rows[1],
    )


def _identified() -> HeliParams:
    """Table I's geometry with the gains and damping of eq (15)."""
    return identified_from_eq15(_table_i())


_BUILDERS: Mapping[str, Callable[[], HeliParams]] = MappingProxyType(
    {"table_i": _table_i, "identified": _identified}
)

#: Names accepted by :func:`parameter_set`.
PARAMETER_SETS: tuple[str, ...] = tuple(_BUILDERS)


def parameter_set(name: str, **overrides: float) -> HeliParams:
    """The named parameter set (``"table_i"`` or ``"identified"``), fields overridden.

    Overrides replace the set's final values: ``parameter_set("identified", m_heli=1.5)``
    keeps the identified gains and changes only the mass (a plant/model mismatch), it
    does not re-derive the gains from the new geometry (use
    :func:`identified_from_eq15` for that).

    Raises:
        FieldError: unknown set name (``.field`` is ``"parameter_set"``), unknown
            field, or an invalid value (``.field`` names the field).
    """
    try:
        builder = _BUILDERS[name]
    except (KeyError, TypeError):
        raise FieldError(
            "parameter_set",
            f"parameter_set: unknown set {name!r} (known: {', '.join(PARAMETER_SETS)})",
            name,
        ) from None
    return builder().replace(**overrides)
