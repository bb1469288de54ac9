"""scripts/replay_bag.sh: an in-process bag's joint_states, setpoint and disturbance played
in lockstep into an epsac_node with the bag's own configuration give the bag's
motor_voltages again."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from experiments.bag_reader import read_run_bag

pytestmark = pytest.mark.slow


def test_replaying_a_bag_into_its_own_controller_reproduces_its_commands(
        scripts: Any, tmp_path: Path) -> None:
    from experiments.recording import record_run
    from experiments.runner import run_controller
    from experiments.scenario_file import resolve_scenario

    scenario = resolve_scenario("smoke")
    bag = record_run(run_controller(scenario, scenario.controller("selfish-constrained")),
                     tmp_path / "in_process" / "bags")
    done = scripts.run("replay_bag.sh", str(bag), "--controller", "selfish-constrained",
                       "--out", str(tmp_path / "replay"))
    assert done.returncode == 0, done.stderr
    replays = list((tmp_path / "replay" / "bags").iterdir())
    assert len(replays) == 1
    recorded, replayed = read_run_bag(bag), read_run_bag(replays[0])
    assert np.array_equal(recorded.command_stamps_ns, replayed.command_stamps_ns[
        :recorded.command_stamps_ns.size])
    n = recorded.command.shape[0]
    assert np.max(np.abs(replayed.command[:n] - recorded.command)) <= 1e-9
    assert "largest |motor_voltages - recorded|" in done.stderr


def test_a_refused_spec_is_one_line_and_starts_nothing(scripts: Any, tmp_path: Path) -> None:
    from experiments.recording import record_run
    from experiments.runner import run_controller
    from experiments.scenario_file import resolve_scenario

    scenario = resolve_scenario("smoke")
    bag = record_run(run_controller(scenario, scenario.controller("lqr")), tmp_path / "b")
    done = scripts.run("replay_bag.sh", str(bag), "--controller", "epsac:N2=0")
    assert done.returncode != 0
    assert "graph_plan: error: " in done.stderr and "N2" in done.stderr
    assert "starting zenoh_router" not in done.stderr
