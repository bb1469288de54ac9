"""recorder_node's throughput and its SIGKILL loss window, measured in one run.

    .venv/bin/python benchmarks/bench_recorder.py [--seconds 3] [--rates 2000,8000,16000,32000]
                                                  [--kills 3]

A ``recorder_node`` process records, through a Zenoh router on a free loopback port, what
this process publishes (the embedded runtime, real middleware):

* throughput: ``joint_states`` (96 bytes of CDR, each with its own stamp) at each rate
  for ``--seconds``, in bursts every millisecond; then SIGINT, and the bag's count against
  the count sent. The highest rate with nothing lost is the sustained throughput.
* SIGKILL: the loop's topics at 100 Hz (clock, setpoint, joint_states, motor_voltages)
  for 3 s and a part of 0.5 s (another in each round), SIGKILL, ``heli-experiments bag
  reindex``; the loss window is the last stamp sent minus the last ``joint_states`` stamp
  in the repaired bag (stamps, not wall time).

The machine is shared: figures move with its load; the loss window is bounded by the
flush interval (0.5 s) plus the recorder's lag.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from loopback import free_port

TS_NS = 10_000_000


def _loopback(tmp: Path) -> tuple[subprocess.Popen[bytes], dict[str, str]]:
    """A ``zenoh_router`` process on a free loopback port, and the environment of the
    processes that use it (own domain, its session configuration, the embedded runtime)."""
    from node_runtime.embedded.session import write_session_config_file

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([sys.executable, "-m", "node_runtime.router", "--listen",
                               endpoint], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    config = write_session_config_file(tmp / "session.json5", [endpoint],
                                       listen=["tcp/127.0.0.1:0"])
    env = {**os.environ, "ZENOH_SESSION_CONFIG_URI": str(config), "NODE_RUNTIME": "embedded",
           "ROS_DOMAIN_ID": str(150 + os.getpid() % 50), "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1"}
    time.sleep(1.0)  # the router's start
    return router, env


def _recorder(bag: Path, env: dict[str, str], *params: str) -> subprocess.Popen[bytes]:
    args = [a for p in (f"output:={bag}", *params) for a in ("-p", p)]
    log = bag.with_name(bag.name + ".log")
    with log.open("wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "experiments.recorder_node",
                                 "--ros-args", *args], env=env, stdout=out, stderr=out)
    deadline = time.monotonic() + 30
    while "recording" not in log.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError(f"recorder did not start: {log.read_text()[-2000:]}")
        time.sleep(0.05)
    return proc


def _counts(bag: Path) -> dict[str, list[int]]:
    from rosbags.rosbag2 import Reader

    out: dict[str, list[int]] = {}
    with Reader(bag) as reader:
        for conn, t, _ in reader.messages():
            out.setdefault(conn.topic, []).append(t)
    return out


class Host:
    """This process's node, publishers and executor."""

    def __init__(self, topics: list[str]) -> None:
        from heli_contract.topics import CONTROL_QOS, TOPICS
        from heli_nodes.qos import qos_profile
        from node_runtime.embedded import Node, SingleThreadedExecutor
        from node_runtime.embedded.messages import get_message

        self.node = Node(f"bench_{len(topics)}_{time.monotonic_ns() % 10**6}")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.pubs = {t: self.node.create_publisher(get_message(TOPICS[t].type), t,
                                                   qos_profile(CONTROL_QOS)) for t in topics}

    def wait_matched(self, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not all(p.get_subscription_count() >= 1 for p in self.pubs.values()):
            if time.monotonic() > deadline:
                raise RuntimeError("the recorder did not subscribe")
            self.executor.spin_once(timeout_sec=0.02)
        time.sleep(0.5)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def throughput(rate: float, seconds: float, tmp: Path, env: dict[str, str]
               ) -> tuple[int, int, float]:
    """(sent, recorded, the rate achieved) of joint_states at ``rate`` messages/s for
    ``seconds``."""
    from heli_nodes.messages import make_joint_state

    bag = tmp / f"rate_{int(rate)}"
    rec = _recorder(bag, env, "queue_depth:=100000")
    host = Host(["joint_states"])
    try:
        host.wait_matched()
        pub = host.pubs["joint_states"]
        sent = 0
        start = time.monotonic()
        total = int(rate * seconds)
        while sent < total:
            due = min(total, int((time.monotonic() - start) * rate) + 1)
            while sent < due:
                pub.publish(make_joint_state(sent * 1000, [0.1, 0.2], [0.0, 0.0]))
                sent += 1
            time.sleep(0.001)
        achieved = sent / (time.monotonic() - start)
        time.sleep(2.0)  # let the recorder drain its queue
    finally:
        host.close()
        rec.send_signal(signal.SIGINT)
        rec.wait(60)
    return sent, len(_counts(bag).get("/joint_states", [])), achieved


def kill_window(tmp: Path, env: dict[str, str], index: int, kills: int
                ) -> tuple[float, int, int]:
    """(loss window s, joint_states lost, sent) of one SIGKILL after 3 s at 100 Hz and a
    part of a flush interval more (spread over the rounds, so the kill falls at different
    points of the recorder's flush cycle)."""
    from heli_nodes.messages import make_float_array, make_joint_state
    from node_runtime.embedded.messages import get_message

    bag = tmp / f"killed_{index}"
    rec = _recorder(bag, env, "flush_interval:=0.5")
    host = Host(["clock", "setpoint", "joint_states", "motor_voltages"])
    Clock = get_message("rosgraph_msgs/msg/Clock")
    n = 300 + round(50 * index / max(1, kills))
    try:
        host.wait_matched()
        start = time.monotonic()
        for k in range(n):
            ns = k * TS_NS
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
            host.pubs["clock"].publish(clock)
            host.pubs["setpoint"].publish(make_joint_state(ns, [0.1, 0.0]))
            host.pubs["joint_states"].publish(make_joint_state(ns, [0.0, 0.0], [0.0, 0.0]))
            host.pubs["motor_voltages"].publish(make_float_array(ns, [1.0, 2.0]))
            time.sleep(max(0.0, start + (k + 1) * 0.01 - time.monotonic()))
        rec.kill()
        rec.wait(30)
    finally:
        host.close()
    subprocess.run([sys.executable, "-m", "experiments.cli", "bag", "reindex", str(bag)],
                   env=env, check=True, capture_output=True, text=True, timeout=120)
    stamps = _counts(bag).get("/joint_states", [])
    last = stamps[-1] if stamps else -TS_NS
    return ((n - 1) * TS_NS - last) / 1e9, n - len(stamps), n


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="s of publishing per rate")
    parser.add_argument("--rates", default="2000,8000,16000,32000",
                        help="messages/s to try, comma-separated")
    parser.add_argument("--kills", type=int, default=3, help="SIGKILL rounds")
    args = parser.parse_args()

    import node_runtime.embedded as rt

    tmp = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    router, env = _loopback(tmp)
    os.environ.update(env)
    rt.init(args=["bench"])
    try:
        print(f"recorder_node throughput: joint_states for {args.seconds:g} s per rate via a"
              f" loopback router, cpus: {os.cpu_count()}, load {os.getloadavg()[0]:.1f}")
        best = 0.0
        for rate in (float(r) for r in args.rates.split(",")):
            sent, got, achieved = throughput(rate, args.seconds, tmp, env)
            print(f"  {rate:>8.0f} msg/s asked, {achieved:>8.0f} sent: {got} of {sent} recorded"
                  f" ({'no loss' if got == sent else f'{sent - got} lost'})")
            if got == sent:
                best = max(best, achieved)
        print(f"sustained without loss: {best:.0f} msg/s"
              f" ({best / 600:.1f}x the loop's 600 msg/s: 6 topics at 100 Hz)")
        windows = []
        for i in range(args.kills):
            window, lost, sent = kill_window(tmp, env, i, args.kills)
            windows.append(window)
            print(f"SIGKILL {i + 1}: {lost} of {sent} joint_states lost, loss window"
                  f" {window:.2f} s of stamps (bound: 1 s)")
        print(f"SIGKILL loss window: {min(windows):.2f}-{max(windows):.2f} s"
              f" over {len(windows)} kills")
    finally:
        rt.shutdown()
        router.terminate()
        router.wait(30)
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
