"""Fixtures for the node runtime's tests: in-process routers and contexts. The process
harness (a router process per module, node processes that are always killed) is in
``test/integration/conftest.py``."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from node_runtime.embedded.session import write_session_config_file


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def inproc_router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """A router inside the test process (fast) and a session config pointing at it."""
    import zenoh

    from node_runtime.embedded.session import router_config

    port = free_port()
    router = zenoh.open(router_config([f"tcp/127.0.0.1:{port}"], env={}))
    config = write_session_config_file(tmp_path_factory.mktemp("zenoh") / "session.json5",
                                       [f"tcp/127.0.0.1:{port}"], listen=["tcp/127.0.0.1:0"])
    try:
        yield {"port": port, "config": config, "router": router,
               "domain_id": 200 + os.getpid() % 50}
    finally:
        router.close()


def _initialised_context(inproc_router: dict[str, Any]) -> Iterator[Any]:
    from node_runtime.embedded import Context

    ctx = Context()
    ctx.init(["test"], domain_id=inproc_router["domain_id"], install_signal_handlers=False)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


@pytest.fixture
def context(inproc_router: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """An initialised embedded Context of its own (no signal handlers), shut down after."""
    monkeypatch.setenv("ZENOH_SESSION_CONFIG_URI", str(inproc_router["config"]))
    monkeypatch.setenv("ZENOH_ROUTER_CHECK_ATTEMPTS", "-1")
    monkeypatch.delenv("ZENOH_CONFIG_OVERRIDE", raising=False)
    yield from _initialised_context(inproc_router)


@pytest.fixture
def remote(inproc_router: dict[str, Any], context: Any) -> Iterator[Any]:
    """A second initialised Context in this process beside ``context``: its own Zenoh
    session, so remote to it (no intra-process delivery between the two)."""
    yield from _initialised_context(inproc_router)


def spin_until(executor: Any, predicate: Callable[[], bool], timeout: float = 5.0) -> bool:
    """Spin ``executor`` until ``predicate()`` or the timeout; returns the predicate."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


@pytest.fixture
def spin() -> Callable[..., bool]:
    return spin_until
