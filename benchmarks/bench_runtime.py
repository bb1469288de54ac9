"""Speed of the embedded node runtime: latency beside raw Zenoh, intra-process delivery
beside inter-process, throughput, and a lockstep loop, measured in one run.

    .venv/bin/python benchmarks/bench_runtime.py [--count 1000] [--rate 100]
        [--sections latency,intra,throughput,lockstep] [--lockstep-samples 1000]

Every inter-process scenario runs between two processes on loopback through a Zenoh router
on a free port (in the measuring process); "intra" is one process, one Context, one
executor (:mod:`node_runtime.embedded.intra_process`).

1. latency (inter-process), sensor_msgs/JointState (pitch, yaw) at ``--rate``:

   * one-way: latency = time the subscription callback starts - the stamp written into
     the message just before ``publish()`` (``CLOCK_MONOTONIC`` is system-wide);
   * ping-pong: the other process echoes every message back; round trip.

   "ours" is the node runtime end to end (rclpy-style message, CDR by the generated codecs
   of ``embedded/cdr.py``, attachment, deserialisation, hop to the spinning thread, user
   callback). "raw" is Zenoh put/subscribe of a payload of the same size with a direct
   callback on Zenoh's network thread (``Callback(indirect=False)``, the fastest Python
   delivery, the floor we add to); "raw-cb" the same with zenoh-python's default callback
   (run by its dispatch thread, what ``declare_subscriber(key, callback)`` gives). The
   first 5% of each round are warm-up and dropped. Targets on the development machine:
   ping-pong p99 <= 2 ms at 100 Hz, and ours <= 2x raw in median.
2. intra: the same one-way and ping-pong scenarios with both nodes in one process
   (publisher and subscriber local to each other), beside "ours" of section 1.
3. throughput: 5000 JointState published back to back (reliable, keep-all) to one
   subscriber, inter-process and intra-process: messages/s from the first publish to the
   last callback.
4. lockstep pair, the stand-in for the node graph's loop: a "sim" node publishes
   JointState, a "controller" node answers each with a Float64MultiArray computed from it,
   and the sim publishes its next state only on that answer, ``--lockstep-samples`` times;
   samples/s in two processes and in one process.
5. realtime (only when asked for in ``--sections``): ping-pong round trips at ``--rate``
   for ``--realtime-seconds`` (default 60 s), two processes and one: the real-time
   mode's state -> command latency target, p99 <= 2 ms.

The machine is shared: compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from loopback import free_port

HERE = Path(__file__).resolve()
PAYLOAD_SIZE = 96  # bytes of the JointState CDR below (2 names, 2 positions, 2 velocities)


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


def _keep_all():
    from node_runtime.embedded import HistoryPolicy, QoSProfile

    return QoSProfile(depth=10, history=HistoryPolicy.KEEP_ALL)


def _controller_node(rt):
    """The lockstep pair's controller: answers each state with a command made from it."""
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    Float64MultiArray = get_message("std_msgs/msg/Float64MultiArray")
    node = rt.Node("bench_controller", start_parameter_services=False)
    command = node.create_publisher(Float64MultiArray, "bench/command", 10)

    def on_state(state) -> None:
        msg = Float64MultiArray()
        msg.layout.data_offset = state.header.stamp.nanosec
        msg.data = [-2.0 * state.position[0], -2.0 * state.position[1]]
        command.publish(msg)

    node.create_subscription(JointState, "bench/state", on_state, 10)
    return node


def _sim_node(rt, samples: int, done: threading.Event):
    """The lockstep pair's simulator: its next state only once the command answering the
    last one has come; ``done`` after ``samples`` commands. Returns (node, publisher,
    start) where ``start()`` publishes the first state."""
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    Float64MultiArray = get_message("std_msgs/msg/Float64MultiArray")
    node = rt.Node("bench_sim", start_parameter_services=False)
    state_pub = node.create_publisher(JointState, "bench/state", 10)
    k = [0]

    def publish_state() -> None:
        msg = JointState()
        msg.header.stamp.nanosec = k[0]
        msg.name = ["pitch", "yaw"]
        msg.position = [0.001 * k[0], -0.002 * k[0]]
        msg.velocity = [0.0, 0.0]
        state_pub.publish(msg)

    def on_command(cmd) -> None:
        if cmd.layout.data_offset != k[0]:
            return  # not the answer to the last state
        k[0] += 1
        if k[0] >= samples:
            done.set()
        else:
            publish_state()

    node.create_subscription(Float64MultiArray, "bench/command", on_command, 10)
    return node, state_pub, publish_state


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


def child_throughput(count: int) -> None:
    """Counts ``count`` JointState messages; prints the monotonic ns of the first and last
    callback."""
    import node_runtime.embedded as rt
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    rt.init(args=["bench"])
    node = rt.Node("bench_child", start_parameter_services=False)
    times: list[int] = []
    node.create_subscription(JointState, "bench/throughput",
                             lambda m: times.append(time.monotonic_ns()), _keep_all())
    print("ready", flush=True)
    executor = rt.SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 60
    while len(times) < count and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    print(json.dumps([times[0], times[-1], len(times)] if times else [0, 0, 0]), flush=True)
    rt.shutdown()


def child_lockstep() -> None:
    """The lockstep pair's controller, until stdin closes."""
    import node_runtime.embedded as rt

    rt.init(args=["bench"])
    node = _controller_node(rt)
    executor = rt.SingleThreadedExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set(), executor.wake()),
                     daemon=True).start()
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.5)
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


def run_intra(mode: str, count: int, rate: float) -> list[int]:
    """One-way latencies or round trips with both ends in this process (one Context, one
    executor): the intra-process path."""
    import node_runtime.embedded as rt
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    node = rt.Node("bench_main", start_parameter_services=False)
    peer = rt.Node("bench_peer", start_parameter_services=False)
    executor = rt.SingleThreadedExecutor()
    executor.add_node(node)
    executor.add_node(peer)
    result: list[int] = []
    if mode == "oneway":
        pub = node.create_publisher(JointState, "bench/intra/oneway", 10)
        peer.create_subscription(JointState, "bench/intra/oneway", lambda m: result.append(
            time.monotonic_ns() - _stamp(m)), 10)
    else:
        pub = node.create_publisher(JointState, "bench/intra/ping", 10)
        pong = peer.create_publisher(JointState, "bench/intra/pong", 10)
        peer.create_subscription(JointState, "bench/intra/ping", pong.publish, 10)
        node.create_subscription(JointState, "bench/intra/pong", lambda m: result.append(
            time.monotonic_ns() - _stamp(m)), 10)
    sent = [0]
    msg = _joint_state(0)

    def tick() -> None:
        if sent[0] < count:
            stamp = msg.header.stamp
            stamp.sec, stamp.nanosec = divmod(time.monotonic_ns(), 1_000_000_000)
            pub.publish(msg)
            sent[0] += 1

    node.create_timer(1.0 / rate, tick)
    end = time.monotonic() + count / rate + 10
    while time.monotonic() < end and len(result) < count:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    peer.destroy_node()
    return result


def run_throughput(count: int, env: dict[str, str] | None) -> float:
    """Messages/s of ``count`` JointState published back to back (reliable, keep-all), from
    the first publish to the last callback: to another process (``env`` given) or to a
    subscription in this process."""
    import node_runtime.embedded as rt
    from node_runtime.embedded.messages import get_message

    JointState = get_message("sensor_msgs/msg/JointState")
    node = rt.Node("bench_main", start_parameter_services=False)
    executor = rt.SingleThreadedExecutor()
    executor.add_node(node)
    pub = node.create_publisher(JointState, "bench/throughput", _keep_all())
    msg = _joint_state(1)
    if env is not None:
        child = subprocess.Popen([sys.executable, str(HERE), "--child", "ours", "throughput",
                                  "--count", str(count)], env=env, stdout=subprocess.PIPE,
                                 text=True)
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError("throughput child did not start")
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)
        start = time.monotonic_ns()
        for _ in range(count):
            pub.publish(msg)
        _first, last, n = _child_result(child)
        node.destroy_node()
        return n / ((last - start) / 1e9) if n else 0.0
    got = [0]
    node.create_subscription(JointState, "bench/throughput",
                             lambda m: got.__setitem__(0, got[0] + 1), _keep_all())
    start = time.monotonic_ns()
    for _ in range(count):
        pub.publish(msg)
    while got[0] < count:
        executor.spin_once(timeout_sec=1.0)
    elapsed = (time.monotonic_ns() - start) / 1e9
    node.destroy_node()
    return count / elapsed


def run_lockstep(samples: int, env: dict[str, str] | None) -> float:
    """Samples/s of the lockstep pair: the controller in another process (``env`` given)
    or beside the sim on this process's executor."""
    import node_runtime.embedded as rt

    executor = rt.SingleThreadedExecutor()
    child = None
    controller = None
    if env is not None:
        child = subprocess.Popen([sys.executable, str(HERE), "--child", "ours", "lockstep"],
                                 env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 text=True)
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError("lockstep child did not start")
    else:
        controller = _controller_node(rt)
        executor.add_node(controller)
    done = threading.Event()
    sim, state_pub, start = _sim_node(rt, samples, done)
    executor.add_node(sim)
    deadline = time.monotonic() + 10
    while state_pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(0.5)
    t0 = time.perf_counter()
    start()
    end = time.monotonic() + 120
    while not done.is_set() and time.monotonic() < end:
        executor.spin_once(timeout_sec=1.0)
    elapsed = time.perf_counter() - t0
    sim.destroy_node()
    if controller is not None:
        controller.destroy_node()
    if child is not None:
        child.communicate(input="", timeout=30)
    return samples / elapsed if done.is_set() else 0.0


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


SECTIONS = ("latency", "intra", "throughput", "lockstep", "realtime")
DEFAULT_SECTIONS = SECTIONS[:4]


def _print_latency_table(results: dict[str, dict[str, float]]) -> None:
    print(f"{'scenario':<18}{'n':>6}{'median ms':>12}{'p99 ms':>10}{'max ms':>10}")
    for name, r in results.items():
        print(f"{name:<18}{r['n']:>6}{r['median_ms']:>12.3f}{r['p99_ms']:>10.3f}"
              f"{r['max_ms']:>10.3f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1000, help="messages per scenario")
    parser.add_argument("--rate", type=float, default=100.0, help="send rate, Hz")
    parser.add_argument("--rounds", type=int, default=4,
                        help="interleaved rounds (raw, ours, raw, ours, ...)")
    parser.add_argument("--sections", default=",".join(DEFAULT_SECTIONS),
                        help=f"comma-separated, of {', '.join(SECTIONS)} (default: "
                             f"{','.join(DEFAULT_SECTIONS)})")
    parser.add_argument("--realtime-seconds", type=float, default=60.0,
                        help="duration of each realtime run, s")
    parser.add_argument("--throughput-count", type=int, default=5000,
                        help="messages per throughput run")
    parser.add_argument("--lockstep-samples", type=int, default=1000,
                        help="samples per lockstep pair run")
    parser.add_argument("--child", nargs=2, metavar=("LAYER", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        layer, mode = args.child
        if layer == "ours" and mode == "throughput":
            child_throughput(args.count)
        elif layer == "ours" and mode == "lockstep":
            child_lockstep()
        elif layer == "ours":
            child_ours(mode, args.count)
        else:
            child_raw(mode, args.count, indirect=layer == "rawcb")
        return 0
    sections = [name.strip() for name in args.sections.split(",") if name.strip()]
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        parser.error(f"argument --sections: unknown {', '.join(unknown)}; "
                     f"choose from {', '.join(SECTIONS)}")

    import zenoh

    import node_runtime.embedded as rt
    from node_runtime.embedded.session import router_config, write_session_config_file

    port = free_port()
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
    layers = [*(("raw", "raw-cb", "ours") if "latency" in sections else ()),
              *(("intra",) if "intra" in sections else ())]
    if "intra" in sections and "ours" not in layers:
        layers.insert(0, "ours")  # intra is compared with ours
    samples: dict[str, list[int]] = {f"{layer} {mode}": [] for mode in ("oneway", "pingpong")
                                     for layer in layers}
    throughput: dict[str, list[float]] = {"ours": [], "intra": []}
    lockstep: dict[str, list[float]] = {"two processes": [], "one process": []}
    realtime: dict[str, list[int]] = {}
    load = os.getloadavg()
    try:
        # Interleaved rounds: every variant sees the same (shared, noisy) machine.
        for _ in range(args.rounds if layers else 0):
            for mode in ("oneway", "pingpong"):
                if "raw" in layers:
                    samples[f"raw {mode}"] += run_raw(mode, per_round, args.rate, env)[warmup:]
                    samples[f"raw-cb {mode}"] += run_raw(mode, per_round, args.rate, env,
                                                         indirect=True)[warmup:]
                samples[f"ours {mode}"] += run_ours(mode, per_round, args.rate, env)[warmup:]
                if "intra" in layers:
                    samples[f"intra {mode}"] += run_intra(mode, per_round, args.rate)[warmup:]
        for _ in range(3 if "throughput" in sections else 0):
            throughput["ours"].append(run_throughput(args.throughput_count, env))
            throughput["intra"].append(run_throughput(args.throughput_count, None))
        for _ in range(3 if "lockstep" in sections else 0):
            lockstep["two processes"].append(run_lockstep(args.lockstep_samples, env))
            lockstep["one process"].append(run_lockstep(args.lockstep_samples, None))
        if "realtime" in sections:
            n = round(args.realtime_seconds * args.rate)
            realtime["ours pingpong"] = run_ours("pingpong", n, args.rate, env)[warmup:]
            realtime["intra pingpong"] = run_intra("pingpong", n, args.rate)[warmup:]
    finally:
        rt.shutdown()
        router.close()
    print(f"cpus: {os.cpu_count()}, load average before the run: "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")

    results = {name: _report(data, 0) for name, data in samples.items()}
    if "latency" in sections:
        print(f"\n== latency: JointState at {args.rate:g} Hz between two processes via a "
              f"loopback router, {args.rounds} interleaved rounds of {per_round} messages "
              f"(first {warmup} of each dropped)")
        _print_latency_table({k: v for k, v in results.items() if not k.startswith("intra")})
        for mode in ("oneway", "pingpong"):
            ours = results[f"ours {mode}"]["median_ms"]
            print(f"ratio ours/raw median, {mode}: "
                  f"{ours / results[f'raw {mode}']['median_ms']:.2f}x vs direct callbacks, "
                  f"{ours / results[f'raw-cb {mode}']['median_ms']:.2f}x vs default "
                  "(dispatch-thread) callbacks (target <= 2x)")
        p99 = results["ours pingpong"]["p99_ms"]
        print(f"ours ping-pong p99 round trip: {p99:.3f} ms (target <= 2 ms): "
              f"{'met' if p99 <= 2.0 else 'NOT met'}")
        codec = codec_cost()
        print(f"codec per JointState ({codec['cdr_bytes']} bytes CDR): build+serialize "
              f"{codec['build_and_serialize_us']:.1f} us, deserialize "
              f"{codec['deserialize_us']:.1f} us")
    if "intra" in sections:
        print(f"\n== intra-process: the same at {args.rate:g} Hz, both nodes in one process "
              "(one Context, one executor), beside inter-process (ours)")
        _print_latency_table({k: v for k, v in results.items()
                              if k.split()[0] in ("ours", "intra")})
        for mode in ("oneway", "pingpong"):
            intra, ours = results[f"intra {mode}"], results[f"ours {mode}"]
            print(f"ratio intra/inter, {mode}: median {intra['median_ms'] / ours['median_ms']:.2f}"
                  f"x, p99 {intra['p99_ms'] / ours['p99_ms']:.2f}x")
    if "throughput" in sections:
        print(f"\n== throughput: {args.throughput_count} JointState back to back (reliable, "
              "keep-all), first publish to last callback; best of 3")
        inter, intra = max(throughput["ours"]), max(throughput["intra"])
        print(f"inter-process {inter:>10.0f} msg/s   (runs: "
              f"{', '.join(f'{v:.0f}' for v in throughput['ours'])})")
        print(f"intra-process {intra:>10.0f} msg/s   (runs: "
              f"{', '.join(f'{v:.0f}' for v in throughput['intra'])})")
        print(f"ratio intra/inter: {intra / inter:.1f}x" if inter else "inter-process: none")
    if "lockstep" in sections:
        print(f"\n== lockstep pair: JointState -> Float64MultiArray -> next JointState, "
              f"{args.lockstep_samples} samples; best of 3")
        two, one = max(lockstep["two processes"]), max(lockstep["one process"])
        for name, best in (("two processes", two), ("one process", one)):
            print(f"{name:<14}{best:>9.0f} samples/s  {1e6 / best if best else 0:>7.0f} us per "
                  f"sample  (runs: {', '.join(f'{v:.0f}' for v in lockstep[name])})")
        print(f"ratio one/two processes: {one / two:.1f}x" if two else "two processes: none")
        print("a 10 ms sample at these rates leaves, for everything else of the graph: "
              f"{10000 - 1e6 / two:.0f} us (two processes), {10000 - 1e6 / one:.0f} us "
              "(one process)" if two and one else "")
    if "realtime" in sections:
        print(f"\n== real time: ping-pong round trips at {args.rate:g} Hz for "
              f"{args.realtime_seconds:g} s each, two processes (ours) and one (intra)")
        _print_latency_table({k: _report(v, 0) for k, v in realtime.items()})
        for name, data in realtime.items():
            late = sum(1 for v in data if v > 2_000_000)
            print(f"{name}: {late} of {len(data)} round trips over 2 ms (target p99 <= 2 ms: "
                  f"{'met' if _report(data, 0)['p99_ms'] <= 2.0 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
