"""The simulator node's own per-sample work, and the lockstep loop through the middleware.

    .venv/bin/python benchmarks/bench_sim_node.py [--samples 3000] [--graph-samples 3000]

1. **Per-sample work of heli_sim_node** in this process (embedded runtime, a loopback
   router in process, nobody subscribed): one lockstep sample is the disturbance and
   the command callbacks (message checks, :class:`heli_sim.sim_loop.SimLoop` gating),
   the plant step and measurement, and publishing ``clock`` and ``joint_states``
   (message build, CDR, Zenoh put). The messages it receives are built beforehand (that
   is the sender's work). Printed beside its parts: the pure loop (offer, offer, step on
   numbers), the message checks, the publication.
2. **Lockstep through the middleware**: ``heli_sim_node`` as its own process (``ros2z
   run``), this process answering every ``joint_states(k)`` with ``motor_voltages(k)`` at
   once and publishing ``disturbance`` 5 samples ahead, as a controller and a scenario
   would; wall time per sample, times real time, and the state->command latency the
   simulator reports in its diagnostics (``lockstep_resend`` 1 s there, so that a resend
   counted is one during the run, not the wait after its last sample).

The machine is shared: absolute figures move with its load; compare within one run.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

TS_NS = 10_000_000


def _router() -> Any:
    """A Zenoh router in this process on a free loopback port, and this process's
    environment pointed at it (a private domain): nothing else on the machine is seen."""
    import zenoh

    from node_runtime.embedded.session import router_config, write_session_config_file

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    config = Path(tempfile.mkdtemp(prefix="bench_sim_node_")) / "session.json5"
    write_session_config_file(config, [endpoint], listen=["tcp/127.0.0.1:0"])
    os.environ["ZENOH_SESSION_CONFIG_URI"] = str(config)
    os.environ["NODE_RUNTIME"] = "embedded"
    os.environ["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 50)
    os.environ["ZENOH_ROUTER_CHECK_ATTEMPTS"] = "-1"  # the router is ours, already up
    return zenoh.open(router_config([endpoint], env={}))


def _stats(us: list[float]) -> str:
    data = sorted(us)
    p99 = data[min(len(data) - 1, int(0.99 * len(data)))]
    return f"median {statistics.median(data):7.2f} µs   p99 {p99:7.2f} µs"


def _timed(n: int, body: Callable[[int], Any]) -> list[float]:
    clock = time.perf_counter
    out = []
    for k in range(n):
        t0 = clock()
        body(k)
        out.append((clock() - t0) * 1e6)
    return out[n // 20:]  # warm-up dropped


def node_work(samples: int) -> None:
    import node_runtime.embedded as rt
    from heli_nodes.messages import make_float_array, make_joint_state, read_float_array
    from heli_sim import HeliPlant, PlantConfig, parameter_set, trim
    from heli_sim.node import HeliSimNode
    from heli_sim.sim_loop import LoopSettings, SimLoop
    from node_runtime.msg import Clock

    volts = trim(parameter_set("identified")).tolist()
    commands = [make_float_array(k * TS_NS, volts) for k in range(samples)]
    torques = [make_float_array(k * TS_NS, [0.0, 0.01]) for k in range(samples)]
    router = _router()
    rt.init(args=["bench", "--ros-args", "--log-level", "warn", "-p", "startup_timeout:=0.0",
                  "-p", "lockstep_timeout:=3600.0", "-p", "watchdog_timeout:=3600.0"])
    node = HeliSimNode()
    try:
        node._on_timer()  # sample 0 (startup_timeout 0)
        assert node.loop.started

        def sample(k: int) -> None:
            node._on_disturbance(torques[k])
            node._on_command(commands[k])

        whole = _timed(samples, sample)
        assert node.loop.k == samples and node.loop.counters.dropped_total == 0
    finally:
        node.destroy_node()
        rt.shutdown()
        router.close()

    loop = SimLoop(HeliPlant(parameter_set("identified"), PlantConfig()), LoopSettings(), 0.0)
    loop.start(0.0)
    values, tau = tuple(volts), (0.0, 0.01)

    def pure(k: int) -> None:
        loop.offer_disturbance(k * TS_NS, tau)
        loop.offer_command(k * TS_NS, values, 0.0)
        loop.step(0.0)

    pure_us = _timed(samples, pure)
    checks = _timed(samples, lambda k: (read_float_array(torques[k]),
                                        read_float_array(commands[k])))
    from node_runtime.embedded.serialization import serialize

    def publication(k: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(k * TS_NS, 1_000_000_000)
        serialize(msg)
        serialize(make_joint_state(k * TS_NS, (0.1, 0.2), (0.3, 0.4)))

    build = _timed(samples, publication)
    print(f"heli_sim_node per-sample work, {samples} lockstep samples in process:")
    print(f"  whole sample (2 callbacks, step, clock + joint_states published)  {_stats(whole)}")
    print(f"  of which: SimLoop offer+offer+step (plant step, measure)        {_stats(pure_us)}")
    print(f"            message checks (read_float_array x2)                  {_stats(checks)}")
    print(f"            clock + joint_states built and serialised             {_stats(build)}")


def graph(samples: int) -> None:
    import node_runtime.embedded as rt
    from heli_nodes.messages import make_float_array, read_joint_state
    from heli_sim import parameter_set, trim
    from node_runtime.msg import DiagnosticArray, Float64MultiArray, JointState

    router = _router()
    sim = subprocess.Popen(
        [sys.executable, "-m", "node_runtime.cli", "run", "heli_sim", "heli_sim_node",
         "--ros-args", "-p", "startup_timeout:=60.0", "-p", "lockstep_resend:=1.0",
         "-p", "diagnostics_period:=0.1", "--log-level", "warn"],
        env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rt.init(args=["bench"])
    node = rt.Node("bench_peer")
    executor = rt.SingleThreadedExecutor()
    executor.add_node(node)
    volts = trim(parameter_set("identified")).tolist()
    lookahead = 5
    cmd = node.create_publisher(Float64MultiArray, "motor_voltages", 10)
    dist = node.create_publisher(Float64MultiArray, "disturbance", 10)
    arrivals: dict[int, float] = {}
    diagnostics: list[dict[str, str]] = []

    def on_state(msg: Any) -> None:
        k = read_joint_state(msg).stamp_ns // TS_NS
        if k in arrivals or k > samples:
            return
        arrivals[k] = time.perf_counter()
        if k == samples:
            return  # the last: the simulator now waits at sample `samples`
        cmd.publish(make_float_array(k * TS_NS, volts))
        dist.publish(make_float_array((k + lookahead + 1) * TS_NS, [0.0, 0.0]))

    def on_diag(msg: Any) -> None:
        for status in msg.status:
            if status.name == "heli_sim":
                diagnostics.append({kv.key: kv.value for kv in status.values})

    node.create_subscription(JointState, "joint_states", on_state, 10)
    node.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)
    try:
        deadline = time.monotonic() + 60
        while not (cmd.get_subscription_count() and dist.get_subscription_count()):
            if time.monotonic() > deadline or sim.poll() is not None:
                raise SystemExit(f"heli_sim_node did not come up: {sim.stderr.read()}")
            executor.spin_once(timeout_sec=0.05)
        for k in range(lookahead + 1):
            dist.publish(make_float_array(k * TS_NS, [0.0, 0.0]))
        deadline = time.monotonic() + 600
        while samples not in arrivals and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        deadline = time.monotonic() + 5
        while (not diagnostics or diagnostics[-1]["sample"] != str(samples)) \
                and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(10)
        node.destroy_node()
        rt.shutdown()
        router.close()
    if samples not in arrivals:
        raise SystemExit(f"only {len(arrivals)} of {samples + 1} samples arrived")
    wall = arrivals[samples] - arrivals[0]
    d = diagnostics[-1]
    per_sample = [(arrivals[k + 1] - arrivals[k]) * 1e3 for k in range(samples)]
    print(f"lockstep through the middleware: heli_sim_node process + this process as "
          f"controller and scenario, {samples} samples, loopback router, cpus {os.cpu_count()}:")
    print(f"  {wall:.3f} s wall for {samples * 0.01:.1f} s of sim time: "
          f"{samples * 0.01 / wall:.1f}x real time; per sample median "
          f"{statistics.median(per_sample):.3f} ms, max {max(per_sample):.3f} ms")
    print(f"  simulator's state->command latency: p50 {float(d['latency_p50_s']) * 1e3:.3f} ms"
          f", p99 {float(d['latency_p99_s']) * 1e3:.3f} ms (last {min(samples, 1024)}), max "
          f"{float(d['latency_max_s']) * 1e3:.3f} ms; timeouts {d['timeouts']}, resends "
          f"{d['resends']}, dropped {d['dropped']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=3000, help="in-process samples")
    parser.add_argument("--graph-samples", type=int, default=3000,
                        help="lockstep samples through the middleware (0: skip)")
    parser.add_argument("--part", choices=("node", "graph"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.part == "node":
        node_work(args.samples)
        return 0
    if args.part == "graph":
        graph(args.graph_samples)
        return 0
    # each part in a process of its own: one runtime context per process
    here = str(Path(__file__).resolve())
    status = subprocess.call([sys.executable, here, "--part", "node",
                              "--samples", str(args.samples)])
    if status == 0 and args.graph_samples > 0:
        status = subprocess.call([sys.executable, here, "--part", "graph",
                                  "--graph-samples", str(args.graph_samples)])
    return status


if __name__ == "__main__":
    sys.exit(main())
