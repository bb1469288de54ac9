"""Fixtures shared by every test directory.

Layout: ``test/core/`` holds the pure-Python tests of the cores (numpy, scipy, osqp and
PyYAML only); ``run-tests`` runs them twice, in ``.venv`` and in ``.venv-jazzy`` (ROS 2
Jazzy's numpy 1.26 / scipy 1.11). ``test/integration/`` holds everything that needs the
rest (rosbags, mcap, zenoh, matplotlib, colcon, real processes).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Modules marked ``slow`` run first (those with a longer ``timeout`` mark before the
    others), in collection order otherwise: on parallel workers (``run-tests``) the long
    process tests then overlap the many short ones instead of running alone at the end."""
    def key(item: pytest.Item) -> tuple[bool, float]:
        timeout = item.get_closest_marker("timeout")
        return (item.get_closest_marker("slow") is None,
                -float(timeout.args[0]) if timeout and timeout.args else 0.0)

    items.sort(key=key)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root (the colcon workspace root)."""
    return REPO_ROOT


def _wait_until(predicate: Callable[[], object], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not within {timeout} s")
        time.sleep(0.02)


@pytest.fixture(scope="session")
def wait_until() -> Callable[[Callable[[], object], float, str], None]:
    """A bounded wait for process tests: ``wait_until(predicate, timeout, what)`` polls
    ``predicate`` every 20 ms and fails naming ``what`` if it is not true within
    ``timeout`` s."""
    return _wait_until


@pytest.fixture
def start_session() -> Iterator[Callable[..., subprocess.Popen[Any]]]:
    """Start a process in a session (and process group) of its own:
    ``start_session(argv, **popen_kwargs)``. Any still running when the test ends is
    killed with its whole group, so no process is left behind."""
    started: list[subprocess.Popen[Any]] = []

    def start(argv: list[str], **kwargs: Any) -> subprocess.Popen[Any]:
        proc = subprocess.Popen(argv, start_new_session=True, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
