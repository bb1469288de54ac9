"""What a peer that stops reading does to its senders, in plain Zenoh (no node runtime).

    .venv/bin/python benchmarks/zenoh_blocked_peer.py [--block-s 15]

Two processes on loopback. The *reader* subscribes to two key expressions, ``put`` and
``other``; on the first ``put`` sample its callback sleeps ``--block-s`` s (as a callback
stuck on a lock would), then it counts. The *sender* puts on ``put`` with congestion
control ``BLOCK`` (1 kB, as fast as it can for 25 s) and on ``other`` with ``DROP``
every 100th time, timing each call; a second thread of the sender beats every 0.1 s.
Then the same with a service: the reader's reply callback sleeps, and the sender's
queryable answers 40 queries with 50 replies of 60 kB each (Zenoh sends replies with
``BLOCK``).

Printed: the longest put and reply calls (Zenoh's ``wait_before_close``, 5 s by default
and in rmw_zenoh's configuration, bounds them, after which Zenoh closes the transport and
logs why); whether the reader's *other* subscription stopped too while one callback was
blocked (a session's reception from a peer is one stream); the longest gap of the
sender's heartbeat thread (whether the blocked call held the GIL).
"""

from __future__ import annotations

import argparse
import json
import queue
import subprocess
import sys
import threading
import time

from loopback import free_port

RUN_S = 25.0


def _config(listen: int | None = None, connect: int | None = None) -> object:
    import zenoh

    config = zenoh.Config()
    config.insert_json5("scouting/multicast/enabled", "false")
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{listen}"]))
    if connect is not None:
        config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{connect}"]))
    return config


def _heartbeat(stop: threading.Event, gaps: list[float]) -> None:
    last = time.monotonic()
    while not stop.wait(0.1):
        now = time.monotonic()
        gaps.append(now - last)
        last = now


def sender(port: int, kind: str) -> dict[str, float]:
    """Listen on ``port``; put (``kind == "put"``) or answer queries ("reply")."""
    import zenoh

    zenoh.init_log_from_env_or("error")
    session = zenoh.open(_config(listen=port))
    stop, gaps = threading.Event(), []
    threading.Thread(target=_heartbeat, args=(stop, gaps), daemon=True).start()
    longest, calls = 0.0, 0
    start = time.monotonic()
    if kind == "put":
        time.sleep(2.0)  # the reader connects
        blocking = session.declare_publisher(
            "put", congestion_control=zenoh.CongestionControl.BLOCK)
        dropping = session.declare_publisher("other")
        while time.monotonic() - start < RUN_S:
            t = time.monotonic()
            blocking.put(b"x" * 1000)
            longest = max(longest, time.monotonic() - t)
            calls += 1
            if calls % 100 == 0:
                dropping.put(b"y")
            time.sleep(0.0002)
    else:
        queries: queue.SimpleQueue = queue.SimpleQueue()
        _queryable = session.declare_queryable("service", zenoh.handlers.Callback(queries.put))
        while time.monotonic() - start < RUN_S:
            try:
                query = queries.get(timeout=0.5)
            except queue.Empty:
                continue
            for _ in range(50):
                t = time.monotonic()
                query.reply("service", b"r" * 60_000)
                longest = max(longest, time.monotonic() - t)
                calls += 1
            query.drop()
    stop.set()
    session.close()
    return {"longest_call_s": longest, "calls": calls, "longest_heartbeat_gap_s": max(gaps)}


def reader(port: int, kind: str, block_s: float) -> dict[str, float]:
    """Connect to ``port``; the first sample's (or reply's) callback sleeps ``block_s``."""
    import zenoh

    session = zenoh.open(_config(connect=port))
    counts = {"first": 0, "other": 0}
    other_during_block = [0, 0]  # "other" samples when the block began and ended

    def on_first(_sample: object) -> None:
        counts["first"] += 1
        if counts["first"] == 1:
            other_during_block[0] = counts["other"]
            time.sleep(block_s)
            other_during_block[1] = counts["other"]

    def on_other(_sample: object) -> None:
        counts["other"] += 1

    if kind == "put":
        _a = session.declare_subscriber("put", zenoh.handlers.Callback(on_first))
        _b = session.declare_subscriber("other", zenoh.handlers.Callback(on_other))
        time.sleep(RUN_S + 3)
    else:
        time.sleep(2.0)
        for _ in range(40):
            session.get("service", zenoh.handlers.Callback(on_first, indirect=False))
            time.sleep(0.05)
        time.sleep(RUN_S)
    session.close()
    return {"received": counts["first"],
            "other_received_while_blocked": other_during_block[1] - other_during_block[0]}


def _run(role: str, kind: str, port: int, block_s: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--role", role, "--kind", kind,
                             "--port", str(port), "--block-s", str(block_s)],
                            stdout=subprocess.PIPE, text=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--block-s", type=float, default=15.0,
                        help="how long the reader's first callback sleeps (default 15)")
    parser.add_argument("--role", choices=("sender", "reader"), help=argparse.SUPPRESS)
    parser.add_argument("--kind", choices=("put", "reply"), help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == "sender":
        print(json.dumps(sender(args.port, args.kind)))
        return 0
    if args.role == "reader":
        print(json.dumps(reader(args.port, args.kind, args.block_s)))
        return 0
    for kind in ("put", "reply"):
        port = free_port()
        send = _run("sender", kind, port, args.block_s)
        time.sleep(1.0)
        read = _run("reader", kind, port, args.block_s)
        # Zenoh's own log goes to stdout too: the result is the last line
        sent_text = send.communicate(timeout=RUN_S + 60)[0].strip().splitlines()
        got_text = read.communicate(timeout=RUN_S + 60)[0].strip().splitlines()
        sent, got = json.loads(sent_text[-1]), json.loads(got_text[-1])
        closed = sum("Closing transport" in line for line in sent_text)
        what = "BLOCK put" if kind == "put" else "service reply (BLOCK)"
        print(f"{what}: {sent['calls']} calls, the longest {sent['longest_call_s']:.2f} s; "
              f"the sender's other thread's longest gap {sent['longest_heartbeat_gap_s']:.2f} "
              f"s; the reader received {got['received']}"
              + (f", and {got['other_received_while_blocked']} samples of its other "
                 f"subscription while its callback was blocked for {args.block_s:g} s"
                 if kind == "put" else "")
              + f"; Zenoh closed the transport {closed} time(s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
