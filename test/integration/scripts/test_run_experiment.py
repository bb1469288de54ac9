"""scripts/run_experiment.sh: a scenario through the node graph, as a user runs it."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from experiments.bag_reader import read_run_bag

pytestmark = pytest.mark.slow


def test_smoke_through_the_graph_equals_the_in_process_run(scripts: Any, tmp_path: Path,
                                                          in_process_positions: Any) -> None:
    out = tmp_path / "smoke"
    done = scripts.run("run_experiment.sh", "smoke", "--controller", "lqr", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "starting zenoh_router" in done.stderr  # none answered on the free port
    bag = out / "bags" / "smoke__lqr"
    data = read_run_bag(bag)
    assert data.info["run"] == "smoke__lqr"
    expected = in_process_positions("smoke", "lqr")
    assert data.position.shape == expected.shape
    assert np.max(np.abs(data.position - expected)) <= 1e-9
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["runs"]) == ["smoke__lqr"]
    assert (out / "report.md").is_file()
    assert any((out / "figures").glob("*.png"))


def test_a_node_refusing_its_parameter_fails_the_script_with_its_last_lines(
        scripts: Any, tmp_path: Path) -> None:
    done = scripts.run("run_experiment.sh", "smoke", "--controller", "lqr", "--out",
                       str(tmp_path / "bad"), "--no-report", "-p", "heli_sim:mode:=fast")
    assert done.returncode != 0
    assert "heli_sim exited" in done.stderr
    assert "mode:=fast" in done.stderr  # the node's own line, from its log
    assert not (tmp_path / "bad" / "metrics.json").exists()


def test_sigint_to_the_script_leaves_no_process_behind(scripts: Any, tmp_path: Path,
                                                       wait_until: Any, live_pids: Any,
                                                       left_behind: Any) -> None:
    out = tmp_path / "stopped"
    proc = scripts.start("run_experiment.sh", "smoke", "--controller", "lqr", "--out",
                         str(out))
    log = out / "logs" / "smoke__lqr" / "heli_sim.log"
    wait_until(lambda: log.is_file(), 120, "heli_sim started by the script")
    assert len(live_pids(proc.pid)) >= 4  # the script, router, recorder, controller, ...
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert "interrupted" in err
    assert left_behind(proc.pid) == []
