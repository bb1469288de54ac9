"""The simulator node's parameter table (heli_sim.node_parameters): one source for the
declarations, the parameter file and the loop's settings."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from heli_contract.parameters import parameter_map
from heli_sim.node_parameters import (
    DEFAULT_PARAMETERS,
    LOOP_PARAMETERS,
    PARAMETERS,
    PLANT_PARAMETERS,
    loop_settings_from_parameters,
    plant_config_from_parameters,
)
from heli_sim.sim_loop import LoopSettings

#: What may not change while the node runs (the rest takes effect at the next step).
READ_ONLY = {"parameter_set", "Ts", "substeps", "initial_state", "seed", "mode"}


def test_the_table_lists_every_parameter_once_with_a_description() -> None:
    table = parameter_map(PARAMETERS)  # raises on a name listed twice
    assert list(table) == [row.name for row in PLANT_PARAMETERS + LOOP_PARAMETERS]
    assert dict(DEFAULT_PARAMETERS) == {row.name: row.default for row in PARAMETERS}
    for row in PARAMETERS:
        assert row.description, row.name
        if row.range is not None:
            assert row.range[0] <= row.default <= row.range[1], row.name


def test_read_only_parameters_are_those_that_cannot_change_while_running() -> None:
    assert {row.name for row in PARAMETERS if row.read_only} == READ_ONLY


def test_the_parameter_file_marks_the_read_only_parameters(repo_root: Path) -> None:
    lines = (repo_root / "src/heli_sim/config/heli_sim.yaml").read_text().splitlines()
    marked = {line.split(":")[0].strip() for line in lines
              if "# (ro)" in line and not line.lstrip().startswith("#")}
    assert marked == READ_ONLY


def test_the_loop_settings_defaults_are_the_tables() -> None:
    settings = loop_settings_from_parameters({})
    assert settings == LoopSettings(
        mode=DEFAULT_PARAMETERS["mode"],
        lockstep_timeout=DEFAULT_PARAMETERS["lockstep_timeout"],
        lockstep_resend=DEFAULT_PARAMETERS["lockstep_resend"],
        watchdog_timeout=DEFAULT_PARAMETERS["watchdog_timeout"],
        safe_voltages=tuple(DEFAULT_PARAMETERS["safe_voltages"]),
        startup_timeout=DEFAULT_PARAMETERS["startup_timeout"])
    assert settings.safe_voltages == (0.0, 0.0) and settings.mode == "lockstep"
    assert loop_settings_from_parameters(dict(DEFAULT_PARAMETERS)) == settings


@pytest.mark.parametrize(("key", "value"), [
    ("mode", "fast"), ("lockstep_timeout", 0.0), ("watchdog_timeout", math.nan),
    ("safe_voltages", [0.0]), ("startup_timeout", -1.0), ("modes", "lockstep"),
])
def test_refused_loop_parameters_are_named(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"^{key}:") as err:
        loop_settings_from_parameters({key: value})
    assert err.value.field == key  # type: ignore[attr-defined]


def test_the_plant_config_ignores_the_loop_parameters() -> None:
    config = plant_config_from_parameters(dict(DEFAULT_PARAMETERS, mode="realtime",
                                               noise_enabled=True))
    assert config.noise_std == (0.001, 0.001) and config.Ts == 0.01
