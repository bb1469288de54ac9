"""A node's parameters as a table of plain data: the one source of their declarations.

Each package that has a node lists its parameters once as :class:`ParameterInfo` rows
(name, default, description, range, whether it may change at run time). The node layer
turns the rows into ROS 2 parameter declarations with descriptors; the parameter files
under ``config/`` and the parameter tables of the docs are checked against, or made
from, the same rows (in the manner of generate_parameter_library, without generated
code).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["FieldInfo", "ParameterInfo", "config_table", "defaults", "parameter_map"]


@dataclass(frozen=True)
class ParameterInfo:
    """One ROS 2 parameter of a node.

    Attributes:
        name: Parameter name (``.`` separates levels, as in ``model_num.theta.v_mp``).
        default: Default value: bool, int, float, str, or a non-empty list of one of
            them (a ROS 2 parameter is never None, and its type is fixed by it).
        description: What it is, with its unit.
        range: ``(from, to)`` inclusive, for an int or float default only.
        read_only: Fixed once the node has started (``ParameterDescriptor.read_only``).
    """

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False


def defaults(table: Iterable[ParameterInfo]) -> dict[str, Any]:
    """``{name: default}`` of a table."""
    return {row.name: row.default for row in table}


def parameter_map(table: Iterable[ParameterInfo]) -> Mapping[str, ParameterInfo]:
    """``{name: row}`` of a table; a name given twice raises ``ValueError``."""
    out: dict[str, ParameterInfo] = {}
    for row in table:
        if row.name in out:
            raise ValueError(f"{row.name}: parameter listed twice")
        out[row.name] = row
    return out


@dataclass(frozen=True)
class FieldInfo:
    """How the parameters of one configuration field are described.

    A field can flatten to several parameters (``model_num`` to
    ``model_num.<output>.<input>``); ``description`` may name the parts of the parameter's
    name after the field as ``{0}``, ``{1}``, ... (``model_num.theta.v_mp``: ``{0}`` =
    ``theta``, ``{1}`` = ``v_mp``).

    Attributes:
        description: What it is, with its unit (a rule that no range can express, such
            as a bound on every element of an array, is stated here).
        range: ``(from, to)`` inclusive, for a scalar int or float field only.
        read_only: Fixed once the node has started.
    """

    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False


def config_table(parameters: Mapping[str, Any], fields: Mapping[str, FieldInfo],
                 owner: str) -> tuple[ParameterInfo, ...]:
    """The rows of a configuration's flat ROS 2 parameters, in their order.

    Args:
        parameters: ``name -> default``, what the default configuration's
            ``as_parameters()`` gives (so the defaults are the configuration class's).
        fields: The :class:`FieldInfo` of each field; a parameter belongs to the field
            its name starts with (up to the first ``.``).
        owner: The configuration's name, for the errors.

    Raises:
        ValueError: a field without a :class:`FieldInfo`, or one given for no field.
    """
    rows = []
    for name, default in parameters.items():
        field, *parts = name.split(".")
        info = fields.get(field)
        if info is None:
            raise ValueError(f"{name}: {owner} parameter of field {field!r} has no description")
        rows.append(ParameterInfo(name, default, info.description.format(*parts),
                                  info.range, info.read_only))
    unused = sorted(set(fields) - {name.split(".", 1)[0] for name in parameters})
    if unused:
        raise ValueError(f"{unused[0]}: described, but no {owner} parameter belongs to it")
    return tuple(rows)
