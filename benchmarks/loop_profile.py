"""Where the time of a lockstep sample goes: the whole loop in this process, each part timed.

    .venv/bin/python benchmarks/loop_profile.py [--scenario exp2_constrained]
                                                [--controller solidary-clipping]
                                                [--no-wrappers] [--listen]

Runs ``heli_loop`` (the simulator, the scenario's controller node and ``scenario_node`` on
one executor, in lockstep) in this process, through a ``zenoh_router`` process on a free
loopback port and a private ROS domain, with a timing wrapper around each function of
:data:`TIMED` (``perf_counter`` before and after; wrappers nest, so a caller's time
includes its callees'). Prints the loop's wall time from ``sample 0 published`` to the
scenario's end (per sample and as a real-time factor) and, per function, its calls, its
time per call and its time per sample, the largest first. The wrappers add about 0.5 µs
a call: compare the parts with each other and with the loop's time without them
(``--no-wrappers``), not with other machines.

The controller node makes and publishes its per-sample diagnostics only while someone
subscribes to ``diagnostics``; alone, the loop has no such subscriber. ``--listen`` starts
one in another process first (raw, as the recorder subscribes), so that the profile shows
what a recorded run costs: the diagnostics made, serialised and sent every sample.
"""

from __future__ import annotations

import argparse
import collections
import functools
import importlib
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from loopback import free_port

#: (module, class or None, function): the parts timed.
TIMED: tuple[tuple[str, str | None, str], ...] = (
    ("node_runtime.embedded.executor", "SingleThreadedExecutor", "_ready_timer"),
    ("node_runtime.embedded.subscription", "Subscription", "execute_one"),
    ("node_runtime.embedded.publisher", "Publisher", "publish"),
    ("heli_nodes.controller_node", "ControllerNode", "_on_joint_states"),
    ("heli_nodes.controller_node", "ControllerNode", "_on_setpoint"),
    ("heli_nodes.controller_node", "ControllerNode", "_send"),
    ("heli_nodes.controller_node", None, "read_joint_state"),
    ("heli_nodes.controller_loop", "ControllerLoop", "on_state"),
    ("heli_nodes.messages", "ReusedDiagnosticArray", "encode"),
    ("epsac_controller.controller", "EpsacController", "step"),
    ("lqr_controller.controller", "LqrController", "step"),
    ("heli_sim.node", "HeliSimNode", "_receive"),
    ("heli_sim.node", "HeliSimNode", "_send"),
    ("heli_sim.sim_loop", "SimLoop", "step"),
    ("heli_sim.plant", "HeliPlant", "step"),
    ("experiments.scenario_node", "ScenarioNode", "_on_clock"),
    ("experiments.scenario_node", "ScenarioNode", "_publish"),
)
#: The ``--listen`` subscriber: a process that takes the CDR bytes of ``diagnostics``.
LISTENER = """
import node_runtime as rt
from node_runtime.msg import DiagnosticArray

rt.init(args=["loop_profile_listener"])
node = rt.Node("loop_profile_listener", start_parameter_services=False)
qos = rt.QoSProfile(depth=10000, reliability=rt.ReliabilityPolicy.RELIABLE,
                    durability=rt.DurabilityPolicy.VOLATILE)
node.create_subscription(DiagnosticArray, "diagnostics", lambda payload: None, qos, raw=True)
print("listening", flush=True)
try:
    rt.spin(node)
except KeyboardInterrupt:
    pass
"""
_STAMP = re.compile(r"^\[INFO\] \[(\d+\.\d+)\] \[[^\]]+\]: (.*)$")


def _wrap(totals: dict[str, list[float]], module: str, owner_name: str | None,
          name: str) -> None:
    owner: Any = importlib.import_module(module)
    if owner_name is not None:
        owner = getattr(owner, owner_name)
    inner = getattr(owner, name)
    label = f"{owner_name or module.rsplit('.', 1)[-1]}.{name}"
    clock = time.perf_counter

    @functools.wraps(inner)
    def timed(*args: Any, **kwargs: Any) -> Any:
        start = clock()
        try:
            return inner(*args, **kwargs)
        finally:
            entry = totals[label]
            entry[0] += 1
            entry[1] += clock() - start

    setattr(owner, name, timed)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="exp2_constrained")
    parser.add_argument("--controller", default="solidary-clipping")
    parser.add_argument("--no-wrappers", action="store_true",
                        help="time the loop only (what the wrappers cost)")
    parser.add_argument("--listen", action="store_true",
                        help="a diagnostics subscriber in another process, as a recorder")
    args = parser.parse_args()
    directory = Path(tempfile.mkdtemp(prefix="loop_profile_"))
    port = free_port()
    from node_runtime.embedded.session import write_session_config_file

    config = write_session_config_file(directory / "session.json5",
                                       [f"tcp/127.0.0.1:{port}"], listen=["tcp/127.0.0.1:0"])
    os.environ.update({"ZENOH_SESSION_CONFIG_URI": str(config), "NODE_RUNTIME": "embedded",
                       "ROS_DOMAIN_ID": str(100 + os.getpid() % 50),
                       "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1"})
    router = subprocess.Popen([sys.executable, "-m", "node_runtime.router", "--listen",
                               f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE, text=True)
    log = directory / "loop.log"
    listener: subprocess.Popen[str] | None = None
    try:
        assert router.stdout is not None
        if "zenoh_router: ready" not in router.stdout.readline():
            raise RuntimeError("the router did not start")
        if args.listen:
            listener = subprocess.Popen([sys.executable, "-c", LISTENER],
                                        stdout=subprocess.PIPE, text=True)
            assert listener.stdout is not None
            if "listening" not in listener.stdout.readline():
                raise RuntimeError("the diagnostics listener did not start")
        totals: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0.0])
        for module, owner, name in () if args.no_wrappers else TIMED:
            _wrap(totals, module, owner, name)
        from experiments.heli_loop import main as heli_loop

        saved = os.dup(2)  # the nodes' log lines, for the stamps
        with log.open("w") as out:
            os.dup2(out.fileno(), 2)
            try:
                status = heli_loop(["heli_loop", "--scenario", args.scenario,
                                    "--controller", args.controller])
            except SystemExit as end:  # how the scenario node leaves the executor
                status = end.code if isinstance(end.code, int) else 1
            finally:
                os.dup2(saved, 2)
                os.close(saved)
    finally:
        if listener is not None:
            listener.send_signal(signal.SIGINT)
            try:
                listener.wait(10)
            except subprocess.TimeoutExpired:
                listener.kill()
                listener.wait(10)
        router.terminate()
        router.wait(10)
    stamps: dict[str, float] = {}
    n, sim_s = 0, 0.0
    for line in log.read_text(errors="replace").splitlines():
        m = _STAMP.match(line)
        if m and (m.group(2) == "sample 0 published" or " over: " in m.group(2)):
            stamps["start" if m.group(2).startswith("sample 0") else "end"] = float(m.group(1))
            samples = re.search(r"samples 0\.\.(\d+) published", m.group(2))
            if samples:
                n = int(samples.group(1)) + 1
            sim = re.search(r"sim time (\S+) s reached", m.group(2))
            if sim:
                sim_s = float(sim.group(1))
    if status != 0 or len(stamps) != 2:
        print(f"loop_profile: heli_loop ended with status {status}; log {log}", file=sys.stderr)
        return 1
    wall = stamps["end"] - stamps["start"]
    print(f"loop_profile: {args.scenario} / {args.controller}, {n} samples: "
          f"{wall:.3f} s from sample 0 to the end, {wall / n * 1e6:.0f} us per sample, "
          f"{sim_s / wall:.1f}x real time "
          f"({'no wrappers' if args.no_wrappers else 'with the wrappers'}"
          f"{', a diagnostics subscriber in another process' if args.listen else ''})")
    print(f"{'function':48s} {'calls':>7s} {'us/call':>8s} {'us/sample':>10s}")
    for label, (calls, seconds) in sorted(totals.items(), key=lambda kv: -kv[1][1]):
        if calls:
            print(f"{label:48s} {int(calls):7d} {seconds / calls * 1e6:8.1f} "
                  f"{seconds / n * 1e6:10.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
