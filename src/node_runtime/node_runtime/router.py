"""``zenoh_router``: a Zenoh router for machines without rmw_zenoh's ``rmw_zenohd``.

It plays ``rmw_zenohd``'s part (discovery via gossip, routing between hosts) with the
router configuration of :mod:`node_runtime.embedded.session`, except that it listens on
``tcp/127.0.0.1:7447`` (loopback only) unless told otherwise::

    zenoh_router                                  # tcp/127.0.0.1:7447
    zenoh_router --port 7448                      # tcp/127.0.0.1:7448 (still loopback)
    zenoh_router --listen tcp/0.0.0.0:7447        # every interface
    ZENOH_ROUTER_CONFIG_URI=router.json5 zenoh_router

Prints one ``zenoh_router: ready ...`` line on stdout once listening; stops cleanly on
SIGINT/SIGTERM. A refusal (a malformed endpoint, a port another process listens on, a
bad config file) is one line on stderr naming it, with a non-zero exit status.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import sys
import threading
from typing import Any

from .embedded.session import (
    DEFAULT_ROUTER_ENDPOINT,
    ConfigError,
    init_zenoh_log,
    router_config,
)
from .error_lines import (
    EXIT_FAILURE,
    EXIT_USAGE,
    OneLineArgumentParser,
    print_error,
    zenoh_error_text,
)
from .usage import node_arguments

__all__ = ["endpoint_in_use", "main", "parse_endpoint"]

PROG = "zenoh_router"
_ENDPOINT = re.compile(r"(?P<proto>[a-z][a-z0-9-]*)/(?P<address>[^?#]+)(?P<rest>[?#].*)?\Z")
_HOST_PORT = re.compile(r"(?:\[(?P<v6>[^\]]*)\]|(?P<host>[^:]*)):(?P<port>[^:]*)\Z")


def parse_endpoint(text: str) -> tuple[str, str, int | None]:
    """(protocol, host, port) of a Zenoh endpoint ``PROTO/ADDRESS[?meta][#config]``; the
    port is None for protocols without one (e.g. ``unixsock-stream``). ValueError names
    what is wrong."""
    m = _ENDPOINT.match(text)
    if m is None:
        raise ValueError(f"not a Zenoh endpoint (expected PROTOCOL/ADDRESS, e.g. "
                         f"{DEFAULT_ROUTER_ENDPOINT})")
    proto, address = m.group("proto"), m.group("address")
    if proto not in ("tcp", "udp", "tls", "quic", "ws"):
        return proto, address, None
    hp = _HOST_PORT.match(address)
    if hp is None or not hp.group("port"):
        raise ValueError(f"expected {proto}/HOST:PORT, e.g. {DEFAULT_ROUTER_ENDPOINT}")
    port_text = hp.group("port")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ValueError(f"port {port_text!r} is not a number in 0-65535")
    host = hp.group("v6") if hp.group("v6") is not None else hp.group("host")
    return proto, host, int(port_text)


def endpoint_in_use(text: str) -> bool:
    """Does another socket already listen on this TCP endpoint's address and port?"""
    try:
        proto, host, port = parse_endpoint(text)
    except ValueError:
        return False
    if proto not in ("tcp", "tls", "ws") or not port:
        return False
    try:
        infos = socket.getaddrinfo(host or None, port, type=socket.SOCK_STREAM)
    except OSError:
        return False
    for family, kind, proto_num, _name, address in infos:
        with socket.socket(family, kind, proto_num) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(address)
            except OSError:
                return True
    return False


def _listen_endpoints(config: Any) -> list[str]:
    try:
        endpoints = config.get_json("listen/endpoints")
    except Exception:
        return []
    value = json.loads(endpoints) if isinstance(endpoints, str) else endpoints
    if isinstance(value, dict):  # per-mode form: {"router": [...], ...}
        value = value.get("router", [])
    return [str(e) for e in value] if isinstance(value, list) else []


def _cannot_start(exc: BaseException, endpoints: list[str]) -> str:
    """Why ``zenoh.open`` failed, one line; a taken port is named with what to do."""
    for endpoint in endpoints:
        if endpoint_in_use(endpoint):
            _proto, host, port = parse_endpoint(endpoint)
            return (f"port {port} is in use ({endpoint}; another router running?): stop it "
                    f"or pass --listen tcp/{host or '127.0.0.1'}:PORT with a free port")
    return f"cannot start: {zenoh_error_text(exc)}"


#: Seconds a stopping router waits for its Zenoh session to close.
CLOSE_TIMEOUT_S = 3.0


def main(argv: list[str] | None = None) -> int:
    parser = OneLineArgumentParser(
        prog=PROG, description="Zenoh router for ROS 2 nodes speaking rmw_zenoh "
        f"(listens on {DEFAULT_ROUTER_ENDPOINT} unless configured)")
    parser.add_argument("--listen", action="append", metavar="ENDPOINT",
                        help="Zenoh endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447")
    parser.add_argument("--port", type=int, metavar="PORT",
                        help="listen on the default host (loopback) at PORT instead of "
                        f"{parse_endpoint(DEFAULT_ROUTER_ENDPOINT)[2]}")
    parser.add_argument("--config", metavar="FILE",
                        help="Zenoh router config file (same as ZENOH_ROUTER_CONFIG_URI)")
    args = sys.argv if argv is None else [PROG, *argv]
    # `ros2 run` may pass --ros-args; like rmw_zenohd, the router ignores them.
    options = parser.parse_args(node_arguments(args))
    for endpoint in options.listen or []:
        try:
            parse_endpoint(endpoint)
        except ValueError as exc:
            print_error(PROG, f"--listen {endpoint}: {exc}")
            return EXIT_USAGE
    if options.port is not None:
        if options.listen:
            print_error(PROG, "--port and --listen: give one (--listen names the host too)")
            return EXIT_USAGE
        if not 0 <= options.port <= 65535:
            print_error(PROG, f"--port {options.port}: not a port number in 0-65535")
            return EXIT_USAGE
        proto, host, _ = parse_endpoint(DEFAULT_ROUTER_ENDPOINT)
        options.listen = [f"{proto}/{host}:{options.port}"]
    env = dict(os.environ)
    if options.config:
        if not os.path.isfile(options.config):
            print_error(PROG, f"--config {options.config}: no such file")
            return EXIT_USAGE
        env["ZENOH_ROUTER_CONFIG_URI"] = options.config
    import zenoh

    try:
        config = router_config(options.listen, env=env)
    except ConfigError as exc:
        print_error(PROG, zenoh_error_text(exc))
        return EXIT_USAGE
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    endpoints = _listen_endpoints(config)
    init_zenoh_log()
    try:
        session = zenoh.open(config)
    except Exception as exc:
        print_error(PROG, _cannot_start(exc, endpoints))
        return EXIT_FAILURE
    listening = config.get_json("listen/endpoints")
    print(f"{PROG}: ready, zid {session.zid()}, listening on {listening}", flush=True)
    while not stop.wait(0.5):
        pass
    # Zenoh's close can block on a link that is going away; a router asked to stop must
    # stop, so the close gets CLOSE_TIMEOUT_S and then the process ends regardless.
    closer = threading.Thread(target=session.close, daemon=True)
    closer.start()
    closer.join(CLOSE_TIMEOUT_S)
    if closer.is_alive():
        print(f"{PROG}: stopped (the Zenoh session did not close within"
              f" {CLOSE_TIMEOUT_S:g} s)", flush=True)
        os._exit(0)
    print(f"{PROG}: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
