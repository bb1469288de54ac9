"""The whole loop as a graph: lockstep speed, real-time latency and the highest rate.

    .venv/bin/python benchmarks/bench_graph.py [--duration 60] [--rate-duration 10]

Every run is real processes on loopback through a ``zenoh_router`` process on a free port
(a private ROS domain), each node's parameters derived from the run's scenario
(:func:`experiments.graph_parameters.loop_parameters`), as the graph tests do. This
process is a node too: it only listens to ``diagnostics``, in the real-time runs and in the
lockstep runs timed "+ listener".

1. **Lockstep real-time factor** of every controller of both experiments, with one process
   per node (``ros2z run`` of ``heli_sim_node``, the controller node and ``scenario_node``;
   target >= 10x) and with the three nodes in one process (``heli_loop``; target >= 50x):
   sim time over the wall time from the simulator's ``sample 0 published`` to the
   scenario's ``run ... over`` (the log lines' stamps; process start-up is printed apart).
   Each is timed with the loop's nodes alone (the targets' figures), then again with this
   process subscribed to ``diagnostics`` (what a recorder adds: the controller node makes
   its per-sample diagnostics only while someone subscribes, so then it makes, serialises
   and sends one every sample; this process takes the bytes, as a recorder does, and
   decodes only the simulator's).
2. **Real time at 100 Hz** over ``--duration`` s of a scenario of setpoint steps every 5 s
   (solidary EPSAC with clipping, one process per node): the simulator's state->command
   latency (its last diagnostics: p50 and p99 over the whole run, target p99 <= 2 ms;
   beside them the worst p99 of the run's disjoint windows of 1024 samples), its late
   samples (target 0, at most 1 %), and the CPU of each node process (utime + stime from
   ``/proc/<pid>/stat`` over the run, as a share of one core). Just before it, the
   middleware alone (``--floor-count`` round trips at 100 Hz between two processes, raw
   Zenoh and the node runtime, :func:`middleware_floor`): the loop's latency crosses the
   same two hops, so the ratio says how much of its p99 the loop's own work adds on this
   host at that moment.
3. **The highest rate**: the same run, ``--rate-duration`` s each, at Ts = 10, 5, 2 and
   1 ms (the scenario file's ``Ts``, so the simulator's and the controller's ``Ts`` too);
   a rate holds when at most 1 % of its samples are late.

The machine is shared: absolute figures move with its load (printed); compare within one
run.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from loopback import free_port
from node_stacks import node_stacks
from proc_stats import cpu_seconds, load_average

from heli_sim.sim_loop import LATENCY_WINDOW

PY = sys.executable
#: Every controller of both experiments.
EXPERIMENT_RUNS = [("exp1_lqr_vs_clipping", "lqr"), ("exp1_lqr_vs_clipping", "solidary-clipping"),
                   ("exp2_constrained", "solidary-clipping"),
                   ("exp2_constrained", "selfish-constrained"),
                   ("exp2_constrained", "solidary-constrained")]
CONTROLLER_EXECUTABLES = {"epsac": ("epsac_controller", "epsac_node"),
                          "lqr": ("lqr_controller", "lqr_node")}
TARGET_PER_NODE = 10.0  # x real time, lockstep, a process per node
TARGET_COMPOSED = 50.0  # x real time, lockstep, one process
TARGET_P99_MS = 2.0
LATE_LIMIT = 0.01  # share of late samples for real time to hold
RATES_TS = (0.01, 0.005, 0.002, 0.001)
_LOG = re.compile(r"^\[(?:INFO|WARN|ERROR)\] \[(\d+\.\d+)\] \[([^\]]+)\]: (.*)$")


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


class Process:
    """A child process writing its output to a file in the run's directory."""

    def __init__(self, args: list[str], env: dict[str, str], log: Path) -> None:
        self.log = log
        self._file = log.open("w")
        self.popen = subprocess.Popen(args, env=env, stdout=self._file,
                                      stderr=subprocess.STDOUT)

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def stamp_of(self, pattern: str) -> float | None:
        """The log stamp (wall s) of the first line of this process matching
        ``pattern``."""
        regex = re.compile(pattern)
        for line in self.text().splitlines():
            m = _LOG.match(line)
            if m and regex.search(m.group(3)):
                return float(m.group(1))
        return None

    def cpu_s(self) -> float | None:
        """utime + stime so far, s (None once it has gone)."""
        return cpu_seconds(self.popen.pid)

    def stop(self) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(5)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        self._file.close()


class Graph:
    """A router process, the environment pointing at it, and this process's node, which
    listens to ``diagnostics`` while :meth:`listen` says so."""

    def __init__(self, directory: Path) -> None:
        self.dir = directory
        port = free_port()
        from node_runtime.embedded.session import write_session_config_file

        config = write_session_config_file(directory / "session.json5",
                                           [f"tcp/127.0.0.1:{port}"],
                                           listen=["tcp/127.0.0.1:0"])
        self.env = dict(os.environ)
        self.env.update({"ZENOH_SESSION_CONFIG_URI": str(config), "NODE_RUNTIME": "embedded",
                         "ROS_DOMAIN_ID": str(150 + os.getpid() % 50),
                         "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1", "PYTHONUNBUFFERED": "1"})
        self.env.pop("ZENOH_ROUTER_CONFIG_URI", None)
        os.environ.update({k: self.env[k] for k in ("ZENOH_SESSION_CONFIG_URI", "NODE_RUNTIME",
                                                     "ROS_DOMAIN_ID",
                                                     "ZENOH_ROUTER_CHECK_ATTEMPTS")})
        self.router = Process([PY, "-m", "node_runtime.router", "--listen",
                               f"tcp/127.0.0.1:{port}"], self.env, directory / "router.log")
        deadline = time.monotonic() + 20
        while "zenoh_router: ready" not in self.router.text():
            if time.monotonic() > deadline:
                raise RuntimeError("the router did not start:\n" + self.router.text())
            time.sleep(0.05)
        self._statuses: list[dict[str, str]] = []
        import node_runtime as rt
        from node_runtime.msg import DiagnosticArray

        rt.init(args=["bench_graph"])
        self._rt = rt
        self.node = rt.Node("bench_graph", start_parameter_services=False)
        self._diagnostics_type = DiagnosticArray
        self._listener: Any = None
        self.executor = rt.SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._count = 0
        self._procs: list[Process] = []

    def listen(self, on: bool) -> None:
        """Subscribe to ``diagnostics`` (``on``) or not: a subscriber in another process
        makes the nodes serialise and send every diagnostics message, so the lockstep runs
        are timed both without and with it. The subscription takes the CDR bytes, as a
        recorder's does, and decodes only the simulator's statuses."""
        if on and self._listener is None:
            deep = self._rt.QoSProfile(depth=10_000,
                                       reliability=self._rt.ReliabilityPolicy.RELIABLE,
                                       durability=self._rt.DurabilityPolicy.VOLATILE)
            self._listener = self.node.create_subscription(
                self._diagnostics_type, "diagnostics", self._on_diagnostics, deep, raw=True)
        elif not on and self._listener is not None:
            self.node.destroy_subscription(self._listener)
            self._listener = None

    def _on_diagnostics(self, payload: bytes) -> None:
        # raw, as a recorder subscribes: only the simulator's statuses are decoded, so
        # the controller's (every sample) cost this process little CPU beside the loop
        if b"heli_sim" not in payload[:96]:
            return
        from node_runtime.embedded.serialization import deserialize

        msg: Any = deserialize(self._diagnostics_type, payload)
        self._statuses += [{kv.key: kv.value for kv in status.values}
                           for status in msg.status if status.name == "heli_sim"]

    def sim_statuses(self) -> list[dict[str, str]]:
        """The simulator's statuses received since the last :meth:`clear`."""
        return list(self._statuses)

    def clear(self) -> None:
        self._statuses.clear()

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str,
                   proc: Process, every: Callable[[], None] | None = None) -> None:
        """Spin this process's node (the diagnostics come in) until ``done()``, calling
        ``every()`` between; RuntimeError with ``proc``'s output after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise RuntimeError(f"{what}: not within {timeout} s; {proc.log.name}:\n"
                                   + proc.text()[-2000:] + self._stacks())
            self.executor.spin_once(timeout_sec=0.05)
            if every is not None:
                every()

    def wait_log(self, proc: Process, pattern: str, timeout: float) -> None:
        """Until ``proc`` has logged a line matching ``pattern``."""
        self.spin_until(lambda: proc.stamp_of(pattern) is not None
                        or proc.popen.poll() is not None, timeout, pattern, proc)
        if proc.stamp_of(pattern) is None:
            raise RuntimeError(f"{proc.log.name} ended before {pattern!r}:\n"
                               + proc.text()[-2000:])

    def wait_exit(self, proc: Process, timeout: float,
                  every: Callable[[], None] | None = None) -> int:
        """``proc``'s exit status."""
        self.spin_until(lambda: proc.popen.poll() is not None, timeout,
                        f"{proc.log.name} to exit", proc, every)
        return proc.popen.returncode

    def start(self, name: str, *args: str) -> Process:
        self._count += 1
        proc = Process([PY, "-m", "node_runtime.cli", "run", *args], self.env,
                       self.dir / f"{self._count:02d}-{name}.log")
        self._procs.append(proc)
        return proc

    def _stacks(self) -> str:
        """Every running node's thread stacks (:func:`node_stacks.node_stacks`): where a
        node was when a wait ran out."""
        dumps = node_stacks({proc.log.name: (proc.popen, proc.log) for proc in self._procs})
        return "".join(f"\n--- {name}, stacks (SIGUSR1):\n{text}"
                       for name, text in dumps.items())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rt.try_shutdown()
        self.router.stop()


def _parameters(graph: Graph, scenario: str, controller: str, mode: str) -> tuple[Path, str]:
    from experiments.graph_parameters import loop_parameters, parameter_file_text

    nodes = loop_parameters(scenario, controller, mode)
    path = graph.dir / f"{Path(scenario).stem}-{controller or 'first'}-{mode}.yaml"
    path.write_text(parameter_file_text(nodes), encoding="utf-8")
    (node,) = (n for n in nodes if n in CONTROLLER_EXECUTABLES)
    return path, node


def _duration(scenario: str) -> float:
    from experiments.scenario_file import resolve_scenario

    return resolve_scenario(scenario).duration


# -- 1. lockstep -------------------------------------------------------------------------
def lockstep_run(graph: Graph, scenario: str, controller: str, composed: bool) -> dict[str, Any]:
    """One lockstep run; its real-time factor without and with process start-up."""
    started = time.monotonic()
    if composed:
        loop = graph.start("heli_loop", "experiments", "heli_loop", "--scenario", scenario,
                           "--controller", controller)
        sim = end = loop
        procs = [loop]
    else:
        params, node = _parameters(graph, scenario, controller, "lockstep")
        package, executable = CONTROLLER_EXECUTABLES[node]
        file = ("--ros-args", "--params-file", str(params))
        procs = [graph.start(node, package, executable, *file),
                 graph.start("heli_sim", "heli_sim", "heli_sim_node", *file),
                 graph.start("scenario", "experiments", "scenario_node", *file)]
        sim, end = procs[1], procs[2]
    try:
        status = graph.wait_exit(end, 300)
        total = time.monotonic() - started
        first = sim.stamp_of(r"^sample 0 published")
        last = end.stamp_of(r"^run \S+ over")
        if status != 0 or first is None or last is None:
            raise RuntimeError(f"{scenario}/{controller}: exit {status}:\n"
                               + end.text()[-2000:])
    finally:
        for p in procs:
            p.stop()
    sim_s = _duration(scenario)
    return {"run_s": last - first, "total_s": total, "rtf": sim_s / (last - first),
            "rtf_total": sim_s / total}


# -- 2. and 3. real time -------------------------------------------------------------------
def steps_scenario(directory: Path, duration: float, Ts: float) -> Path:
    """A scenario file: solidary EPSAC with clipping, a setpoint step every 5 s from 1 s
    on (pitch 0.2 rad, yaw 0.3 rad, pitch back to 0, yaw back to 0, again)."""
    cycle = [("pitch", 0.2), ("yaw", 0.3), ("pitch", 0.0), ("yaw", 0.0)]
    events = [{"at": 1.0 + 5.0 * i, "kind": "setpoint", "axis": cycle[i % 4][0],
               "value": cycle[i % 4][1]} for i in range(int((duration - 1.0) // 5.0) + 1)
              if 1.0 + 5.0 * i < duration]
    doc = {"name": f"steps_{duration:g}s_Ts{Ts * 1e3:g}ms", "duration": duration, "Ts": Ts,
           "events": events,
           "controllers": [{"name": "solidary-clipping", "type": "epsac",
                            "params": {"strategy": "solidary", "constraints": "clipping"}}],
           "windows": {"full": [0.0, duration]}}
    path = directory / f"{doc['name']}.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


class CpuSampler:
    """utime + stime of each process, read every 0.2 s of wall time while it runs."""

    def __init__(self, procs: dict[str, Process]) -> None:
        self.procs = procs
        self.points: dict[str, list[tuple[float, float]]] = {name: [] for name in procs}
        self._next = 0.0

    def __call__(self) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + 0.2
        for name, proc in self.procs.items():
            cpu = proc.cpu_s()
            if cpu is not None:
                self.points[name].append((now, cpu))

    def shares(self) -> dict[str, float]:
        """CPU time over wall time of each process, between its first and last reading."""
        return {name: (p[-1][1] - p[0][1]) / (p[-1][0] - p[0][0])
                for name, p in self.points.items() if len(p) >= 2}


def realtime_run(graph: Graph, duration: float, Ts: float) -> dict[str, Any]:
    """One real-time run: the simulator's figures and each node process's CPU share."""
    scenario = steps_scenario(graph.dir, duration, Ts)
    params, node = _parameters(graph, str(scenario), "", "realtime")
    package, executable = CONTROLLER_EXECUTABLES[node]
    file = ("--ros-args", "--params-file", str(params))
    controller = graph.start(node, package, executable, *file)
    procs = {node: controller}
    sampler = CpuSampler(procs)
    try:
        graph.wait_log(controller, r"controller in realtime mode", 60)
        graph.clear()
        procs["scenario_node"] = graph.start("scenario", "experiments", "scenario_node", *file)
        procs["heli_sim"] = graph.start("heli_sim", "heli_sim", "heli_sim_node", *file)
        graph.wait_log(procs["heli_sim"], r"^sample 0 published", 60)
        sampler = CpuSampler(procs)
        status = graph.wait_exit(procs["scenario_node"], duration + 60, sampler)
        if status != 0:
            raise RuntimeError(f"real time Ts={Ts}: scenario exit {status}:\n"
                               + procs["scenario_node"].text()[-2000:])
        end = time.monotonic() + 0.3  # the simulator's next report
        graph.spin_until(lambda: time.monotonic() > end, 5, "a last report", procs["heli_sim"])
    finally:
        for p in procs.values():
            p.stop()
    statuses = [s for s in graph.sim_statuses() if s.get("mode") == "realtime"]
    if not statuses:
        raise RuntimeError("no diagnostics from heli_sim")
    last = statuses[-1]
    windows = _latency_windows(statuses)
    steps, late = int(last["steps"]), int(last["late"])
    return {"Ts": Ts, "steps": steps, "late": late, "late_share": late / max(1, steps),
            "p50_ms": float(last["latency_run_p50_s"]) * 1e3,
            "p99_ms": float(last["latency_run_p99_s"]) * 1e3,
            "worst_window_p99_ms": max(w[1] for w in windows) * 1e3,
            "max_ms": float(last["latency_max_s"]) * 1e3,
            "count": int(last["latency_count"]), "windows": len(windows), "cpu": sampler.shares(),
            "watchdog": int(last["watchdog_activations"])}


def middleware_floor(graph: Graph, count: int) -> dict[str, dict[str, float]]:
    """Round trips at 100 Hz between this process and a child, through the graph's
    router: raw Zenoh (zenoh-python's default callbacks, on its dispatch thread) and the
    node runtime end to end (a JointState each way, the hand-over to the spinning thread
    on both sides), as ``bench_runtime.py``'s ping-pong measures them. A state->command
    latency crosses the same two hops and hand-overs, and adds the loop's own work: these
    are its floor on this host at that moment."""
    from bench_runtime import _report, run_ours, run_raw

    warmup = max(1, count // 20)
    return {"raw Zenoh": _report(run_raw("pingpong", count, 100.0, graph.env,
                                         indirect=True), warmup),
            "node runtime": _report(run_ours("pingpong", count, 100.0, graph.env), warmup)}


def _latency_windows(statuses: list[dict[str, str]]) -> list[tuple[float, float]]:
    """(p50, p99) s of disjoint windows of the simulator's latency (how even the tail is
    over the run, beside the run's own percentiles): a report each time
    ``latency_count`` has grown by the window (1024 samples) since the last one taken,
    and the last report."""
    taken: list[tuple[float, float]] = []
    counted = 0
    for s in statuses:
        count = int(s.get("latency_count", "0"))
        if count >= counted + LATENCY_WINDOW:
            taken.append((float(s["latency_p50_s"]), float(s["latency_p99_s"])))
            counted = count
    last = statuses[-1]
    if int(last.get("latency_count", "0")) > counted or not taken:
        taken.append((float(last["latency_p50_s"]), float(last["latency_p99_s"])))
    return taken


# -- the report ------------------------------------------------------------------------
def _section(title: str, run: Callable[[], None]) -> None:
    print(f"\n{title} (load average {load_average()})", flush=True)
    run()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0,
                        help="s of the 100 Hz real-time run (default 60)")
    parser.add_argument("--rate-duration", type=float, default=10.0,
                        help="s of each run of the rate sweep (default 10)")
    parser.add_argument("--floor-count", type=int, default=1500,
                        help="round trips of each middleware floor measurement (default "
                             "1500, 15 s at 100 Hz)")
    args = parser.parse_args()
    if args.floor_count < 100:
        parser.error("--floor-count must be >= 100")
    if args.duration < 5 or args.rate_duration < 2:
        parser.error("--duration must be >= 5 s and --rate-duration >= 2 s")
    os.environ["NODE_RUNTIME"] = "embedded"  # before node_runtime is imported
    directory = Path(tempfile.mkdtemp(prefix="bench_graph_"))
    graph = Graph(directory)
    print(f"bench_graph: every node a process on loopback via a router process; cpus "
          f"{os.cpu_count()}; logs in {directory}")
    try:
        def lockstep() -> None:
            print("the loop's nodes alone, then with this process subscribed to diagnostics "
                  "(+ listener: the controller's diagnostics made, serialised and sent "
                  "every sample)")
            print(f"{'run':<42}{'per node':>10}{'(start-up)':>12}{'+ listener':>12}"
                  f"{'one process':>13}{'(start-up)':>12}{'+ listener':>12}")
            rows = []
            for scenario, controller in EXPERIMENT_RUNS:
                graph.listen(False)
                split = lockstep_run(graph, scenario, controller, composed=False)
                together = lockstep_run(graph, scenario, controller, composed=True)
                graph.listen(True)
                split_l = lockstep_run(graph, scenario, controller, composed=False)
                together_l = lockstep_run(graph, scenario, controller, composed=True)
                rows.append((split, together, split_l, together_l))
                print(f"{scenario + '/' + controller:<42}{split['rtf']:>9.1f}x"
                      f"{split['rtf_total']:>11.1f}x{split_l['rtf']:>11.1f}x"
                      f"{together['rtf']:>12.1f}x{together['rtf_total']:>11.1f}x"
                      f"{together_l['rtf']:>11.1f}x", flush=True)
            worst = [min(r[i]["rtf"] for r in rows) for i in range(4)]
            print(f"lockstep, a process per node: slowest {worst[0]:.1f}x real time "
                  f"(target >= {TARGET_PER_NODE:g}x): {_met(worst[0] >= TARGET_PER_NODE)}; "
                  f"with the listener {worst[2]:.1f}x")
            print(f"lockstep, one process (heli_loop): slowest {worst[1]:.1f}x real "
                  f"time (target >= {TARGET_COMPOSED:g}x): "
                  f"{_met(worst[1] >= TARGET_COMPOSED)}; with the listener {worst[3]:.1f}x")

        def realtime() -> None:
            floor = middleware_floor(graph, args.floor_count)
            graph.listen(True)  # the simulator's latency figures come on diagnostics
            r = realtime_run(graph, args.duration, 0.01)
            print(f"{r['steps']} samples at 100 Hz, {r['count']} latencies: state->command "
                  f"p50 {r['p50_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms over the run (worst "
                  f"of {r['windows']} windows of {LATENCY_WINDOW}: p99 "
                  f"{r['worst_window_p99_ms']:.3f} ms), max {r['max_ms']:.3f} ms; late {r['late']} "
                  f"({r['late_share'] * 100:.2f} %); watchdog expiries {r['watchdog']}")
            print("CPU per node process (share of one core over the run): "
                  + ", ".join(f"{n} {v * 100:.1f} %" for n, v in r["cpu"].items()))
            print(f"the middleware alone just before, {args.floor_count} round trips at 100 Hz "
                  "between two processes (bench_runtime.py's ping-pong): "
                  + "; ".join(f"{name} p50 {f['median_ms']:.3f} ms, p99 {f['p99_ms']:.3f} ms"
                              for name, f in floor.items())
                  + f"; the loop's p99 is {r['p99_ms'] / floor['node runtime']['p99_ms']:.2f}x "
                  "the node runtime's round trip and "
                  f"{r['p99_ms'] / floor['raw Zenoh']['p99_ms']:.2f}x raw Zenoh's")
            print(f"p99 latency <= {TARGET_P99_MS:g} ms: {_met(r['p99_ms'] <= TARGET_P99_MS)}; "
                  f"late samples 0 (at most {LATE_LIMIT * 100:g} %): "
                  f"{'met' if r['late'] == 0 else _met(r['late_share'] <= LATE_LIMIT)}"
                  + (" (within the 1 %, not 0)" if 0 < r["late_share"] <= LATE_LIMIT else ""))

        def rates() -> None:
            print(f"{'Ts':>8}{'rate':>9}{'samples':>9}{'late':>7}{'late %':>8}{'p50 ms':>8}"
                  f"{'p99 ms':>8}  CPU sim/controller/scenario   holds (<= 1 % late)")
            held = []
            for Ts in RATES_TS:
                r = realtime_run(graph, args.rate_duration, Ts)
                ok = r["late_share"] <= LATE_LIMIT
                if ok:
                    held.append(Ts)
                cpu = "/".join(f"{r['cpu'].get(n, float('nan')) * 100:.0f}%" for n in
                               ("heli_sim", "epsac", "scenario_node"))
                print(f"{Ts * 1e3:>6g}ms{1 / Ts:>7.0f}Hz{r['steps']:>9}{r['late']:>7}"
                      f"{r['late_share'] * 100:>8.2f}{r['p50_ms']:>8.3f}{r['p99_ms']:>8.3f}"
                      f"  {cpu:<29}{'holds' if ok else 'does NOT hold'}", flush=True)
            best = min(held) if held else None
            print("highest rate that holds: " + (f"{1 / best:.0f} Hz (Ts = {best * 1e3:g} ms)"
                                                  if best else "none"))

        _section("1. lockstep real-time factor (sim time / wall time from sample 0 to the "
                 "scenario's end)", lockstep)
        _section(f"2. real time at 100 Hz for {args.duration:g} s (a process per node, "
                 "solidary EPSAC with clipping)", realtime)
        _section(f"3. highest rate of real time ({args.rate_duration:g} s each, a process "
                 "per node)", rates)
    finally:
        graph.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
