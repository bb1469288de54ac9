"""What a ``/rosout`` subscriber that stops reading does to a node that logs.

    .venv/bin/python benchmarks/rosout_hold.py [--block-s 15] [--run-s 30]

Two nodes of the embedded runtime (on a router, in a domain of their own) each run a
100 Hz timer on the steady clock and log a warning on every 10th tick, with 1000 earlier
records in their history (a full rcl rosout cache):

* ``writer`` logs through its logger, as every node does: the record goes to ``/rosout``
  through the Context's writer thread (``node_runtime/embedded/send_queue.py``);
* ``inline`` publishes the same ``rcl_interfaces/Log`` message from the timer callback on a
  TRANSIENT_LOCAL publisher of its own (``/inline_rosout``, depth 1000): what a log call
  does when it publishes in the caller's thread.

A third process, plain Zenoh linked to both nodes directly, subscribes both topics with
history, as a recorder subscribes ``/rosout``; its first sample's callback sleeps
``--block-s`` s, as a stuck or starved reader's would, so its session takes no more data
while the nodes' caches answer its history queries. The history records are large
(``--record-bytes``, default 20 kB) so that the replies exceed what the loopback sockets
buffer (about 10 MB here); in a graph, the rest of the traffic to a stuck recorder fills
them instead. Printed for each node: the longest gap between its timer's ticks and the
ticks it missed. On Zenoh 1.10 a TRANSIENT_LOCAL publisher's put waits while its cache
answers a reader that does not take the replies, until Zenoh closes the transport to that
reader (``wait_before_close``, 5 s): the inline node stops for about that long; the writer
node's log calls only queue.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from loopback import free_port

TICK_S = 0.01
HISTORY = 1000


def node(kind: str, run_s: float, record_bytes: int) -> dict[str, float]:
    """A node that ticks at 100 Hz and logs every 10th tick (``kind``: writer or inline)."""
    import node_runtime as rt
    from node_runtime.embedded.send_queue import ROSOUT_CAPACITY as CAPACITY

    rt.init(args=["rosout_hold"])
    n = rt.Node(f"{kind}_node")
    Log = rt.get_message("rcl_interfaces/msg/Log")
    inline = None
    if kind == "inline":
        inline = n.create_publisher(Log, "/inline_rosout", rt.QoSProfile(
            depth=HISTORY, durability=rt.DurabilityPolicy.TRANSIENT_LOCAL))

    def log(text: str) -> None:
        if inline is None:
            n.get_logger().warning(text)
        else:
            inline.publish(Log(level=30, name=n.get_name(), msg=text))

    for i in range(HISTORY):
        log(f"history record {i}: " + "h" * record_bytes)
    n.context.rosout.flush(10.0)  # the writer's history is published before the run
    gaps: list[float] = []
    last = [time.monotonic()]
    ticks = [0]

    def tick() -> None:
        now = time.monotonic()
        gaps.append(now - last[0])
        last[0] = now
        ticks[0] += 1
        if ticks[0] % 10 == 0:
            log(f"tick {ticks[0]}")

    steady = rt.Clock(clock_type=rt.ClockType.STEADY_TIME)
    n.create_timer(TICK_S, tick, clock=steady)
    print("READY", flush=True)
    executor = rt.SingleThreadedExecutor()
    executor.add_node(n)
    end = time.monotonic() + run_s
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    writer = n.context.rosout
    dropped, held = writer.dropped, writer.longest_send_s
    n.destroy_node()
    rt.try_shutdown()
    return {"longest_gap_s": max(gaps), "ticks": ticks[0],
            "missed": round(run_s / TICK_S) - ticks[0], "rosout_dropped": dropped,
            "writer_longest_publish_s": held,
            "capacity": CAPACITY}


def reader(block_s: float, domain_id: int) -> None:
    """Advanced subscribers with history on both topics (as a recorder subscribes
    ``/rosout``); the first sample's callback sleeps ``block_s`` s, as a starved or stuck
    reader's would, so this session stops taking data while the nodes' caches answer its
    history queries."""
    import zenoh
    from zenoh import ext

    zenoh.init_log_from_env_or("error")
    config = zenoh.Config()  # linked to each node directly (no router, no gossip)
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    config.insert_json5("listen/endpoints", "[]")
    config.insert_json5("connect/endpoints", json.dumps(
        [f"tcp/127.0.0.1:{p}" for p in os.environ["ROSOUT_HOLD_PORTS"].split(",")]))
    session = zenoh.open(config)
    got = [0]

    def on_sample(_sample: object) -> None:
        got[0] += 1
        if got[0] == 1:
            time.sleep(block_s)

    _subs = [ext.declare_advanced_subscriber(
        session, f"{domain_id}/{topic}/**", on_sample,
        history=ext.HistoryConfig(detect_late_publishers=True, max_samples=HISTORY),
        recovery=ext.RecoveryConfig(periodic_queries=None, heartbeat=True))
        for topic in ("rosout", "inline_rosout")]
    time.sleep(block_s + 5)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--block-s", type=float, default=15.0,
                        help="how long the reader's first callback sleeps (default 15)")
    parser.add_argument("--record-bytes", type=int, default=20000,
                        help="size of each history record's text (default 20000)")
    parser.add_argument("--run-s", type=float, default=30.0,
                        help="how long each node ticks (default 30)")
    parser.add_argument("--role", choices=("writer", "inline", "reader"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    if args.role == "reader":
        reader(args.block_s, domain_id)
        return 0
    if args.role is not None:
        print(json.dumps(node(args.role, args.run_s, args.record_bytes)))
        return 0

    from node_runtime.embedded.session import write_session_config_file

    with tempfile.TemporaryDirectory(prefix="rosout_hold-") as tmp:
        port = free_port()
        config = write_session_config_file(Path(tmp) / "session.json5",
                                           [f"tcp/127.0.0.1:{port}"],
                                           listen=["tcp/127.0.0.1:0"])
        domain = str(100 + port % 100)
        env = {**os.environ, "ZENOH_SESSION_CONFIG_URI": str(config), "ROS_DOMAIN_ID": domain,
               "NODE_RUNTIME": "embedded", "RUST_LOG": "error"}
        env.pop("ZENOH_CONFIG_OVERRIDE", None)
        procs: list[subprocess.Popen[str]] = []

        def start(*extra: str) -> subprocess.Popen[str]:
            proc = subprocess.Popen([sys.executable, *extra], env=env, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
            procs.append(proc)
            return proc

        try:
            router = start("-m", "node_runtime.router", "--listen", f"tcp/127.0.0.1:{port}")
            assert router.stdout is not None
            router.stdout.readline()  # "zenoh_router: ready ..."
            ports = {kind: free_port() for kind in ("writer", "inline")}
            nodes = {}
            for kind, node_port in ports.items():
                env["ZENOH_CONFIG_OVERRIDE"] = f'listen/endpoints=["tcp/127.0.0.1:{node_port}"]'
                nodes[kind] = start(__file__, "--role", kind, "--run-s", str(args.run_s),
                                    "--record-bytes", str(args.record_bytes))
            env.pop("ZENOH_CONFIG_OVERRIDE")
            env["ROSOUT_HOLD_PORTS"] = ",".join(str(p) for p in ports.values())
            for proc in nodes.values():
                assert proc.stdout is not None
                while proc.stdout.readline().strip() != "READY":
                    pass
            time.sleep(1.0)
            start(__file__, "--role", "reader", "--block-s", str(args.block_s))
            for kind, proc in nodes.items():
                out = proc.communicate(timeout=args.run_s + 60)[0].strip().splitlines()
                r = json.loads(out[-1])
                print(f"{kind:>6}: longest gap between 10 ms ticks {r['longest_gap_s']:.3f} s, "
                      f"{r['missed']} of {round(args.run_s / TICK_S)} ticks missed"
                      + (f"; its writer thread's longest publish "
                         f"{r['writer_longest_publish_s']:.3f} s, "
                         f"{r['rosout_dropped']} log records dropped (queue of "
                         f"{r['capacity']})" if kind == "writer" else ""), flush=True)
        finally:
            for proc in procs:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGKILL)
                proc.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
