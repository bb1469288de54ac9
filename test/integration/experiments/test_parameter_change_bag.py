"""A recorded run with a scheduled parameter change: the bag's diagnostics show the new
strategy from the change's sample on, and run.yaml lists the change among the events."""

from __future__ import annotations

import yaml

from experiments.bag import typestore
from experiments.recording import record_run
from experiments.runner import run_controller
from experiments.scenario_file import resolve_scenario


def test_the_bag_shows_the_switched_strategy_from_its_sample_on(tmp_path):
    from rosbags.rosbag2 import Reader

    sc = resolve_scenario("switch_strategy")
    bag = record_run(run_controller(sc, sc.controllers[0]), tmp_path)
    ts = typestore()
    strategies: dict[int, str] = {}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for _, stamp, data in reader.messages(connections=conns):
            msg = ts.deserialize_cdr(data, conns[0].msgtype)
            values = {kv.key: kv.value for kv in msg.status[0].values}
            strategies[stamp] = values["strategy"]
    switch_ns = 5_000_000_000
    assert len(strategies) == sc.n_steps
    assert {s for t, s in strategies.items() if t < switch_ns} == {"solidary"}
    assert {s for t, s in strategies.items() if t >= switch_ns} == {"selfish"}
    info = yaml.safe_load((bag / "run.yaml").read_text(encoding="utf-8"))
    assert {"at": 5.0, "kind": "parameters", "values": {"strategy": "selfish"}} in (
        info["scenario"]["events"])
