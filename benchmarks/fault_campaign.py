"""Fault campaign and soak of the running graph: faults injected at seeded random times
into a real-time graph and a lockstep one, and a long real-time run watched for leaks.

    .venv/bin/python benchmarks/fault_campaign.py [--seed 1] [--mode realtime|lockstep|both]
        [--short] [--soak SECONDS] [--out DIR] [--json FILE]

Every graph is real processes on loopback (a free port, a private ROS domain): a
``zenoh_router``, ``recorder_node``, ``lqr_node``, ``heli_sim_node`` and ``scenario_node``
started with ``ros2z run`` and the run's parameter file
(:func:`experiments.graph_parameters.loop_parameters`), all killed when the campaign ends
however it ends (stopped in order, and the kernel's parent-death signal besides). This
process is a node of the graph too (the *probe*): it listens to ``joint_states``,
``setpoint`` and ``diagnostics`` and injects the faults. The scenario is LQR with a
setpoint step every 5 s, long enough never to end during the campaign.

**Faults** (each kind ``--count`` times per mode, 1 with ``--short``; node kills in turn,
the other kinds shuffled among them, a seeded random pause of wall time before each):

- ``kill_controller``, ``kill_scenario``, ``kill_recorder``: SIGKILL, then the node started
  again (the recorder into a new bag: the killed one is reindexed afterwards);
- ``kill_simulator``: SIGKILL of ``heli_sim_node``; a new simulator starts a new run at
  sample 0 (docs/graph.md: a state older than the last one answered is dropped), so the
  controller and the scenario are stopped (SIGINT) and started again with it, as an
  operator restarts a run; the recorder records on;
- ``stop_controller``: SIGSTOP of the controller for 3x the simulator's watchdog, SIGCONT;
- ``restart_router``: SIGKILL of the router, started again on its port 1 s later;
- ``malformed``: a burst on every topic a node of the graph subscribes to (found in the
  graph's liveliness tokens): NaN, inf, wrong lengths, wrong names, wrong stamp labels
  and oversized arrays (JointState, Float64MultiArray), and for every topic truncated,
  garbage, empty and oversized CDR payloads;
- ``parameter_flood``: set_parameters requests to the simulator and the controller, a
  third valid (in range), the rest refused (wrong type, out of range, unknown name,
  read-only); every reply must be the expected one and afterwards each node's parameters
  must be the last valid values sent.

**Survived**: within ``--recovery-limit`` s of wall time (default
:data:`RECOVERY_LIMIT_S`, the target) after the fault ends (the node started again,
SIGCONT, the router started, the burst or flood sent) the loop is back to normal, that
is, over a window of :data:`WINDOW_S` s starting after the fault's end: ``joint_states``
arrive at the probe at 80 % of the expected rate or more (real time: 1/Ts; lockstep: 50
samples/s at least), so do setpoints; every simulator
diagnostics message of the window has the watchdog inactive and no safe voltages
applied, and its ``commands`` counter grew by at least half its ``steps`` (the
controller answers the states; in real time a late answer counts: lateness is load, and
the soak measures it); the controller's latest diagnostics are at level OK. The time
from the fault's end to the start of the first such window is its recovery time.
A flood also needs its replies and parameters right. A longer ``--recovery-limit``
makes the campaign a liveness check (every fault recovered from, however slowly, as the
test suite runs it on a shared machine); the target stays :data:`RECOVERY_LIMIT_S`, and
a recovery beyond it is reported as a target not met.

**Samples lost** around a fault: the on-grid ``joint_states`` stamps that no bag holds
(every bag of the run together, the killed recorders' after reindexing), in runs of
consecutive stamps. A fault's window runs from 3 s before it (or the end of the previous
fault's window) to 1 s after its recovery (or 1.5 s before the next fault; for a killed
recorder, at least up to the new bag's first sample). A run overlapping a killed
recorder's window is that kill's (a recorder lagging behind loses more than its last
flush interval); any other run counts for the window holding its first stamp (as the
probe saw it), and runs outside every window are printed apart. The last samples of a
killed simulator's run that reached the probe but no bag (published as it died) are
printed apart too. Target: none lost, except for ``kill_recorder``: the first sample
missing before the kill was published at most :data:`RECORDER_PROMISE_S` s of wall time
before it (the recorder's flush interval is 0.5 s; in lockstep a second holds more than
100 samples); what is published while no recorder runs is printed apart.

**Unexpected deaths**: any process of the graph that exits without being told to.

**Soak** (``--soak SECONDS``, real time only): the graph for that long, then the
simulator's late samples, its state->command latency over the whole run (p50, p99 and
max, from its last report) and the resident memory (VmRSS) of
every process 10 s after the start and at the end. Target: no process grows by more
than :data:`RSS_GROWTH_LIMIT_KB` kB and :data:`RSS_GROWTH_LIMIT` of its start, no sample
lost, no death.

The exit status is 1 when a target is missed. The machine is shared: recovery times and
latency move with its load (printed).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml
from loopback import free_port
from node_stacks import node_stacks
from proc_stats import cpu_seconds, load_average

from heli_contract.topics import JOINT_NAMES
from heli_nodes.messages import stamp_ns

PY = sys.executable
TS = 0.01
TS_NS = 10_000_000
#: s of wall time after a fault's end within which the loop must be back to normal (the
#: target; ``--recovery-limit`` may wait longer).
RECOVERY_LIMIT_S = 20.0
#: s over which "normal" is judged.
WINDOW_S = 1.0
#: s of samples the recorder may lose before a SIGKILL (its flush interval is 0.5 s).
RECORDER_PROMISE_S = 1.0
#: Soak: memory growth beyond noise, both bounds exceeded.
RSS_GROWTH_LIMIT_KB = 10_240
RSS_GROWTH_LIMIT = 0.10
#: The simulator's watchdog (s, its default); a stopped controller stays stopped 3x this.
WATCHDOG_S = 0.5
KILL_ORDER = ("kill_controller", "kill_scenario", "kill_recorder", "kill_simulator")
OTHER_KINDS = ("stop_controller", "restart_router", "malformed", "parameter_flood")
KINDS = (*KILL_ORDER, *OTHER_KINDS)
READY = {"controller": r"controller in (realtime|lockstep) mode",
         "recorder": r"recording \d+ topics",
         "simulator": r"sample 0 published",
         "scenario": None}


# -- processes -------------------------------------------------------------------------
#: Run before a child's own command line (``python -c _DIE_WITH_PARENT -m ...``): the
#: kernel sends it SIGKILL when the campaign ends, however it ends (PR_SET_PDEATHSIG,
#: kept across the ``execv``), so no node outlives it.
_DIE_WITH_PARENT = ("import ctypes, os, sys; ctypes.CDLL(None).prctl(1, 9); "
                    "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])")


#: A line of Zenoh's own log (``RUST_LOG``): time stamp, level, thread, target, message.
_ZENOH_LINE = re.compile(r"(?P<stamp>\d{4}-\d\d-\d\dT[\d:.]+Z)\s+(?P<level>WARN|ERROR)\s+"
                         r"\S+\s+(?P<target>[\w:]+):\s*(?P<message>.*)")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


class Child:
    """A child process (in the campaign's process group: a test's or a terminal's signal
    to the group reaches it too), its output in a log file."""

    def __init__(self, name: str, args: list[str], env: dict[str, str], log: Path) -> None:
        self.name = name
        self.log = log
        self._file = log.open("w")
        self.popen = subprocess.Popen([PY, "-c", _DIE_WITH_PARENT, *args], env=env,
                                      stdout=self._file, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL)
        self.started = time.monotonic()
        self.expected_end = False
        self._interrupted = False

    @property
    def pid(self) -> int:
        return self.popen.pid

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def wait_line(self, pattern: str, timeout: float) -> None:
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while not regex.search(self.text()):
            if self.popen.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"{self.name}: {pattern!r} not seen within {timeout} s "
                                   f"(exit {self.popen.poll()}); its log:\n{self.text()[-2000:]}")
            time.sleep(0.05)

    def signal(self, sig: int) -> None:
        if self.popen.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        """SIGKILL, waited for."""
        self.expected_end = True
        self.signal(signal.SIGKILL)
        self.popen.wait(10)
        self._file.close()

    def interrupt(self) -> None:
        """SIGCONT (in case it is stopped) and SIGINT, once."""
        self.expected_end = True
        if not self._interrupted:
            self._interrupted = True
            self.signal(signal.SIGCONT)
            self.signal(signal.SIGINT)

    def stop(self, timeout: float = 8.0) -> int | None:
        """:meth:`interrupt`, SIGKILL after ``timeout``; its exit status."""
        self.interrupt()
        try:
            self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            self.popen.wait(10)
        self._file.close()
        return self.popen.returncode

    def rss_kb(self) -> int | None:
        try:
            for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        except OSError:
            return None
        return None

    def cpu_s(self) -> float | None:
        """CPU time used so far (user + system), s."""
        return cpu_seconds(self.pid)


# -- the probe: this process's node ------------------------------------------------------
@dataclass
class Status:
    wall: float
    level: int
    values: dict[str, str]


class Probe:
    """A node of this process in the graph: watches ``joint_states``, ``setpoint`` and
    ``diagnostics`` (raw, decoded here: the probe's own bad messages reach it too) on a
    thread of its own, publishes the bad messages and calls the parameter services."""

    def __init__(self, controller: str, domain_id: int) -> None:
        import node_runtime as rt
        from node_runtime.embedded import Context

        self.rt = rt
        self.controller = controller
        self.context = Context()
        self.context.init(["fault_campaign"], domain_id=domain_id,
                          install_signal_handlers=False)
        self.node = rt.Node("fault_campaign", context=self.context,
                            start_parameter_services=False)
        self._lock = threading.Lock()
        self.epoch = 0
        #: (wall time, epoch, stamp ns) of every decodable joint_states received.
        self.states: list[tuple[float, int, int]] = []
        self.setpoint_walls: list[float] = []
        self.sim_status: Status | None = None
        self.controller_status: Status | None = None
        self.sim_statuses: list[Status] = []
        deep = rt.QoSProfile(depth=10_000, reliability=rt.ReliabilityPolicy.RELIABLE,
                             durability=rt.DurabilityPolicy.VOLATILE)
        from node_runtime.embedded import serialization
        from node_runtime.msg import DiagnosticArray, JointState

        self._decode = serialization.deserialize
        self._JointState, self._DiagnosticArray = JointState, DiagnosticArray
        self._subscriptions = {
            "joint_states": self.node.create_subscription(
                JointState, "joint_states", self._on_state, deep, raw=True),
            "setpoint": self.node.create_subscription(
                JointState, "setpoint", self._on_setpoint, deep, raw=True),
            "diagnostics": self.node.create_subscription(
                DiagnosticArray, "diagnostics", self._on_diagnostics, deep, raw=True),
        }
        self._publishers: dict[tuple[str, str], Any] = {}
        self._clients: dict[str, Any] = {}
        self.executor = rt.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    # callbacks (the probe's thread) ------------------------------------------------------
    def _on_state(self, data: bytes) -> None:
        try:
            msg = self._decode(self._JointState, data)
        except Exception:
            return
        if tuple(msg.name) != JOINT_NAMES:
            return
        ns = stamp_ns(msg.header.stamp)
        if ns % TS_NS:
            return
        with self._lock:
            self.states.append((time.monotonic(), self.epoch, ns))

    def _on_setpoint(self, data: bytes) -> None:
        try:
            msg = self._decode(self._JointState, data)
        except Exception:
            return
        if tuple(msg.name) == JOINT_NAMES:
            with self._lock:
                self.setpoint_walls.append(time.monotonic())

    def _on_diagnostics(self, data: bytes) -> None:
        try:
            msg = self._decode(self._DiagnosticArray, data)
        except Exception:
            return
        now = time.monotonic()
        for s in msg.status:
            if s.name not in ("heli_sim", self.controller):
                continue
            status = Status(now, int(s.level[0]), {kv.key: kv.value for kv in s.values})
            with self._lock:
                if s.name == "heli_sim":
                    self.sim_status = status
                    self.sim_statuses.append(status)
                else:
                    self.controller_status = status

    # what was received (the campaign's thread) -------------------------------------------
    def count_since(self, since: float) -> tuple[int, int]:
        """(distinct joint_states stamps, setpoints) received since wall time ``since``."""
        with self._lock:
            stamps = {(e, ns) for w, e, ns in self.states[-5000:] if w >= since}
            setpoints = sum(1 for w in self.setpoint_walls[-5000:] if w >= since)
        return len(stamps), setpoints

    def latest(self) -> tuple[Status | None, Status | None]:
        with self._lock:
            return self.sim_status, self.controller_status

    def sim_statuses_since(self, since: float) -> list[Status]:
        with self._lock:
            return [s for s in self.sim_statuses[-200:] if s.wall >= since]

    def last_state(self) -> tuple[int, int] | None:
        """(epoch, stamp) of the latest joint_states received."""
        with self._lock:
            return self.states[-1][1:] if self.states else None

    def state_log(self) -> list[tuple[float, int, int]]:
        with self._lock:
            return list(self.states)

    def new_epoch(self) -> None:
        with self._lock:
            self.epoch += 1

    def subscribed_topics(self) -> dict[str, str]:
        """``{topic: type}`` of every subscription of the graph but the probe's."""
        from node_runtime.embedded.liveliness import EntityKind

        return {t.topic: t.type_name for t in self.context.graph.tokens(EntityKind.SUBSCRIPTION)
                if t.node_fqn != "/fault_campaign"}

    def reception(self) -> dict[str, Any]:
        """Where the probe's own reception stands, to tell a stalled probe from a
        stalled graph: per subscription the samples Zenoh handed over (``received``),
        those whose callback ran (``delivered``) and those waiting; the routers this
        session has a link to and the nodes it has none to; and what the spinning thread
        is doing."""
        from node_runtime.embedded.liveliness import EntityKind

        info = self.context.session.info
        peers = {str(z) for z in info.peers_zid()}
        unlinked = sorted({t.node_fqn for t in self.context.graph.tokens(EntityKind.NODE)
                           if t.node_fqn != "/fault_campaign" and t.zid not in peers})
        frame = sys._current_frames().get(self._thread.ident or -1)
        where = "".join(traceback.format_stack(frame)[-3:]) if frame is not None else "-"
        return {"subscriptions": {name: {"received": sub.stats.received,
                                         "delivered": sub.stats.delivered,
                                         "queued": sub.queued()}
                                  for name, sub in self._subscriptions.items()},
                "routers": len(info.routers_zid()),
                "unlinked_nodes": unlinked,
                "spin_thread": where.strip()}

    # faults ------------------------------------------------------------------------------
    def publisher(self, topic: str, msgtype: str) -> Any:
        key = (topic, msgtype)
        if key not in self._publishers:
            qos = self.rt.QoSProfile(depth=1000, reliability=self.rt.ReliabilityPolicy.RELIABLE,
                                     durability=self.rt.DurabilityPolicy.VOLATILE)
            self._publishers[key] = self.node.create_publisher(self.rt.get_message(msgtype),
                                                               topic, qos)
        return self._publishers[key]

    def client(self, fqn: str) -> Any:
        if fqn not in self._clients:
            self._clients[fqn] = self.node.create_client(
                self.rt.get_service("rcl_interfaces/srv/SetParameters"),
                f"{fqn}/set_parameters")
        return self._clients[fqn]

    def get_parameters(self, fqn: str, names: list[str], timeout: float = 5.0) -> list[Any]:
        client = self.node.create_client(self.rt.get_service("rcl_interfaces/srv/GetParameters"),
                                         f"{fqn}/get_parameters")
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise RuntimeError(f"{fqn}/get_parameters: not available")
            request = client.srv_type.Request()
            request.names = names
            return [_value_of(v) for v in client.call(request, timeout_sec=timeout).values]
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def _value_of(value: Any) -> Any:
    return {1: value.bool_value, 2: value.integer_value, 3: value.double_value,
            4: value.string_value}.get(value.type)


# -- malformed messages ----------------------------------------------------------------
def _cdr(msg: Any) -> bytes:
    from node_runtime.embedded import serialization

    return serialization.serialize(msg)


def _joint_state(position: list[float], velocity: list[float],
                 names: list[str] | None = None) -> Any:
    from node_runtime.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 1  # off the sample grid
    msg.name = ["pitch", "yaw"] if names is None else names
    msg.position = position
    msg.velocity = velocity
    return msg


def _float_array(data: list[float], label: str | None = "stamp_ns=1") -> Any:
    from node_runtime.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    if label is not None:
        msg.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    msg.data = data
    return msg


def bad_payloads(msgtype: str, rng: random.Random) -> list[tuple[str, bytes]]:
    """``(what, payload)`` of one burst on a topic of ``msgtype``."""
    import node_runtime as rt

    nan, inf = math.nan, math.inf
    typed: list[tuple[str, Any]] = []
    if msgtype == "sensor_msgs/msg/JointState":
        typed = [("nan", _joint_state([nan, 0.0], [0.0, 0.0])),
                 ("inf", _joint_state([0.0, inf], [-inf, 0.0])),
                 ("short", _joint_state([0.1], [0.0])),
                 ("long", _joint_state([0.1, 0.2, 0.3], [0.0, 0.0, 0.0])),
                 ("no velocity", _joint_state([0.1, 0.2], [])),
                 ("names", _joint_state([0.1, 0.2], [0.0, 0.0], ["yaw", "pitch"])),
                 ("one name", _joint_state([0.1, 0.2], [0.0, 0.0], ["pitch"])),
                 ("oversized", _joint_state([0.5] * 200_000, [0.0] * 200_000))]
    elif msgtype == "std_msgs/msg/Float64MultiArray":
        typed = [("nan", _float_array([nan, 1.0])), ("inf", _float_array([inf, -inf])),
                 ("short", _float_array([1.0])), ("long", _float_array([1.0, 2.0, 3.0])),
                 ("label", _float_array([1.0, 2.0], "stamp_ns=abc")),
                 ("negative label", _float_array([1.0, 2.0], "stamp_ns=-5")),
                 ("huge label", _float_array([1.0, 2.0], f"stamp_ns={10**30}")),
                 ("oversized", _float_array([1.0] * 400_000))]
    payloads = [(what, _cdr(msg)) for what, msg in typed]
    good = _cdr(rt.get_message(msgtype)())
    payloads += [("empty", b""), ("header only", b"\x00\x01\x00\x00"),
                 ("truncated", good[:max(1, len(good) // 2)]),
                 ("garbage", bytes(rng.getrandbits(8) for _ in range(64))),
                 ("garbage after a header",
                  b"\x00\x01\x00\x00" + bytes(rng.getrandbits(8) for _ in range(64))),
                 ("huge sequence length", b"\x00\x01\x00\x00" + struct.pack("<I", 0xFFFFFFF0) * 8),
                 ("big endian header", b"\x00\x00\x00\x00" + good[4:]),
                 ("oversized garbage", b"\x00\x01\x00\x00" + os.urandom(2_000_000))]
    if typed:
        payloads.append(("truncated typed", payloads[0][1][:-3]))
    return payloads


# -- the graph ---------------------------------------------------------------------------
def campaign_scenario(directory: Path, duration: float) -> Path:
    """LQR, a setpoint step every 5 s from 1 s on (pitch 0.2 rad, yaw 0.3 rad, back)."""
    cycle = [("pitch", 0.2), ("yaw", 0.3), ("pitch", 0.0), ("yaw", 0.0)]
    events = [{"at": 1.0 + 5.0 * i, "kind": "setpoint", "axis": cycle[i % 4][0],
               "value": cycle[i % 4][1]} for i in range(int((duration - 1.0) // 5.0) + 1)
              if 1.0 + 5.0 * i < duration]
    doc = {"name": f"campaign_{duration:g}s", "duration": duration, "Ts": TS, "events": events,
           "controllers": [{"name": "lqr", "type": "lqr"}],
           "windows": {"full": [0.0, duration]}}
    path = directory / f"{doc['name']}.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


class Graph:
    """A router and the four nodes of one run, in ``directory``."""

    NODES = ("recorder", "controller", "scenario", "simulator")

    def __init__(self, directory: Path, mode: str, duration: float, domain_id: int) -> None:
        from experiments.graph_parameters import loop_parameters, parameter_file_text
        from node_runtime.embedded.session import write_session_config_file

        self.dir = directory
        self.mode = mode
        self.domain_id = domain_id
        directory.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        config = write_session_config_file(directory / "session.json5",
                                           [f"tcp/127.0.0.1:{self.port}"],
                                           listen=["tcp/127.0.0.1:0"])
        self.env = dict(os.environ)
        self.env.update({"ZENOH_SESSION_CONFIG_URI": str(config), "NODE_RUNTIME": "embedded",
                         "ROS_DOMAIN_ID": str(domain_id), "ZENOH_ROUTER_CHECK_ATTEMPTS": "-1",
                         "PYTHONUNBUFFERED": "1"})
        for key in ("ZENOH_ROUTER_CONFIG_URI", "ZENOH_CONFIG_OVERRIDE"):
            self.env.pop(key, None)
        self.env.setdefault("RUST_LOG", "warn")  # Zenoh's transport events in the logs
        os.environ.update({k: self.env[k] for k in ("ZENOH_SESSION_CONFIG_URI", "ROS_DOMAIN_ID",
                                                     "ZENOH_ROUTER_CHECK_ATTEMPTS")})
        os.environ.pop("ZENOH_CONFIG_OVERRIDE", None)
        self.scenario = campaign_scenario(directory, duration)
        nodes = loop_parameters(str(self.scenario), "", mode)
        self.params = directory / "loop.yaml"
        self.params.write_text(parameter_file_text(nodes), encoding="utf-8")
        (self.controller_name,) = (n for n in nodes if n in ("lqr", "epsac"))
        self.procs: dict[str, Child] = {}
        self.router: Child | None = None
        self.finished: list[Child] = []  # every process that ended, for the deaths check
        self.bags: list[Path] = []
        self.killed_bags: list[Path] = []
        self._count = 0

    def _start(self, name: str, args: list[str]) -> Child:
        self._count += 1
        return Child(name, args, self.env, self.dir / f"{self._count:02d}-{name}.log")

    def start_router(self) -> None:
        for _ in range(3):
            router = self._start("router", ["-m", "node_runtime.router", "--listen",
                                            f"tcp/127.0.0.1:{self.port}"])
            try:
                router.wait_line("zenoh_router: ready", 20)
            except RuntimeError:
                router.kill()  # e.g. the port still held by the killed one: again
                self.finished.append(router)
                time.sleep(0.5)
                continue
            self.router = router
            return
        raise RuntimeError("the router did not start three times")

    def start(self, name: str, wait: bool = True) -> Child:
        file = ["--ros-args", "--params-file", str(self.params)]
        if name == "controller":
            args = ["lqr_controller", "lqr_node", *file]
        elif name == "simulator":
            args = ["heli_sim", "heli_sim_node", *file]
        elif name == "scenario":
            args = ["experiments", "scenario_node", *file, "-p", "wait_timeout:=60.0"]
        else:
            bag = self.dir / f"bag-{len(self.bags):02d}"
            self.bags.append(bag)
            args = ["experiments", "recorder_node", *file, "-p", f"output:={bag}",
                    "-p", f"scenario:={self.scenario}"]
        proc = self._start(name, ["-m", "node_runtime.cli", "run", *args])
        self.procs[name] = proc
        pattern = READY[name]
        if wait and pattern is not None:
            proc.wait_line(pattern, 60)
        return proc

    def start_nodes(self, probe: Probe) -> None:
        """The recorder first, until its ``joint_states`` subscription is in the graph
        (so that it records from sample 0), then the other nodes at once; each waited
        for until it says it is ready."""
        self.start("recorder")
        deadline = time.monotonic() + 30
        while "/joint_states" not in probe.subscribed_topics():
            if time.monotonic() > deadline:
                raise RuntimeError("the recorder's subscriptions did not appear in 30 s")
            time.sleep(0.05)
        rest = [n for n in self.NODES if n != "recorder"]
        for name in rest:
            self.start(name, wait=False)
        for name in rest:
            pattern = READY[name]
            if pattern is not None:
                self.procs[name].wait_line(pattern, 60)

    def retire(self, name: str) -> Child:
        proc = self.procs.pop(name)
        self.finished.append(proc)
        return proc

    def zenoh_events(self, since: float) -> list[str]:
        """Zenoh's own warnings and errors (``RUST_LOG``) that every process of the run
        logged at or after wall-clock time ``since`` (``time.time()``), as
        ``"log name: level target: message"``, oldest first."""
        events = []
        for log in sorted(self.dir.glob("*.log")):
            for line in log.read_text(errors="replace").splitlines():
                m = _ZENOH_LINE.match(_ANSI.sub("", line))
                if m is None:
                    continue
                stamp = m["stamp"].rstrip("Z")[:26]
                try:
                    when = datetime.fromisoformat(stamp).replace(tzinfo=UTC)
                except ValueError:
                    continue
                if when.timestamp() >= since:
                    events.append((when, f"{log.stem}: {m['level']} {m['target']}: "
                                         f"{m['message'][:200]}"))
        return [text for _when, text in sorted(events)]

    def stacks(self, wait: float = 1.0) -> dict[str, str]:
        """Every running node's Python thread stacks (:func:`node_stacks.node_stacks`)."""
        return node_stacks({name: (proc.popen, proc.log) for name, proc in self.procs.items()},
                           wait)

    def deaths(self) -> list[dict[str, Any]]:
        """Processes that ended without being told to (each reported once)."""
        found = []
        for name, proc in list(self.procs.items()):
            if proc.popen.poll() is not None and not proc.expected_end:
                found.append({"process": name, "status": proc.popen.returncode,
                              "log_tail": proc.text()[-1500:]})
                proc.expected_end = True
        router = self.router
        if router is not None and router.popen.poll() is not None and not router.expected_end:
            found.append({"process": "router", "status": router.popen.returncode,
                          "log_tail": router.text()[-1500:]})
            router.expected_end = True
        return found

    def stop_all(self) -> None:
        """Every node but the recorder (SIGINT, all at once), then the recorder (it
        finishes its bag), then the router."""
        loop = [self.procs[n] for n in ("scenario", "simulator", "controller") if n in self.procs]
        for proc in loop:
            proc.interrupt()
        for proc in loop:
            proc.stop()
        if "recorder" in self.procs:
            self.procs["recorder"].stop(20)
        if self.router is not None:
            self.router.stop()

    def kill_everything(self) -> None:
        for proc in [*self.procs.values(), *([self.router] if self.router else [])]:
            if proc.popen.poll() is None:
                proc.expected_end = True
                proc.signal(signal.SIGCONT)
                proc.signal(signal.SIGKILL)
                try:
                    proc.popen.wait(5)
                except subprocess.TimeoutExpired:
                    pass


# -- health --------------------------------------------------------------------------------
def is_normal(probe: Probe, mode: str, since: float) -> tuple[bool, str]:
    """Whether the loop has been normal over the last :data:`WINDOW_S` s, a window that
    starts at ``since`` or later (see the module docstring), and what is not."""
    now = time.monotonic()
    start = now - WINDOW_S
    if start < since:
        return False, "the window has not passed yet"
    states, setpoints = probe.count_since(start)
    rate = 0.8 * WINDOW_S / TS if mode == "realtime" else 50 * WINDOW_S
    _sim, ctl = probe.latest()
    sims = probe.sim_statuses_since(start)
    why = []
    if states < rate:
        why.append(f"{states} joint_states in {WINDOW_S:g} s")
    if setpoints < rate:
        why.append(f"{setpoints} setpoints in {WINDOW_S:g} s")
    if len(sims) < 2 or now - sims[-1].wall > 0.5:
        why.append("no recent simulator diagnostics")
    else:
        def grew(key: str) -> int:
            return int(sims[-1].values.get(key, "0")) - int(sims[0].values.get(key, "0"))

        if any(x.values.get("watchdog_active") != "false" or
               x.values.get("applied_source") == "safe" for x in sims):
            why.append("simulator applying the safe voltages")
        elif grew("commands") < 0.5 * grew("steps") or grew("steps") <= 0:
            why.append(f"{grew('commands')} commands for {grew('steps')} steps")
    if ctl is None or ctl.wall < start or now - ctl.wall > 0.5:
        why.append("no recent controller diagnostics")
    elif ctl.level != 0:
        why.append(f"controller diagnostics level {ctl.level}")
    return not why, "; ".join(why)


def wait_normal(probe: Probe, mode: str, since: float, limit: float) -> tuple[float | None, str]:
    """Seconds from ``since`` to the start of the first normal window (None if there is
    none within ``limit`` s), and what was not normal when the wait ended."""
    why = ""
    while time.monotonic() - WINDOW_S - since < limit:
        ok, why = is_normal(probe, mode, since)
        if ok:
            return max(0.0, time.monotonic() - WINDOW_S - since), ""
        time.sleep(0.05)
    return None, why


# -- faults --------------------------------------------------------------------------------
@dataclass
class Fault:
    kind: str
    mode: str
    index: int
    started: float = 0.0  # wall (monotonic) when injected
    ended: float = 0.0  # when its cause was removed
    recovery_s: float | None = None
    survived: bool = False
    note: str = ""
    lost: int = 0
    lost_before_kill: int = 0
    lost_down: int = 0
    lost_at_kill: int = 0
    details: dict[str, Any] = field(default_factory=dict)


class Campaign:
    def __init__(self, graph: Graph, probe: Probe, rng: random.Random) -> None:
        self.graph = graph
        self.probe = probe
        self.rng = rng
        self.deaths: list[dict[str, Any]] = []

    def check_deaths(self) -> list[dict[str, Any]]:
        found = self.graph.deaths()
        for d in found:
            d["mode"] = self.graph.mode
            self.deaths.append(d)
            print(f"  UNEXPECTED DEATH: {d['process']} (status {d['status']})", flush=True)
        return found

    def inject(self, fault: Fault) -> None:
        getattr(self, fault.kind)(fault)

    # node kills
    def _kill_restart(self, fault: Fault, name: str) -> None:
        fault.started = time.monotonic()
        self.graph.procs[name].kill()
        self.graph.retire(name)
        if name == "recorder":
            self.graph.killed_bags.append(self.graph.bags[-1])
        self.graph.start(name, wait=False)
        fault.ended = time.monotonic()
        if name == "recorder":
            fault.details["new_bag"] = self.graph.bags[-1].name
        pattern = READY[name]
        if pattern is not None:
            self.graph.procs[name].wait_line(pattern, 60)

    def kill_controller(self, fault: Fault) -> None:
        self._kill_restart(fault, "controller")

    def kill_scenario(self, fault: Fault) -> None:
        self._kill_restart(fault, "scenario")

    def kill_recorder(self, fault: Fault) -> None:
        self._kill_restart(fault, "recorder")

    def kill_simulator(self, fault: Fault) -> None:
        g = self.graph
        fault.started = time.monotonic()
        g.procs["simulator"].kill()
        g.retire("simulator")
        for name in ("scenario", "controller"):
            g.procs[name].interrupt()
        for name in ("scenario", "controller"):
            g.procs[name].stop()
            g.retire(name)
        self.probe.new_epoch()
        for name in ("controller", "scenario", "simulator"):
            g.start(name, wait=False)
        fault.ended = time.monotonic()
        for name in ("controller", "simulator"):
            g.procs[name].wait_line(READY[name], 60)

    def stop_controller(self, fault: Fault) -> None:
        proc = self.graph.procs["controller"]
        fault.started = time.monotonic()
        os.kill(proc.pid, signal.SIGSTOP)
        safe = False
        deadline = fault.started + 3 * WATCHDOG_S
        while time.monotonic() < deadline:
            sim, _ = self.probe.latest()
            safe = safe or (sim is not None and sim.values.get("watchdog_active") == "true")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGCONT)
        fault.ended = time.monotonic()
        fault.details["watchdog_seen"] = safe

    def restart_router(self, fault: Fault) -> None:
        g = self.graph
        assert g.router is not None
        fault.started = time.monotonic()
        g.router.kill()
        g.finished.append(g.router)
        g.router = None
        time.sleep(1.0)
        g.start_router()
        fault.ended = time.monotonic()

    def malformed(self, fault: Fault) -> None:
        topics = self.probe.subscribed_topics()
        fault.started = time.monotonic()
        sent: dict[str, int] = {}
        for topic, type_name in sorted(topics.items()):
            msgtype = _msgtype_of(type_name)
            if msgtype is None:
                continue
            pub = self.probe.publisher(topic, msgtype)
            for _ in range(2):
                for _what, payload in bad_payloads(msgtype, self.rng):
                    pub.publish(payload)
                    sent[topic] = sent.get(topic, 0) + 1
                time.sleep(0.02)
        fault.ended = time.monotonic()
        fault.details["messages"] = sent

    def parameter_flood(self, fault: Fault, requests: int = 150) -> None:
        rt = self.probe.rt
        Parameter = rt.get_message("rcl_interfaces/msg/Parameter")
        ParameterValue = rt.get_message("rcl_interfaces/msg/ParameterValue")

        def param(name: str, kind: int, value: Any) -> Any:
            v = ParameterValue(type=kind)
            setattr(v, {2: "integer_value", 3: "double_value", 4: "string_value",
                        1: "bool_value"}[kind], value)
            return Parameter(name=name, value=v)

        # (parameter, valid values sent: within its range, which excludes -1.0)
        targets = {"/heli_sim": ("diagnostics_period", (0.05, 0.2)),
                   "/" + self.graph.controller_name: ("log_throttle", (0.0, 3600.0))}
        plan: list[tuple[str, Any, bool]] = []  # (node, parameter, should succeed)
        last_valid: dict[str, float] = {}
        for i in range(requests):
            for fqn, (name, (lo, hi)) in targets.items():
                choice = i % 6 if i < requests - 1 else 0
                if choice in (0, 3):
                    value = round(self.rng.uniform(lo, hi), 3)
                    plan.append((fqn, param(name, 3, value), True))
                    last_valid[fqn] = value
                elif choice == 1:
                    plan.append((fqn, param(name, 4, "fast"), False))  # wrong type
                elif choice == 2:
                    plan.append((fqn, param(name, 3, -1.0), False))  # out of range
                elif choice == 4:
                    plan.append((fqn, param(f"no_such_{i}", 3, 1.0), False))  # unknown
                else:
                    plan.append((fqn, param("mode", 4, "realtime"), False))  # read-only
        fault.started = time.monotonic()
        clients = {fqn: self.probe.client(fqn) for fqn in targets}
        for fqn, client in clients.items():
            if not client.wait_for_service(timeout_sec=10):
                fault.note = f"{fqn}/set_parameters not available"
        futures = []
        for fqn, p, ok in plan:
            request = clients[fqn].srv_type.Request()
            request.parameters = [p]
            futures.append((clients[fqn].call_async(request), ok, fqn, p.name))
            # one node's requests are served in order; ours wait for the previous
            # reply of their node so the last valid value is the one that sticks
        deadline = time.monotonic() + 30
        while not all(f.done() for f, *_ in futures) and time.monotonic() < deadline:
            time.sleep(0.02)
        wrong = []
        for f, ok, fqn, name in futures:
            if not f.done() or f.exception() is not None:
                wrong.append(f"{fqn} {name}: no reply")
                continue
            result = f.result().results[0]
            if bool(result.successful) != ok:
                wrong.append(f"{fqn} {name}: {'refused' if ok else 'accepted'} "
                             f"({result.reason})")
        fault.ended = time.monotonic()
        # order of service: a node's requests are queued on its executor in arrival
        # order; the value that sticks must be the last valid one sent
        for fqn, (name, _range) in targets.items():
            try:
                (value,) = self.probe.get_parameters(fqn, [name])
            except (RuntimeError, TimeoutError) as err:
                wrong.append(f"{fqn} get_parameters: {err}")
                continue
            if value != last_valid[fqn]:
                wrong.append(f"{fqn} {name} is {value}, the last valid value sent was "
                             f"{last_valid[fqn]}")
        fault.details.update({"requests": len(plan),
                              "valid": sum(1 for *_x, ok in plan if ok),
                              "wrong_replies": wrong[:10], "wrong_count": len(wrong)})


def _msgtype_of(dds_type: str) -> str | None:
    """``pkg/msg/Name`` of a DDS type name ``pkg::msg::dds_::Name_``."""
    m = re.fullmatch(r"(\w+)::msg::dds_::(\w+)_", dds_type)
    return f"{m.group(1)}/msg/{m.group(2)}" if m else None


def fault_plan(rng: random.Random, count: int) -> list[str]:
    """The kinds in injection order: the node kills in turn, the other kinds shuffled
    among them."""
    others = [k for k in OTHER_KINDS for _ in range(count)]
    rng.shuffle(others)
    kills = [k for _ in range(count) for k in KILL_ORDER]
    plan: list[str] = []
    while kills or others:
        if kills and (not others or rng.random() < len(kills) / (len(kills) + len(others))):
            plan.append(kills.pop(0))
        else:
            plan.append(others.pop(0))
    return plan


# -- the bags ------------------------------------------------------------------------------
def bag_stamps(bags: list[Path], killed: list[Path]
               ) -> tuple[dict[int, set[int]], dict[str, tuple[int, int]], list[str]]:
    """``{epoch: on-grid joint_states stamps}`` over the run's bags in recording order
    (a stamp falling back by more than 1 s within a bag is a new simulator's run: the
    next epoch), ``{bag name: (epoch, stamp) of its first}``, and a note per bag
    (reindexed, unreadable)."""
    from mcap.reader import make_reader

    from experiments.bag_reindex import reindex_bag
    from node_runtime.embedded import serialization
    from node_runtime.msg import JointState

    epochs: dict[int, set[int]] = {}
    firsts: dict[str, tuple[int, int]] = {}
    epoch, last = 0, -1
    notes = []
    for bag in bags:
        if bag in killed:
            try:
                report = reindex_bag(bag)
                notes.append(f"{bag.name} (its recorder killed): reindexed, "
                             f"{report.messages} messages, kept {report.kept_bytes} of "
                             f"{report.file_bytes} bytes")
            except Exception as err:
                notes.append(f"{bag.name}: reindex failed: {err}")
                continue
        files = sorted(bag.glob("*.mcap"))
        if not files:
            notes.append(f"{bag.name}: no MCAP file")
            continue
        with files[0].open("rb") as stream:
            reader = make_reader(stream)
            for _schema, channel, message in reader.iter_messages(
                    topics=["/joint_states"], log_time_order=False):
                del channel
                try:
                    msg = serialization.deserialize(JointState, message.data)
                except Exception:
                    continue
                if tuple(msg.name) != JOINT_NAMES or len(msg.position) != 2:
                    continue
                ns = stamp_ns(msg.header.stamp)
                if ns % TS_NS or not all(math.isfinite(v) for v in msg.position):
                    continue
                if ns < last - 1_000_000_000:
                    epoch += 1
                last = ns
                epochs.setdefault(epoch, set()).add(ns)
                firsts.setdefault(bag.name, (epoch, ns))
    return epochs, firsts, notes


def gap_runs(log: list[tuple[float, int, int]], epochs: dict[int, set[int]]
             ) -> list[tuple[int, int, int]]:
    """``(epoch, first stamp ns, samples)`` of every run of consecutive on-grid stamps
    that no bag holds, between the first and the last stamp the probe saw of each epoch."""
    spans: dict[int, list[int]] = {}
    for _w, e, ns in log:
        span = spans.setdefault(e, [ns, ns])
        span[0], span[1] = min(span[0], ns), max(span[1], ns)
    runs: list[tuple[int, int, int]] = []
    for e, (a, b) in sorted(spans.items()):
        recorded = epochs.get(e, set())
        start, length = -1, 0
        for ns in range(a, b + 1, TS_NS):
            if ns in recorded:
                if length:
                    runs.append((e, start, length))
                start, length = -1, 0
            else:
                start, length = (ns, length + 1) if not length else (start, length + 1)
        if length:
            runs.append((e, start, length))
    return runs


def count_losses(faults: list[Fault], log: list[tuple[float, int, int]],
                 epochs: dict[int, set[int]], firsts: dict[str, tuple[int, int]],
                 limit: float = RECOVERY_LIMIT_S) -> int:
    """Samples lost around each fault (module docstring): each run of missing stamps
    counts for the fault whose window holds its first stamp (a fault never recovered
    from has a window to ``limit`` s after its end). Returns the samples lost
    outside every fault's window (start-up, the end)."""
    import bisect

    walls = [w for w, _e, _ns in log]
    seen_at = {(e, ns): w for w, e, ns in reversed(log)}
    windows: list[tuple[float, float]] = []
    previous_end = -math.inf
    for n, fault in enumerate(faults):
        end = fault.ended + (fault.recovery_s if fault.recovery_s is not None
                             else limit) + WINDOW_S + 1.0
        if n + 1 < len(faults):  # the next fault counts its own (a killed recorder's
            end = min(end, faults[n + 1].started - 1.5)  # unflushed last second too)
        begin = max(fault.started - 3.0, previous_end)
        new_bag = fault.details.get("new_bag")
        if new_bag in firsts and firsts[new_bag] in seen_at:  # until the new bag's first
            end = max(end, seen_at[firsts[new_bag]] + 0.5)
        previous_end = end
        windows.append((begin, end))
    outside = 0
    last_seen: dict[int, int] = {}
    for _w, e, ns in log:
        last_seen[e] = max(last_seen.get(e, -1), ns)
    for e, first, length in gap_runs(log, epochs):
        wall = seen_at.get((e, first))
        if wall is None:  # not seen by the probe either: the last one seen before it
            earlier = [w for w, e2, ns in log if e2 == e and ns < first]
            wall = earlier[-1] if earlier else -math.inf
        last = first + (length - 1) * TS_NS
        last_wall = seen_at.get((e, last), wall)
        # a run overlapping a killed recorder's window is that kill's (a recorder
        # lagging behind loses more than its last flush interval); else the window
        # holding the run's first stamp
        owner = next((n for n, (a, b) in enumerate(windows)
                      if faults[n].kind == "kill_recorder" and a <= last_wall and wall <= b),
                     None)
        if owner is None:
            owner = next((n for n, (a, b) in enumerate(windows) if a <= wall <= b), None)
        if owner is None:
            outside += length
            continue
        if faults[owner].kind == "kill_simulator" and last == last_seen.get(e):
            # the killed simulator's last samples: published as it died, some reached
            # the probe and not the recorder; counted apart
            faults[owner].lost_at_kill += length
            continue
        fault = faults[owner]
        fault.lost += length
        if fault.kind == "kill_recorder":
            k = bisect.bisect_left(walls, fault.started)
            kill_stamp = log[min(k, len(log) - 1)][1:]
            before = sum(1 for j in range(length) if (e, first + j * TS_NS) < kill_stamp)
            fault.lost_before_kill += before
            fault.lost_down += length - before
            if before:  # wall time from the first sample lost to the kill
                fault.details["lost_before_kill_s"] = max(
                    fault.details.get("lost_before_kill_s", 0.0),
                    round(fault.started - wall, 3))
    return outside


# -- running a mode --------------------------------------------------------------------------
def run_mode(mode: str, args: argparse.Namespace, out: Path, rng: random.Random,
             domain_id: int) -> dict[str, Any]:
    count = 1 if args.short else args.count
    plan = fault_plan(rng, count)
    duration = 3600.0 if mode == "lockstep" else 1800.0
    graph = Graph(out / mode, mode, duration, domain_id)
    probe: Probe | None = None
    faults: list[Fault] = []
    campaign: Campaign | None = None
    try:
        graph.start_router()
        probe = Probe(graph.controller_name, graph.domain_id)
        graph.start_nodes(probe)
        campaign = Campaign(graph, probe, rng)
        first, why = wait_normal(probe, mode, time.monotonic(), 30)
        if first is None:
            raise RuntimeError(f"{mode}: the loop never became normal: {why}")
        print(f"\n{mode}: graph up (load average {load_average()}); {len(plan)} faults: "
              f"{', '.join(plan)}", flush=True)
        pause = (0.2, 0.6) if args.short else (0.5, 3.0)
        for index, kind in enumerate(plan):
            time.sleep(rng.uniform(*pause))
            fault = Fault(kind, mode, index)
            faults.append(fault)
            injected_at = time.time()
            try:
                campaign.inject(fault)
            except RuntimeError as err:
                fault.note = str(err).splitlines()[0]
                fault.ended = fault.ended or time.monotonic()
            campaign.check_deaths()
            at_end = probe.reception()
            fault.details["probe_unlinked"] = at_end["unlinked_nodes"]
            fault.recovery_s, why = wait_normal(probe, mode, fault.ended, args.recovery_limit)
            if fault.recovery_s is None:
                why += "; " + _reception_note(at_end, probe.reception())
                events = graph.zenoh_events(injected_at)
                fault.details["zenoh_events"] = events[:50]
                why += f"; Zenoh logged {len(events)} warnings/errors" + (
                    f", first: {events[0]}" if events else "")
                why += "; " + _stall_note(graph, probe, mode, fault.details)
            wrong = fault.details.get("wrong_count", 0)
            fault.survived = fault.recovery_s is not None and not wrong and not fault.note
            if fault.recovery_s is None:
                fault.note = (fault.note + "; " if fault.note else "") + f"not normal: {why}"
            if kind == "stop_controller" and not fault.details.get("watchdog_seen"):
                fault.note += " (the watchdog was not seen expiring)"
            shown = "-" if fault.recovery_s is None else f"{fault.recovery_s:.2f} s"
            print(f"  {index + 1:>2} {kind:<17} {'survived' if fault.survived else 'FAILED':<9}"
                  f" recovery {shown:<8} {fault.note}", flush=True)
            # a dead process must not stop the campaign: start it again
            for name in Graph.NODES:
                proc = graph.procs.get(name)
                if proc is not None and proc.popen.poll() is not None:
                    graph.retire(name)
                    graph.start(name, wait=False)
    finally:
        if campaign is not None:
            campaign.check_deaths()
        graph.stop_all()
        graph.kill_everything()
        log = probe.state_log() if probe is not None else []
        if probe is not None:
            probe.close()
    epochs, firsts, notes = bag_stamps(graph.bags, graph.killed_bags)
    outside = count_losses(faults, log, epochs, firsts, args.recovery_limit)
    (graph.dir / "probe_joint_states.json").write_text(json.dumps(log), encoding="utf-8")
    return {"mode": mode, "faults": [_fault_json(f) for f in faults],
            "lost_outside_faults": outside,
            "deaths": campaign.deaths if campaign else [], "bags": [str(b) for b in graph.bags],
            "bag_notes": notes}


def _spinning_frame(dump: str) -> str:
    """The innermost frame of the thread that spins the executor, from a faulthandler
    dump (each thread's header line, then its frames, innermost first)."""
    threads: list[list[str]] = []
    for line in dump.splitlines():
        if line.startswith("  File "):
            if threads:
                threads[-1].append(line.strip())
        else:
            threads.append([])
    for frames in threads:
        if any("executor.py" in f for f in frames):
            return frames[0]
    return "-"


def _stall_note(graph: Graph, probe: Probe, mode: str, details: dict[str, Any]) -> str:
    """For a fault not recovered from: where every node's threads are (their stacks go in
    the logs), then whether a parameter read of the simulator (a service request, which
    wakes its executor) brings the loop back within 10 s: tells a node waiting for
    something to wake it from one held inside a call."""
    dumps = graph.stacks()
    details["stacks"] = dumps
    where = "; ".join(f"{name} spinning at {_spinning_frame(d)}" for name, d in dumps.items())
    poked = time.monotonic()
    try:
        probe.get_parameters("/heli_sim", ["mode"], timeout=5.0)
        answered = f"answered in {time.monotonic() - poked:.2f} s"
    except (RuntimeError, TimeoutError) as err:
        answered = f"not answered ({err})"
    back, _why = wait_normal(probe, mode, poked, 10.0)
    after = "the loop came back" if back is not None else "the loop stayed down"
    return (f"stacks (SIGUSR1, in the logs): {where or 'no node running'}; a parameter read"
            f" of the simulator {answered}, then {after}")


def _reception_note(before: dict[str, Any], after: dict[str, Any]) -> str:
    """What the probe's reception did over a failed wait (:meth:`Probe.reception`):
    samples Zenoh handed over and callbacks run, per subscription; the nodes it had no
    direct link to; where its spinning thread was."""
    counts = ", ".join(
        f"{name} received +{sub['received'] - before['subscriptions'][name]['received']}"
        f" delivered +{sub['delivered'] - before['subscriptions'][name]['delivered']}"
        f" queued {sub['queued']}" for name, sub in after["subscriptions"].items())
    spin = after["spin_thread"].splitlines()
    return (f"probe over the wait: {counts}; routers {after['routers']}; not linked to "
            f"{', '.join(after['unlinked_nodes']) or 'none'}; spinning thread at "
            f"{spin[-2].strip() if len(spin) > 1 else '-'}")


def _fault_json(f: Fault) -> dict[str, Any]:
    d = asdict(f)
    d["duration_s"] = round(f.ended - f.started, 3)
    return d


def soak(args: argparse.Namespace, out: Path, domain_id: int) -> dict[str, Any]:
    """The real-time graph for ``args.soak`` s: late samples, latency, memory; per
    minute the samples stepped, the late ones and each process's share of a core."""
    graph = Graph(out / "soak", "realtime", args.soak + 120.0, domain_id)
    probe: Probe | None = None
    deaths: list[dict[str, Any]] = []
    rss_start: dict[str, int | None] = {}
    rss_end: dict[str, int | None] = {}
    statuses: list[Status] = []
    #: per minute: samples stepped, late, each process's share of a core, load
    minutes: list[dict[str, Any]] = []
    try:
        graph.start_router()
        probe = Probe(graph.controller_name, graph.domain_id)
        graph.start_nodes(probe)
        started = time.monotonic()
        warm = min(10.0, args.soak / 4)
        print(f"\nsoak: {args.soak:g} s of real time (load average {load_average()}); memory after "
              f"{warm:g} s and at the end", flush=True)
        time.sleep(warm)
        everyone = {**graph.procs, "router": graph.router}
        rss_start = {n: p.rss_kb() for n, p in everyone.items() if p is not None}

        def mark() -> tuple[float, int, int, dict[str, float | None]]:
            sim, _ = probe.latest() if probe is not None else (None, None)
            values = sim.values if sim is not None else {}
            return (time.monotonic(), int(values.get("steps", 0)), int(values.get("late", 0)),
                    {n: p.cpu_s() for n, p in everyone.items() if p is not None})

        previous = mark()
        next_print = time.monotonic() + 60
        while time.monotonic() - started < args.soak:
            time.sleep(0.5)
            deaths += graph.deaths()
            if time.monotonic() > next_print:
                next_print += 60
                now = mark()
                wall = now[0] - previous[0]
                steps, late = now[1] - previous[1], now[2] - previous[2]
                cpu: dict[str, float | None] = {}
                for name, used in now[3].items():
                    before = previous[3].get(name)
                    cpu[name] = None if used is None or before is None \
                        else (used - before) / wall
                minutes.append({"at_s": round(now[0] - started, 1), "steps": steps,
                                "late": late, "cpu_share": cpu, "load": load_average()})
                previous = now
                print(f"  {now[0] - started:5.0f} s: {steps} samples, {late} late "
                      f"({100 * late / max(1, steps):.1f} %); CPU "
                      + ", ".join(f"{n} {'-' if v is None else f'{100 * v:.0f} %'}"
                                  for n, v in cpu.items())
                      + f" (load average {load_average()})", flush=True)
        rss_end = {n: p.rss_kb() for n, p in everyone.items() if p is not None}
        deaths += graph.deaths()
        time.sleep(0.3)
        statuses = [s for s in probe.sim_statuses if s.values.get("mode") == "realtime"]
    finally:
        graph.stop_all()
        graph.kill_everything()
        log = probe.state_log() if probe is not None else []
        if probe is not None:
            probe.close()
    epochs, _firsts, notes = bag_stamps(graph.bags, [])
    recorded = epochs.get(0, set())
    seen = sorted({ns for _w, _e, ns in log})
    lost = sum(1 for ns in range(seen[0], seen[-1] + 1, TS_NS) if ns not in recorded) \
        if seen else 0
    result: dict[str, Any] = {"duration_s": args.soak, "deaths": deaths, "lost": lost,
                              "rss_start_kb": rss_start, "rss_end_kb": rss_end,
                              "bag_notes": notes, "minutes": minutes}
    if statuses:
        last = statuses[-1].values  # the whole run's figures (the simulator's last report)
        steps, late = int(last["steps"]), int(last["late"])
        result.update({"steps": steps, "late": late, "late_share": late / max(1, steps),
                       "latency_p50_ms": float(last["latency_run_p50_s"]) * 1e3,
                       "latency_p99_ms": float(last["latency_run_p99_s"]) * 1e3,
                       "latency_max_ms": float(last["latency_max_s"]) * 1e3,
                       "watchdog_activations": int(last["watchdog_activations"])})
    return result


def _rss_grew(start: int | None, end: int | None) -> bool:
    if start is None or end is None:
        return True
    return end - start > RSS_GROWTH_LIMIT_KB and end - start > RSS_GROWTH_LIMIT * start


# -- the report ------------------------------------------------------------------------------
def report(results: dict[str, Any]) -> bool:
    """Print the tables; whether every target is met."""
    ok = True
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for run in results.get("modes", []):
        for f in run["faults"]:
            rows.setdefault((run["mode"], f["kind"]), []).append(f)
    if rows:
        print(f"\n{'mode':<9}{'fault':<17}{'count':>6}{'survived':>9}{'max recovery':>13}"
              f"{'lost':>6}  notes")
    for (mode, kind), fs in rows.items():
        survived = sum(f["survived"] for f in fs)
        recoveries = [f["recovery_s"] for f in fs if f["recovery_s"] is not None]
        worst = f"{max(recoveries):.2f} s" if recoveries else "-"
        if kind == "kill_recorder":
            lost = max(f["lost_before_kill"] for f in fs)
            span = max(f["details"].get("lost_before_kill_s", 0.0) for f in fs)
            note = (f"before the kill max {lost} ({span:.2f} s of wall time); while no "
                    f"recorder ran {', '.join(str(f['lost_down']) for f in fs)}")
            lost_ok = span <= RECORDER_PROMISE_S
        else:
            lost = max(f["lost"] for f in fs)
            note = "; ".join(sorted({f["note"] for f in fs if f["note"]}))
            if kind == "kill_simulator":
                note = (note + "; " if note else "") + (
                    "the killed simulator's last samples, seen by the probe only: "
                    + ", ".join(str(f["lost_at_kill"]) for f in fs))
            lost_ok = lost == 0
        beyond = sum(1 for r in recoveries if r > RECOVERY_LIMIT_S)
        if beyond:
            note = (note + "; " if note else "") + \
                f"{beyond} recovered beyond the {RECOVERY_LIMIT_S:g} s target"
        ok = ok and survived == len(fs) and lost_ok and not beyond
        print(f"{mode:<9}{kind:<17}{len(fs):>6}{survived:>9}{worst:>13}{lost:>6}  {note}")
    for run in results.get("modes", []):
        for d in run["deaths"]:
            ok = False
            print(f"{run['mode']}: unexpected death of {d['process']} (status {d['status']}):\n"
                  f"{d['log_tail']}")
        for note in run["bag_notes"]:
            print(f"{run['mode']}: {note}")
        print(f"{run['mode']}: samples lost outside every fault's window (start-up, end): "
              f"{run['lost_outside_faults']}")
    total = sum(len(fs) for fs in rows.values())
    if rows:
        survived = sum(f["survived"] for fs in rows.values() for f in fs)
        deaths = sum(len(r["deaths"]) for r in results["modes"])
        print(f"faults injected {total}, survived {survived}, unexpected deaths {deaths}")
    s = results.get("soak")
    if s:
        print(f"\nsoak {s['duration_s']:g} s, real time: steps {s.get('steps')}, late "
              f"{s.get('late')} ({100 * s.get('late_share', 0):.2f} %), latency p50 "
              f"{s.get('latency_p50_ms', math.nan):.2f} ms, p99 "
              f"{s.get('latency_p99_ms', math.nan):.2f} ms, max "
              f"{s.get('latency_max_ms', math.nan):.2f} ms; samples lost {s['lost']}; "
              f"unexpected deaths {len(s['deaths'])}")
        print(f"{'process':<12}{'RSS start':>12}{'RSS end':>12}{'growth':>10}")
        for name, start in s["rss_start_kb"].items():
            end = s["rss_end_kb"].get(name)
            grew = _rss_grew(start, end)
            ok = ok and not grew
            growth = "-" if start is None or end is None else f"{end - start:+d}"
            print(f"{name:<12}{start or 0:>9} kB{end or 0:>9} kB{growth:>7} kB"
                  f"{'  GREW' if grew else ''}")
        ok = ok and s["lost"] == 0 and not s["deaths"] and "steps" in s
    print(f"\ntargets: {'met' if ok else 'NOT met'} (load average {load_average()})")
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    parser.add_argument("--mode", choices=("realtime", "lockstep", "both"), default="both")
    parser.add_argument("--short", action="store_true",
                        help="one fault of each kind per mode (seconds, for the tests)")
    parser.add_argument("--count", type=int, default=3,
                        help="faults of each kind per mode without --short (default 3)")
    parser.add_argument("--soak", type=float, default=None, metavar="SECONDS",
                        help="instead of faults: the real-time graph for SECONDS")
    parser.add_argument("--out", type=Path, default=None,
                        help="directory for the logs and bags (kept); default: a temporary "
                             "one, removed at the end")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--recovery-limit", type=float, default=RECOVERY_LIMIT_S,
                        metavar="SECONDS",
                        help=f"wait up to SECONDS for the loop to recover from each fault "
                             f"(default {RECOVERY_LIMIT_S:g}, the target; a recovery beyond "
                             f"the target is reported as not met)")
    args = parser.parse_args(argv)
    if not RECOVERY_LIMIT_S <= args.recovery_limit <= 600:
        parser.error(f"--recovery-limit must be between {RECOVERY_LIMIT_S:g} and 600 s")
    if args.count < 1:
        parser.error("--count must be at least 1")
    if args.soak is not None and not 5 <= args.soak <= 86_400:
        parser.error("--soak must be between 5 and 86400 s")
    os.environ["NODE_RUNTIME"] = "embedded"
    out = args.out if args.out is not None else Path(tempfile.mkdtemp(prefix="fault_campaign_"))
    if args.out is not None and args.out.exists() and any(args.out.iterdir()):
        parser.error(f"--out: {args.out} exists and is not empty")
    out.mkdir(parents=True, exist_ok=True)
    domain_id = 150 + os.getpid() % 80
    rng = random.Random(args.seed)
    results: dict[str, Any] = {"seed": args.seed, "short": args.short,
                               "recovery_limit_s": args.recovery_limit,
                               "recovery_target_s": RECOVERY_LIMIT_S,
                               "recorder_promise_s": RECORDER_PROMISE_S,
                               "load_start": load_average()}
    print(f"fault_campaign: seed {args.seed}; processes on loopback via a router (domain "
          f"{domain_id}); logs and bags in {out}", flush=True)

    def interrupted(signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    signal.signal(signal.SIGTERM, interrupted)
    try:
        if args.soak is not None:
            results["soak"] = soak(args, out, domain_id)
        else:
            modes = ["realtime", "lockstep"] if args.mode == "both" else [args.mode]
            results["modes"] = [run_mode(m, args, out, rng, domain_id + i)
                                for i, m in enumerate(modes)]
    except KeyboardInterrupt:
        print("fault_campaign: interrupted", file=sys.stderr)
        return 130
    results["load_end"] = load_average()
    ok = report(results)
    results["targets_met"] = ok
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1, default=str), encoding="utf-8")
    if args.out is None:
        shutil.rmtree(out, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
