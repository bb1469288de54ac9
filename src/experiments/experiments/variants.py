"""Variants of a scenario that the paper reproduction runs besides the shipped ones."""

from __future__ import annotations

import dataclasses

from experiments.scenario import PlantSpec, Scenario

__all__ = ["TABLE_I_SUFFIX", "table_i_variant"]

TABLE_I_SUFFIX = "_table_i"


def table_i_variant(scenario: Scenario) -> Scenario:
    """``scenario`` on the printed Table I plant, named ``<name>_table_i``."""
    plant = PlantSpec(parameter_set="table_i", overrides={}, v_min=scenario.plant.v_min,
                      v_max=scenario.plant.v_max)
    return dataclasses.replace(scenario, name=scenario.name + TABLE_I_SUFFIX, plant=plant,
                               description=scenario.description + " (extra: Table I plant)")
