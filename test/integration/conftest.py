"""Fixtures for tests that start real processes: a Zenoh router on a free loopback port, a
session config pointing at it, node processes that are always killed.

Every test module gets its own router (``zenoh_router`` entry point, a real process) and
its own ROS domain id, so concurrent runs on the same machine cannot see each other.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from node_runtime.embedded.session import write_session_config_file

PY = sys.executable


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A child process whose stdout/stderr lines are collected by reader threads."""

    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        self.args = args
        self.popen = subprocess.Popen(args, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, bufsize=1)
        self.lines: list[str] = []
        self._cond = threading.Condition()
        self._threads = [threading.Thread(target=self._read, args=(s,), daemon=True)
                         for s in (self.popen.stdout, self.popen.stderr)]
        for t in self._threads:
            t.start()

    def _read(self, stream: Any) -> None:
        for line in stream:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()

    def wait_for(self, pattern: str, timeout: float = 10.0, count: int = 1) -> list[str]:
        """Wait until ``count`` lines match ``pattern``; AssertionError with the output."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                hits = [line for line in self.lines if regex.search(line)]
                if len(hits) >= count:
                    return hits
                remaining = deadline - time.monotonic()
                if remaining <= 0 or (self.popen.poll() is not None and not
                                      any(t.is_alive() for t in self._threads)):
                    raise AssertionError(
                        f"{pattern!r} x{count} not seen from {self.args[-3:]} within "
                        f"{timeout} s (exit {self.popen.poll()}); output:\n"
                        + "\n".join(self.lines[-40:]))
                self._cond.wait(min(remaining, 0.1))

    def matching(self, pattern: str) -> list[str]:
        regex = re.compile(pattern)
        with self._cond:
            return [line for line in self.lines if regex.search(line)]

    def stop(self, sig: int = signal.SIGINT, timeout: float = 5.0) -> int:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        for t in self._threads:
            t.join(2)
        return self.popen.returncode

    def kill(self) -> None:
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait(5)


class Router:
    def __init__(self, port: int, env: dict[str, str]) -> None:
        self.port = port
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self._env = env
        self.proc: Proc | None = None

    def start(self) -> None:
        self.proc = Proc([PY, "-m", "node_runtime.router", "--listen", self.endpoint],
                         self._env)
        self.proc.wait_for("zenoh_router: ready", timeout=15)

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.stop(signal.SIGTERM)
            self.proc = None


class Harness:
    """Everything a process test needs: env, router, process spawning, the CLI."""

    def __init__(self, tmp: Path, domain_id: int) -> None:
        self.port = free_port()
        self.domain_id = domain_id
        self.config = write_session_config_file(
            tmp / "session.json5", [f"tcp/127.0.0.1:{self.port}"], listen=["tcp/127.0.0.1:0"])
        self.env = dict(os.environ)
        self.env.update({
            "ZENOH_SESSION_CONFIG_URI": str(self.config),
            "ROS_DOMAIN_ID": str(domain_id),
            "NODE_RUNTIME": "embedded",
            "PYTHONUNBUFFERED": "1",
            "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1",
        })
        self.env.pop("ZENOH_ROUTER_CONFIG_URI", None)
        self.env.pop("ZENOH_CONFIG_OVERRIDE", None)
        self.router = Router(self.port, self.env)
        self.procs: list[Proc] = []
        self.tmp = tmp

    def spawn(self, *args: str) -> Proc:
        proc = Proc([PY, *args], self.env)
        self.procs.append(proc)
        return proc

    def node(self, name: str, *ros_args: str) -> Proc:
        """A demo node (``python -m node_runtime.demo NAME --ros-args ...``)."""
        extra = ["--ros-args", *ros_args] if ros_args else []
        return self.spawn("-m", "node_runtime.demo", name, *extra)

    def run(self, package: str, executable: str, *args: str) -> Proc:
        """An installed executable started as ``ros2z run PACKAGE EXECUTABLE ARGS...``
        (the lookup ``ros2 run`` does)."""
        return self.spawn("-m", "node_runtime.cli", "run", package, executable, *args)

    def ros2z(self, *args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
        return subprocess.run([PY, "-m", "node_runtime.cli", *args], env=self.env,
                              capture_output=True, text=True, timeout=timeout)

    def wait_graph(self, predicate: Callable[[list[str]], bool], verb: tuple[str, ...] =
                   ("node", "list"), timeout: float = 10.0) -> list[str]:
        """Poll ``ros2z <verb>`` until ``predicate(lines)``; AssertionError otherwise."""
        deadline = time.monotonic() + timeout
        while True:
            out = self.ros2z("--timeout", "1", *verb)
            lines = out.stdout.split()
            if predicate(lines):
                return lines
            if time.monotonic() > deadline:
                raise AssertionError(f"graph condition not met; last `ros2z {' '.join(verb)}`"
                                     f": {lines}\nstderr: {out.stderr}")
            time.sleep(0.2)

    def cleanup(self) -> None:
        for proc in self.procs:
            proc.kill()
        self.router.stop()


@pytest.fixture(scope="module")
def harness(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Harness]:
    """A router process on a free port plus an environment pointing at it (per module)."""
    h = Harness(tmp_path_factory.mktemp("zenoh"), domain_id=100 + os.getpid() % 100)
    h.router.start()
    try:
        yield h
    finally:
        h.cleanup()


@pytest.fixture
def procs(harness: Harness) -> Iterator[Harness]:
    """The module's harness; processes spawned in the test are killed when it ends."""
    before = len(harness.procs)
    try:
        yield harness
    finally:
        for proc in harness.procs[before:]:
            proc.kill()
        del harness.procs[before:]


@pytest.fixture
def make_harness(tmp_path: Path) -> Iterator[Callable[[int], Harness]]:
    """Build a private harness (own router port) for tests that stop/restart the router."""
    made: list[Harness] = []

    def make(domain_id: int) -> Harness:
        h = Harness(tmp_path, domain_id)
        made.append(h)
        return h

    try:
        yield make
    finally:
        for h in made:
            h.cleanup()
