"""A package's parameter table (:class:`heli_contract.parameters.ParameterInfo` rows) as
the node runtime's declarations (:class:`node_runtime.ParameterSpec`)."""

from __future__ import annotations

from collections.abc import Iterable

from heli_contract.parameters import ParameterInfo
from node_runtime import ParameterSpec

__all__ = ["parameter_specs"]


def parameter_specs(table: Iterable[ParameterInfo]) -> tuple[ParameterSpec, ...]:
    """One :class:`~node_runtime.ParameterSpec` per row, in the table's order."""
    return tuple(ParameterSpec(row.name, row.default, row.description, range=row.range,
                               read_only=row.read_only) for row in table)
