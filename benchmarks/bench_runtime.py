"""Latency of the embedded node runtime beside raw Zenoh, measured in one run.

    .venv/bin/python benchmarks/bench_runtime.py [--count 1000] [--rate 100]

Four scenarios, each between two processes on loopback through a ``zenoh_router`` on a
free port:

* one-way: sensor_msgs/JointState (pitch, yaw) from a publisher process to a subscriber
  process; latency = time the subscription callback starts - the stamp written into the
  message just before ``publish()`` (``CLOCK_MONOTONIC`` is system-wide);
* ping-pong: a 100 Hz loop; the other process echoes every message back; round trip.

"ours" is the node runtime end to end (rclpy-style message, CDR by the generated codecs of
``embedded/cdr.py``, attachment, deserialisation, hop to the spinning thread, user
callback). "raw" is Zenoh put/subscribe of a payload of the same size with a direct
callback on Zenoh's network thread
(``Callback(indirect=False)``, the fastest Python delivery, the floor we add to);
"raw-cb" the same with zenoh-python's default callback (run by its dispatch thread, what
``declare_subscriber(key, callback)`` gives). The first 5% of each round are warm-up
and dropped. Targets on the development machine: ping-pong p99 <= 2 ms at 100 Hz, and
ours <= 2x raw in median. The machine is shared: compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve()
PAYLOAD_SIZE = 96  # bytes of the JointState CDR below (2 names, 2 positions, 2 velocities)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _joint_state(stamp_ns: int):
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = ["pitch", "yaw"]
    msg.position = [0.1, -0.2]
    msg.velocity = [0.0, 0.0]
    return msg


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _raw_payload(stamp_ns: int) -> bytes:
    return struct.pack("<q", stamp_ns) + bytes(PAYLOAD_SIZE - 8)


def _raw_session():
    import zenoh

    from node_runtime.embedded.session import session_config

    return zenoh.open(session_config())


def _report(lat_ns: list[int], warmup: int) -> dict[str, float]:
    data = sorted(lat_ns[warmup:])
    if not data:
        return {"n": 0}
    p99 = data[min(len(data) - 1, int(0.99 * len(data)))]
    return {"n": len(data), "median_ms": statistics.median(data) / 1e6,
            "p99_ms": p99 / 1e6, "max_ms": data[-1] / 1e6}


# ---------------------------------------------------------------------------------------
# child roles (run in a separate process)
# ---------------------------------------------------------------------------------------

def child_ours(mode: str, count: int) -> None:
    import node_runtime.embedded as rt
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    rt.init(args=["bench"])
    node = rt.Node("bench_child", start_parameter_services=False)
    latencies: list[int] = []
    if mode == "oneway":
        node.create_subscription(JointState, "bench/oneway", lambda m: latencies.append(
            time.monotonic_ns() - _stamp(m)), 10)
    else:
        pong = node.create_publisher(JointState, "bench/pong", 10)
        node.create_subscription(JointState, "bench/ping",
                                 lambda m: (latencies.append(0), pong.publish(m)), 10)
    print("ready", flush=True)
    executor = rt.SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + count / 50 + 30
    while len(latencies) < count and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    print(json.dumps(latencies if mode == "oneway" else []), flush=True)
    time.sleep(0.3)  # let the last pong leave
    rt.shutdown()


def child_raw(mode: str, count: int, indirect: bool = False) -> None:
    import zenoh

    session = _raw_session()
    latencies: list[int] = []
    done = threading.Event()
    if mode == "oneway":
        def on_sample(sample) -> None:
            latencies.append(time.monotonic_ns() - struct.unpack_from(
                "<q", sample.payload.to_bytes())[0])
            if len(latencies) >= count:
                done.set()
        sub = session.declare_subscriber("bench/raw/oneway",
                                         zenoh.handlers.Callback(on_sample, indirect=indirect))
    else:
        pong = session.declare_publisher("bench/raw/pong")

        def on_ping(sample) -> None:
            pong.put(sample.payload)
            latencies.append(0)
            if len(latencies) >= count:
                done.set()
        sub = session.declare_subscriber("bench/raw/ping",
                                         zenoh.handlers.Callback(on_ping, indirect=indirect))
    print("ready", flush=True)
    done.wait(count / 50 + 30)
    print(json.dumps(latencies if mode == "oneway" else []), flush=True)
    time.sleep(0.3)
    sub.undeclare()
    session.close()


# ---------------------------------------------------------------------------------------
# the measuring side
# ---------------------------------------------------------------------------------------

def _spawn_child(layer: str, mode: str, count: int, env: dict[str, str]) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, str(HERE), "--child", layer, mode, "--count",
                             str(count)], env=env, stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if line.strip() != "ready":
        raise RuntimeError(f"child {layer}/{mode} did not start: {line!r}")
    return proc


def _child_result(proc: subprocess.Popen) -> list[int]:
    out, _ = proc.communicate(timeout=120)
    return json.loads(out.strip().splitlines()[-1])


def run_ours(mode: str, count: int, rate: float, env: dict[str, str]) -> list[int]:
    import node_runtime.embedded as rt
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    child = _spawn_child("ours", mode, count, env)
    node = rt.Node("bench_main", start_parameter_services=False)
    executor = rt.SingleThreadedExecutor()
    executor.add_node(node)
    rtts: list[int] = []
    topic = "bench/oneway" if mode == "oneway" else "bench/ping"
    pub = node.create_publisher(JointState, topic, 10)
    if mode == "pingpong":
        node.create_subscription(JointState, "bench/pong", lambda m: rtts.append(
            time.monotonic_ns() - _stamp(m)), 10)
    deadline = time.monotonic() + 10
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(0.5)
    sent = [0]

    msg = _joint_state(0)

    def tick() -> None:
        if sent[0] < count:
            stamp = msg.header.stamp  # stamped just before publish(), as latency tools do
            stamp.sec, stamp.nanosec = divmod(time.monotonic_ns(), 1_000_000_000)
            pub.publish(msg)
            sent[0] += 1

    node.create_timer(1.0 / rate, tick)
    end = time.monotonic() + count / rate + 10
    while time.monotonic() < end and (sent[0] < count or (mode == "pingpong"
                                                          and len(rtts) < count)):
        executor.spin_once(timeout_sec=0.1)
    result = _child_result(child) if mode == "oneway" else rtts
    if mode == "pingpong":
        _child_result(child)
    node.destroy_node()
    return result


def run_raw(mode: str, count: int, rate: float, env: dict[str, str],
            indirect: bool = False) -> list[int]:
    import zenoh

    child = _spawn_child("rawcb" if indirect else "raw", mode, count, env)
    session = _raw_session()
    rtts: list[int] = []
    key = "bench/raw/oneway" if mode == "oneway" else "bench/raw/ping"
    pub = session.declare_publisher(key)
    sub = None
    if mode == "pingpong":
        sub = session.declare_subscriber("bench/raw/pong", zenoh.handlers.Callback(
            lambda s: rtts.append(time.monotonic_ns() - struct.unpack_from(
                "<q", s.payload.to_bytes())[0]), indirect=indirect))
    deadline = time.monotonic() + 10
    while not pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    period = 1.0 / rate
    start = time.monotonic()
    for i in range(count):
        wait = start + i * period - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        pub.put(_raw_payload(time.monotonic_ns()))
    end = time.monotonic() + 5
    while mode == "pingpong" and len(rtts) < count and time.monotonic() < end:
        time.sleep(0.01)
    result = _child_result(child) if mode == "oneway" else rtts
    if mode == "pingpong":
        _child_result(child)
    if sub is not None:
        sub.undeclare()
    pub.undeclare()
    session.close()
    return result


def codec_cost(n: int = 5000) -> dict[str, float]:
    """Microseconds per JointState: build + serialise, and deserialise."""
    from node_runtime.embedded.messages import get_message
    from node_runtime.embedded.serialization import deserialize, serialize

    JointState = get_message("sensor_msgs/msg/JointState")
    t = time.perf_counter()
    for _ in range(n):
        data = serialize(_joint_state(123))
    ser = (time.perf_counter() - t) / n * 1e6
    t = time.perf_counter()
    for _ in range(n):
        deserialize(JointState, data)
    de = (time.perf_counter() - t) / n * 1e6
    return {"build_and_serialize_us": ser, "deserialize_us": de, "cdr_bytes": len(data)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1000, help="messages per scenario")
    parser.add_argument("--rate", type=float, default=100.0, help="send rate, Hz")
    parser.add_argument("--rounds", type=int, default=4,
                        help="interleaved rounds (raw, ours, raw, ours, ...)")
    parser.add_argument("--child", nargs=2, metavar=("LAYER", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        layer, mode = args.child
        if layer == "ours":
            child_ours(mode, args.count)
        else:
            child_raw(mode, args.count, indirect=layer == "rawcb")
        return 0

    import zenoh

    import node_runtime.embedded as rt
    from node_runtime.embedded.session import router_config, write_session_config_file

    port = _free_port()
    tmp = Path(tempfile.mkdtemp(prefix="bench_runtime_"))
    config = write_session_config_file(tmp / "session.json5", [f"tcp/127.0.0.1:{port}"],
                                       listen=["tcp/127.0.0.1:0"])
    os.environ.update({"ZENOH_SESSION_CONFIG_URI": str(config), "NODE_RUNTIME": "embedded",
                       "ROS_DOMAIN_ID": str(150 + os.getpid() % 50),
                       "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1"})
    env = dict(os.environ)
    router = zenoh.open(router_config([f"tcp/127.0.0.1:{port}"], env={}))
    rt.init(args=["bench"])
    per_round = max(20, args.count // args.rounds)
    warmup = max(1, per_round // 20)
    samples: dict[str, list[int]] = {f"{layer} {mode}": [] for mode in ("oneway", "pingpong")
                                     for layer in ("raw", "raw-cb", "ours")}
    try:
        # Interleaved rounds: raw and ours see the same (shared, noisy) machine.
        for _ in range(args.rounds):
            for mode in ("oneway", "pingpong"):
                samples[f"raw {mode}"] += run_raw(mode, per_round, args.rate, env)[warmup:]
                samples[f"raw-cb {mode}"] += run_raw(mode, per_round, args.rate, env,
                                                     indirect=True)[warmup:]
                samples[f"ours {mode}"] += run_ours(mode, per_round, args.rate, env)[warmup:]
    finally:
        rt.shutdown()
        router.close()
    results = {name: _report(data, 0) for name, data in samples.items()}

    print(f"node runtime latency: JointState at {args.rate:g} Hz between two processes via "
          f"a loopback router, {args.rounds} interleaved rounds of {per_round} messages "
          f"(first {warmup} of each dropped), cpus: {os.cpu_count()}")
    print(f"{'scenario':<18}{'n':>6}{'median ms':>12}{'p99 ms':>10}{'max ms':>10}")
    for name, r in results.items():
        print(f"{name:<18}{r['n']:>6}{r['median_ms']:>12.3f}{r['p99_ms']:>10.3f}"
              f"{r['max_ms']:>10.3f}")
    for mode in ("oneway", "pingpong"):
        ours = results[f"ours {mode}"]["median_ms"]
        print(f"ratio ours/raw median, {mode}: {ours / results[f'raw {mode}']['median_ms']:.2f}x"
              f" vs direct callbacks, {ours / results[f'raw-cb {mode}']['median_ms']:.2f}x vs "
              "default (dispatch-thread) callbacks (target <= 2x)")
    p99 = results["ours pingpong"]["p99_ms"]
    print(f"ours ping-pong p99 round trip: {p99:.3f} ms (target <= 2 ms): "
          f"{'met' if p99 <= 2.0 else 'NOT met'}")
    codec = codec_cost()
    print(f"codec per JointState ({codec['cdr_bytes']} bytes CDR): build+serialize "
          f"{codec['build_and_serialize_us']:.1f} us, deserialize "
          f"{codec['deserialize_us']:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
