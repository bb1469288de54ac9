"""Fixtures of the recorder and player tests: the test process as a node of the graph (the
embedded runtime in this process, on the module's router: the real middleware), and a
small in-process bag to play."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from node_runtime.embedded import Context, Node, SingleThreadedExecutor


class Live:
    """Nodes of the test process on one executor, spun by the test itself (every callback
    runs inside :meth:`spin_until` / :meth:`spin_for`, on the test's thread)."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        self.nodes: list[Node] = []

    def node(self, name: str, **kwargs: Any) -> Node:
        node = Node(name, context=self.context, **kwargs)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, predicate: Callable[[], object], timeout: float, what: str) -> None:
        """Spin until ``predicate()``; AssertionError naming ``what`` after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"{what}: not within {timeout} s")
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def close(self) -> None:
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture
def live(harness: Any, monkeypatch: pytest.MonkeyPatch) -> Iterator[Live]:
    """The test process as a node host on the module's router and domain."""
    monkeypatch.setenv("ZENOH_SESSION_CONFIG_URI", str(harness.config))
    monkeypatch.setenv("ZENOH_ROUTER_CHECK_ATTEMPTS", "-1")
    monkeypatch.delenv("ZENOH_CONFIG_OVERRIDE", raising=False)
    context = Context()
    context.init(["test"], domain_id=harness.domain_id, install_signal_handlers=False)
    hosted = Live(context)
    try:
        yield hosted
    finally:
        hosted.close()
        context.try_shutdown()


def _bag_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """``{topic: [(log time, CDR bytes), ...]}`` of a bag, in recorded order (rosbags)."""
    from rosbags.rosbag2 import Reader

    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with Reader(bag) as reader:
        for conn, t, data in reader.messages():
            out[conn.topic].append((t, bytes(data)))
    return out


@pytest.fixture(scope="session")
def bag_messages() -> Callable[[Path], dict[str, list[tuple[int, bytes]]]]:
    """Read a bag's messages per topic: ``bag_messages(path)``."""
    return _bag_messages


@pytest.fixture(scope="module")
def smoke_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The in-process bag of the smoke scenario's LQR run (``heli-experiments run smoke``)."""
    from experiments.recording import record_run
    from experiments.runner import run_controller
    from experiments.scenario_file import resolve_scenario

    scenario = resolve_scenario("smoke")
    result = run_controller(scenario, scenario.controller("lqr"))
    return record_run(result, tmp_path_factory.mktemp("bags"))
