"""Fixtures of the shell scripts' tests: each script runs as a user starts it, in a session
of its own, with its own router endpoint (a free port: the script starts the router) and
ROS domain; every process of that session is killed when the test ends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

_DOMAINS = iter(range(150 + os.getpid() % 50, 10_000))


def session_pids(sid: int) -> list[int]:
    """The processes of session ``sid`` still alive (from /proc, zombies excluded)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(entry.name))
    return pids


def kill_session(sid: int) -> None:
    """SIGKILL to every process of session ``sid`` still alive."""
    for pid in session_pids(sid):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def processes_left_behind(sid: int) -> list[int]:
    """The processes of session ``sid`` still alive once its leader has exited (at most
    10 s for the last ones to end)."""
    deadline = time.monotonic() + 10
    while session_pids(sid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return session_pids(sid)


@dataclass
class Scripts:
    """Run ``scripts/NAME`` with an environment of its own."""

    root: Path
    env: dict[str, str]
    started: list[subprocess.Popen[Any]]

    def start(self, name: str, *args: str) -> subprocess.Popen[str]:
        return self.spawn(str(self.root / "scripts" / name), *args)

    def spawn(self, *argv: str) -> subprocess.Popen[str]:
        """``argv`` in a session of its own (killed whole when the test ends)."""
        proc = subprocess.Popen(list(argv), env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        self.started.append(proc)
        return proc

    def run(self, name: str, *args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
        proc = self.start(name, *args)
        out, err = proc.communicate(timeout=timeout)
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def scripts(repo_root: Path, tmp_path: Path) -> Iterator[Scripts]:
    """The scripts with a free router endpoint and domain of their own."""
    env = dict(os.environ)
    for key in ("ZENOH_SESSION_CONFIG_URI", "ZENOH_ROUTER_CONFIG_URI", "ZENOH_CONFIG_OVERRIDE"):
        env.pop(key, None)
    env.update({"HELI_ROUTER_ENDPOINT": f"tcp/127.0.0.1:{_free_port()}",
                "ROS_DOMAIN_ID": str(next(_DOMAINS)), "NODE_RUNTIME": "embedded",
                "HELI_USE_ROS2": "0", "HELI_PYTHON": sys.executable,
                "PYTHONUNBUFFERED": "1", "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1"})
    hosted = Scripts(repo_root, env, [])
    try:
        yield hosted
    finally:
        for proc in hosted.started:
            kill_session(proc.pid)
            if proc.poll() is None:
                proc.wait(10)


@pytest.fixture(scope="session")
def live_pids() -> Any:
    """``live_pids(sid)``: the processes of a session still alive."""
    return session_pids


@pytest.fixture(scope="session")
def left_behind() -> Any:
    """``left_behind(sid)``: the processes of a session still alive once its leader has
    exited (at most 10 s for the last ones to end)."""
    return processes_left_behind


@pytest.fixture(scope="session")
def in_process_positions() -> Any:
    """``positions(scenario, controller)``: the in-process run's joint_states positions."""
    from experiments.runner import run_controller
    from experiments.scenario_file import resolve_scenario

    def positions(scenario: str, controller: str) -> np.ndarray:
        sc = resolve_scenario(scenario)
        return run_controller(sc, sc.controller(controller)).data.position

    return positions


@pytest.fixture(scope="session")
def both_reproductions(repo_root: Path, tmp_path_factory: pytest.TempPathFactory
                       ) -> tuple[Path, Path, str]:
    """``./reproduce`` (the node graph) and ``./reproduce --in-process`` into two
    directories, once per session (the graph's takes about two minutes here): the two
    directories and the graph run's stderr."""
    base = tmp_path_factory.mktemp("reproduce")
    env = dict(os.environ)
    for key in ("ZENOH_SESSION_CONFIG_URI", "ZENOH_ROUTER_CONFIG_URI", "ZENOH_CONFIG_OVERRIDE"):
        env.pop(key, None)
    env.update({"ROS_DOMAIN_ID": str(next(_DOMAINS)), "NODE_RUNTIME": "embedded",
                "HELI_USE_ROS2": "0", "PYTHONUNBUFFERED": "1",
                "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1"})
    graph = subprocess.Popen([str(repo_root / "reproduce"), "--out", str(base / "graph")],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
    try:
        _, err = graph.communicate(timeout=900)
    finally:
        kill_session(graph.pid)
    assert graph.returncode == 0, err
    fast = subprocess.run([str(repo_root / "reproduce"), "--in-process", "--quiet", "--out",
                           str(base / "in_process")], env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    assert fast.returncode == 0, fast.stderr
    return base / "graph", base / "in_process", err
