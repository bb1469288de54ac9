"""``zenoh_router``: a Zenoh router for machines without rmw_zenoh's ``rmw_zenohd``.

It plays ``rmw_zenohd``'s part (discovery via gossip, routing between hosts) with the
router configuration of :mod:`node_runtime.embedded.session`, except that it listens on
``tcp/127.0.0.1:7447`` (loopback only) unless told otherwise::

    zenoh_router                                  # tcp/127.0.0.1:7447
    zenoh_router --listen tcp/0.0.0.0:7447        # every interface
    ZENOH_ROUTER_CONFIG_URI=router.json5 zenoh_router

Prints one ``zenoh_router: ready ...`` line on stdout once listening; stops cleanly on
SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

from .embedded.session import DEFAULT_ROUTER_ENDPOINT, ConfigError, router_config

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="zenoh_router", description="Zenoh router for ROS 2 nodes speaking rmw_zenoh "
        f"(listens on {DEFAULT_ROUTER_ENDPOINT} unless configured)")
    parser.add_argument("--listen", action="append", metavar="ENDPOINT",
                        help="Zenoh endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447")
    parser.add_argument("--config", metavar="FILE",
                        help="Zenoh router config file (same as ZENOH_ROUTER_CONFIG_URI)")
    args, _ros = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    env = dict(os.environ)
    if args.config:
        env["ZENOH_ROUTER_CONFIG_URI"] = args.config
    import zenoh

    try:
        config = router_config(args.listen, env=env)
    except ConfigError as exc:
        print(f"zenoh_router: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        session = zenoh.open(config)
    except Exception as exc:
        print(f"zenoh_router: cannot start: {exc}", file=sys.stderr)
        return 1
    endpoints = config.get_json("listen/endpoints")
    print(f"zenoh_router: ready, zid {session.zid()}, listening on {endpoints}", flush=True)
    while not stop.wait(0.5):
        pass
    session.close()
    print("zenoh_router: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
