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

__all__ = ["ParameterInfo", "defaults", "parameter_map"]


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
