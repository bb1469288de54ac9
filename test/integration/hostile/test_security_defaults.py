"""Security defaults: the router's and the sessions' default listen endpoints are loopback
(the config objects, and a real session's listening sockets); nothing in src/ loads
pickles or marshal data, evaluates text, runs a shell, or reads YAML with a loader that
builds objects; the code generators that exec source build it from type-store field
names, which the .msg parser restricts to identifiers."""

from __future__ import annotations

import ast
import ipaddress
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from node_runtime.embedded.session import (
    DEFAULT_ROUTER_ENDPOINT,
    router_config,
    session_config,
)
from node_runtime.router import parse_endpoint

SRC = Path(__file__).resolve().parents[3] / "src"
#: Modules that exec generated source, and what the source is built from.
EXEC_GENERATORS = {
    "node_runtime/node_runtime/embedded/cdr.py": "the type store's field definitions",
    "node_runtime/node_runtime/embedded/messages.py": "the type store's field names",
    "node_runtime/node_runtime/embedded/message_copy.py": "the type's own field names",
    "node_runtime/node_runtime/embedded/serialization.py": "the type store's field names",
}
FORBIDDEN_MODULES = {"pickle", "cPickle", "dill", "marshal", "shelve", "jsonpickle"}
UNSAFE_YAML = {"load", "load_all", "unsafe_load", "unsafe_load_all", "full_load",
               "full_load_all"}


def _loopback(host: str) -> bool:
    """Whether every address ``host`` resolves to is a loopback address."""
    infos = socket.getaddrinfo(host, None)
    return bool(infos) and all(ipaddress.ip_address(i[4][0]).is_loopback for i in infos)


def _endpoints(config) -> list[str]:
    value = config.get_json("listen/endpoints")
    value = json.loads(value) if isinstance(value, str) else value
    return list(value.get("router", []) if isinstance(value, dict) else value)


def test_the_router_listens_on_loopback_unless_configured():
    endpoints = _endpoints(router_config(env={}))
    assert endpoints == [DEFAULT_ROUTER_ENDPOINT] == ["tcp/127.0.0.1:7447"]
    for endpoint in endpoints:
        assert _loopback(parse_endpoint(endpoint)[1])
    assert _endpoints(router_config(["tcp/0.0.0.0:1"], env={})) == ["tcp/0.0.0.0:1"]


def test_a_session_listens_on_loopback_unless_configured():
    endpoints = _endpoints(session_config(env={}))
    assert endpoints == ["tcp/localhost:0"]
    assert all(_loopback(parse_endpoint(e)[1]) for e in endpoints)


def _listening_inodes() -> dict[int, str]:
    """inode -> local address of every TCP socket of the system in LISTEN state."""
    out: dict[int, str] = {}
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            parts = line.split()
            if parts[3] != "0A":
                continue
            hexaddr = parts[1].split(":")[0]
            raw = bytes.fromhex(hexaddr)
            # /proc prints each 32-bit word in host (little-endian) order
            words = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            out[int(parts[9])] = str(ipaddress.ip_address(words if width == 32 else raw[::-1]))
    return out


def _socket_inodes(pid: str = "self") -> set[int]:
    """Inodes of the sockets process ``pid`` holds open."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def test_a_real_session_with_the_default_config_listens_only_on_loopback():
    """A Zenoh session opened with the node default config (no router to connect to):
    each socket this process listens on afterwards has a loopback address."""
    import zenoh

    before = _socket_inodes()
    session = zenoh.open(session_config(env={}, overrides={"connect/endpoints": []}))
    try:
        listening = _listening_inodes()
        mine = {i: listening[i] for i in _socket_inodes() - before if i in listening}
        assert mine, "the session listens on nothing"
        assert all(ipaddress.ip_address(a).is_loopback for a in mine.values()), mine
    finally:
        session.close()


def test_a_real_router_given_only_a_port_listens_only_on_loopback(start_session, wait_until):
    """`zenoh_router --port FREE`: the port changes, the host stays loopback; every socket
    the process listens on has a loopback address."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    proc = start_session([sys.executable, "-m", "node_runtime.router", "--port", str(port)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, ZENOH_ROUTER_CONFIG_URI="",
                                  ZENOH_CONFIG_OVERRIDE=""))
    line = proc.stdout.readline()  # the ready line (or EOF if it died)
    assert line.startswith("zenoh_router: ready") and f"127.0.0.1:{port}" in line, (
        line + proc.stderr.read() if proc.poll() is not None else line)

    def listening() -> dict[int, str]:
        table = _listening_inodes()
        return {i: table[i] for i in _socket_inodes(str(proc.pid)) if i in table}

    wait_until(lambda: listening(), 10.0, "the router's listening socket")
    mine = listening()
    assert all(ipaddress.ip_address(a).is_loopback for a in mine.values()), mine
    proc.terminate()
    proc.wait(timeout=15)


def _python_files() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if ".venv" not in p.parts)


def test_nothing_in_src_loads_pickles_evaluates_text_or_runs_a_shell():
    problems = []
    for path in _python_files():
        rel = path.relative_to(SRC).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            where = f"{rel}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Import):
                names = {a.name.split(".")[0] for a in node.names}
                problems += [f"{where}: imports {n}" for n in names & FORBIDDEN_MODULES]
            elif isinstance(node, ast.ImportFrom) and node.module:
                if node.module.split(".")[0] in FORBIDDEN_MODULES:
                    problems.append(f"{where}: imports from {node.module}")
            elif isinstance(node, ast.Call):
                func = node.func
                name = func.id if isinstance(func, ast.Name) else (
                    func.attr if isinstance(func, ast.Attribute) else "")
                owner = func.value.id if (isinstance(func, ast.Attribute)
                                          and isinstance(func.value, ast.Name)) else ""
                if name == "eval" or (name == "exec" and rel not in EXEC_GENERATORS):
                    problems.append(f"{where}: calls {name}()")
                if owner == "os" and name in ("system", "popen"):
                    problems.append(f"{where}: calls os.{name}()")
                for kw in node.keywords:
                    if kw.arg == "shell" and not (isinstance(kw.value, ast.Constant)
                                                  and kw.value.value is False):
                        problems.append(f"{where}: shell= in a call")
                if owner == "yaml" and name in UNSAFE_YAML:
                    loader = next((kw.value for kw in node.keywords if kw.arg == "Loader"),
                                  node.args[1] if len(node.args) > 1 else None)
                    text = ast.unparse(loader) if loader is not None else ""
                    if "Safe" not in text:
                        problems.append(f"{where}: yaml.{name} without a safe loader")
    assert problems == []


def test_the_exec_generators_get_identifiers_only():
    """What the generators interpolate are field names; the .msg parser refuses a name
    that is not an identifier, so no text of a message definition becomes code."""
    from node_runtime.typestore import register_message_definition

    for rel in EXEC_GENERATORS:
        assert "exec(" in (SRC / rel).read_text(encoding="utf-8"), rel
    for evil in ("float64 a;__import__('os').system('x')", "float64 a)\nimport os",
                 "float64 __import__('os')"):
        with pytest.raises(Exception) as err:
            register_message_definition("hostile_msgs/msg/Evil", evil)
        assert not isinstance(err.value, (SystemExit, KeyboardInterrupt))
