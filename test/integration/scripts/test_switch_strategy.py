"""scripts/switch_strategy.sh: the strategy switched from the shell in a live (real-time)
run; the bag shows the switch."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml
from rosbags.rosbag2 import Reader

pytestmark = pytest.mark.slow


#: s of the real-time run: the switch at 1 s needs a ``ros2z param set`` process started
#: and the node found before the run is over, which on a loaded machine takes seconds.
RUN_S = 6.0


def test_the_switch_from_the_shell_is_in_the_bag(scripts: Any, tmp_path: Path,
                                                 repo_root: Path) -> None:
    smoke = yaml.safe_load((repo_root / "src" / "experiments" / "config" / "scenarios" /
                            "smoke.yaml").read_text(encoding="utf-8"))
    smoke["duration"] = RUN_S  # the smoke scenario, run longer (its events and windows)
    scenario = tmp_path / "smoke.yaml"
    scenario.write_text(yaml.safe_dump(smoke), encoding="utf-8")
    out = tmp_path / "switch"
    done = scripts.run("switch_strategy.sh", "--scenario", str(scenario), "--controller",
                       "solidary-clipping", "--at", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "ros param set /epsac strategy selfish" in done.stderr
    bag = out / "bags" / "smoke__solidary-clipping"
    run = yaml.safe_load((bag / "run.yaml").read_text())
    changes = run["parameter_changes"]
    assert [c["values"] for c in changes] == [{"strategy": "selfish"}]
    assert changes[0]["at"] >= 1.0
    # The controller's diagnostics name the strategy: solidary before, selfish after.
    seen = []
    with Reader(bag) as reader:
        for conn, t, data in reader.messages():
            if conn.topic == "/diagnostics" and b"strategy" in bytes(data):
                seen.append((t, b"selfish" in bytes(data)))
    first_selfish = min(t for t, selfish in seen if selfish)
    assert not any(selfish for t, selfish in seen if t < first_selfish)
    assert any(not selfish for t, selfish in seen)
    assert first_selfish >= 1_000_000_000
    assert (out / "report.md").is_file()
