"""``./reproduce`` through the node graph equals ``./reproduce --in-process``: the same bags
with joint_states within 1e-9 rad, and the same Table II rows in metrics.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from experiments.bag_reader import read_run_bag

# The whole reproduction, twice (graph and in process): more than the default 300 s on a
# loaded machine.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]


def test_graph_and_in_process_give_the_same_bags(both_reproductions: Any) -> None:
    graph, fast, _ = both_reproductions
    names = sorted(p.name for p in (fast / "bags").iterdir())
    assert sorted(p.name for p in (graph / "bags").iterdir()) == names
    assert len(names) == 8  # exp1: 2, exp2: 3, exp2 on Table I: 3
    for name in names:
        a, b = read_run_bag(graph / "bags" / name), read_run_bag(fast / "bags" / name)
        assert a.position.shape == b.position.shape, name
        assert np.max(np.abs(a.position - b.position)) <= 1e-9, name
        assert np.max(np.abs(a.command - b.command)) <= 1e-9, name
        assert a.info["controller"]["config"] == b.info["controller"]["config"], name


def test_graph_and_in_process_give_the_same_table_ii(both_reproductions: Any) -> None:
    graph, fast, _ = both_reproductions
    rows = [json.loads((d / "metrics.json").read_text())["table2"] for d in (graph, fast)]
    assert len(rows[0]) == 3
    assert rows[0] == rows[1]
    for d in (graph, fast):
        assert (d / "report.md").is_file()
        assert any((Path(d) / "figures").glob("*.png"))


def test_the_graph_run_reports_progress_per_run(both_reproductions: Any) -> None:
    _, _, err = both_reproductions
    done = [line for line in err.splitlines() if line.startswith("run_experiment.sh: ")
            and ": done, bag " in line]
    assert len(done) == 8
