"""``recorder_node``: records the graph's topics to a rosbag2 directory with MCAP storage,
streaming, with the ``run.yaml`` that the in-process bags have (``docs/experiments.md``,
"Recording the graph").

Every topic of the contract plus ``/parameter_events`` and ``/rosout`` by default, each
message's CDR bytes as received (raw subscriptions), logged at its sample stamp
(:mod:`experiments.log_time`) or, for a message without one, at the latest ``clock``. The
bag is written as messages come (:class:`experiments.bag_stream.StreamingBagWriter`): the
open chunk goes to the file every ``flush_interval`` s of wall time, so a SIGKILL loses
at most that much, and ``heli-experiments bag reindex BAG`` makes such a bag whole again;
SIGINT or SIGTERM finishes it cleanly (summary and ``metadata.yaml``).

``run.yaml`` comes from what the graph says (:mod:`experiments.graph_run`): every node's
parameters are read through its ``list_parameters``/``get_parameters`` services when it
appears and again after each ``parameter_events`` message about it; the simulator's give
the plant, the controller's its configuration, the scenario (a parameter here, or the
scenario node's) the rest. It is rewritten, atomically, whenever that changes.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import node_runtime as rt
from experiments.bag_common import BagError
from experiments.bag_stream import StreamingBagWriter
from experiments.graph_run import (
    NodeParameters,
    controller_type_of,
    graph_run_yaml,
    is_scenario_node,
    is_simulator,
    parameter_change,
)
from experiments.log_time import sample_stamp_ns
from experiments.recording import write_run_yaml
from experiments.scenario import Scenario
from heli_contract.controller import CONTROLLER_TYPES
from heli_contract.parameters import ParameterInfo
from heli_contract.topics import CLOCK, TOPICS, bag_name
from heli_nodes.parameters import parameter_specs
from heli_nodes.qos import qos_profile

__all__ = ["DEFAULT_TOPICS", "TABLE", "RecorderNode", "main"]

PARAMETER_EVENTS = "/parameter_events"
ROSOUT = "/rosout"
#: The types of the topics recorded besides the contract's.
_RCL_TOPICS = {PARAMETER_EVENTS: "rcl_interfaces/msg/ParameterEvent",
               ROSOUT: "rcl_interfaces/msg/Log"}
#: What is recorded by default: the contract's topics, parameter events and the log.
DEFAULT_TOPICS = [*TOPICS, PARAMETER_EVENTS, ROSOUT]
#: A parameter read that has not answered after this long (wall time, s) is given up.
READ_TIMEOUT = 5.0
#: Log times a bag holds: rosbag2's are int64 ns. A message stamped beyond (a stamp label
#: of thirty digits) is logged at the latest ``clock``, as one without a stamp.
_MAX_LOG_NS = 2**63 - 1

TABLE: tuple[ParameterInfo, ...] = (
    ParameterInfo("output", "", "bag directory to create (it must not exist); empty:"
                  " rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory, as ros2 bag"
                  " record names it", read_only=True),
    ParameterInfo("topics", DEFAULT_TOPICS, "topics to record: relative ones are recorded"
                  " as /NAME (the contract's bag names), absolute ones as they are",
                  read_only=True),
    ParameterInfo("queue_depth", 1000, "messages each subscription holds until they are"
                  " written (its history depth)", range=(1, 1_000_000), read_only=True),
    ParameterInfo("flush_interval", 0.5, "s of wall time between two writes of the open"
                  " chunk to the file: a SIGKILL loses at most this much",
                  range=(0.01, 1.0), read_only=True),
    ParameterInfo("chunk_size", 262_144, "bytes of messages after which a chunk is written"
                  " at once", range=(1024, 67_108_864), read_only=True),
    ParameterInfo("scenario", "", "the scenario played, for run.yaml (a shipped name or a"
                  " file); empty: the scenario parameter of the graph's scenario node"),
    ParameterInfo("sim_node", "", "node whose parameters give run.yaml's plant; empty: the"
                  " node that declares every heli_sim parameter"),
    ParameterInfo("controller_node", "", "node whose parameters give run.yaml's controller;"
                  " empty: the node whose parameters are one controller type's"),
    ParameterInfo("controller_type", "", f"registry type of the controller"
                  f" ({' | '.join(CONTROLLER_TYPES)}); empty: from its parameters"),
    ParameterInfo("controller_name", "", "the run's controller name; empty: the scenario's"
                  " controller whose configuration is the graph's, else the type"),
    ParameterInfo("discovery_period", 1.0, "s of wall time between two looks at the graph"
                  " for nodes to read", range=(0.05, 60.0), read_only=True),
)
_NAMING = ("scenario", "sim_node", "controller_node", "controller_type", "controller_name")


def _fqn(namespace: str, name: str) -> str:
    return (namespace.rstrip("/") or "") + "/" + name


def _node_name(text: str) -> str:
    """A node name given as a parameter, fully qualified (``epsac`` -> ``/epsac``)."""
    return text if not text or text.startswith("/") else "/" + text


class _Reader:
    """Reads one node's parameters: ``list_parameters`` then ``get_parameters``, through
    futures (the executor runs the callbacks), at most one read at a time."""

    def __init__(self, node: RecorderNode, fqn: str) -> None:
        self.fqn = fqn
        self._node = node
        self._list = node.create_client(rt.get_service("rcl_interfaces/srv/ListParameters"),
                                        f"{fqn}/list_parameters")
        self._get = node.create_client(rt.get_service("rcl_interfaces/srv/GetParameters"),
                                       f"{fqn}/get_parameters")
        self._token = 0
        self.started: float | None = None  # wall time of the read in progress
        self.again = False  # a change was announced while reading

    def ready(self) -> bool:
        return bool(self._list.service_is_ready() and self._get.service_is_ready())

    def start(self, done: Callable[[str, dict[str, Any]], None]) -> bool:
        """Start a read (``done(fqn, values)`` when it completes); False if one runs or the
        services are not there."""
        if self.started is not None:
            self.again = True
            return False
        if not self.ready():
            return False
        self._token += 1
        token = self._token
        self.started = time.monotonic()
        self.again = False
        request = self._list.srv_type.Request()
        request.depth = 0  # every parameter, however deep
        self._list.call_async(request).add_done_callback(
            lambda f: self._on_list(token, f, done))
        return True

    def expire(self, now: float) -> None:
        """Give up a read that has not answered in :data:`READ_TIMEOUT`."""
        if self.started is not None and now - self.started > READ_TIMEOUT:
            self._node.get_logger().warning(f"{self.fqn}: no answer to a parameter read in"
                                            f" {READ_TIMEOUT:g} s; trying again")
            self._token += 1
            self.started = None
            self.again = True

    def _failed(self, token: int, future: Any) -> bool:
        if token != self._token:
            return True  # given up already
        exc = future.exception()
        if exc is not None:
            self._node.get_logger().warning(f"{self.fqn}: parameter read failed: {exc}")
            self.started = None
            self.again = True
            return True
        return False

    def _on_list(self, token: int, future: Any, done: Callable[[str, dict[str, Any]],
                                                                 None]) -> None:
        if self._failed(token, future):
            return
        names = list(future.result().result.names)
        request = self._get.srv_type.Request()
        request.names = names
        self._get.call_async(request).add_done_callback(
            lambda f: self._on_get(token, names, f, done))

    def _on_get(self, token: int, names: list[str], future: Any,
                done: Callable[[str, dict[str, Any]], None]) -> None:
        if self._failed(token, future):
            return
        self.started = None
        Parameter = rt.get_message("rcl_interfaces/msg/Parameter")
        values = {name: rt.Parameter.from_parameter_msg(Parameter(name=name, value=v)).value
                  for name, v in zip(names, future.result().values, strict=False)}
        done(self.fqn, values)


class RecorderNode(rt.Node):
    """Records the graph's topics (every contract topic, parameter_events and rosout by
    default) to a rosbag2/MCAP directory as they come, with a run.yaml made from the
    nodes' parameters; SIGINT finishes the bag, `heli-experiments bag reindex` repairs one
    whose recorder was killed."""

    NODE_NAME = "recorder"
    PARAMETERS = parameter_specs(TABLE)

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        values = rt.declare_parameter_table(self, self.PARAMETERS)
        self._naming = {k: values[k] for k in _NAMING}
        self._scenarios: dict[str, Scenario | str] = {}  # text -> scenario or why not
        self._check_naming(self._naming)
        output = values["output"] or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        try:
            self._writer = StreamingBagWriter(
                Path(output), chunk_size=values["chunk_size"],
                flush_interval=values["flush_interval"]).open()
        except BagError as err:
            raise ValueError(f"output: {err}") from None
        self.bag = self._writer.path
        self._clock_ns = 0
        self._recorded: dict[str, Any] = {}
        self._wanted = list(dict.fromkeys(values["topics"]))
        self._depth = values["queue_depth"]
        for topic in self._wanted:
            self._subscribe(topic, self._known_type(topic))
        self._event_sub = self.create_subscription(
            rt.get_message(_RCL_TOPICS[PARAMETER_EVENTS]), PARAMETER_EVENTS,
            self._on_parameter_event, rt.qos_profile_parameter_events)
        self._readers: dict[str, _Reader] = {}
        self._read_nodes: set[str] = set()  # nodes read since they last appeared
        self._snapshots: dict[str, dict[str, Any]] = {}
        self._start_values: dict[str, dict[str, Any]] = {}  # a role's parameters when first read
        self._change_at: dict[str, float] = {}
        self._changes: list[dict[str, Any]] = []
        self._roles: dict[str, str] = {}  # role -> node
        self._last_run_yaml = ""
        self._closed = False
        self.add_on_set_parameters_callback(self._on_set)
        steady = rt.Clock(clock_type=rt.ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(values["flush_interval"], self._flush,
                                              clock=steady)
        self._discovery_timer = self.create_timer(values["discovery_period"], self._discover,
                                                  clock=steady)
        self._write_run_yaml()
        self.get_logger().info(f"recording {len(self._recorded)} topics to {self.bag}"
                               f" (flushed every {values['flush_interval']:g} s)")

    # -- topics ---------------------------------------------------------------------------
    def _known_type(self, topic: str) -> str | None:
        if topic in _RCL_TOPICS:
            return _RCL_TOPICS[topic]
        contract = TOPICS.get(topic.lstrip("/"))
        return contract.type if contract is not None else None

    def _subscribe(self, topic: str, msgtype: str | None) -> None:
        """Record ``topic`` (once its type is known: the contract's, or the graph's)."""
        if msgtype is None or topic in self._recorded:
            return
        try:
            msg_class = rt.get_message(msgtype)
            conn = self._writer.add_topic(bag_name(topic) if not topic.startswith("/")
                                          else topic, msgtype)
        except (BagError, LookupError, ValueError, AttributeError, ModuleNotFoundError) as err:
            self.get_logger().warning(f"{topic}: not recorded: {err}")
            self._recorded[topic] = None
            return
        contract = TOPICS.get(topic.lstrip("/"))
        if topic == ROSOUT:  # rcl's rosout profile: reliable, transient local, keep 1000
            qos = rt.QoSProfile(depth=max(1000, self._depth),
                                durability=rt.DurabilityPolicy.TRANSIENT_LOCAL)
        elif topic == PARAMETER_EVENTS:
            qos = rt.qos_profile_parameter_events
        else:
            base = contract.qos if contract is not None else TOPICS["joint_states"].qos
            qos = qos_profile(dataclasses.replace(base, depth=self._depth))
        is_clock = contract is CLOCK
        self._recorded[topic] = self.create_subscription(
            msg_class, topic, functools.partial(self._on_message, conn, msgtype, is_clock),
            qos, raw=True)

    def _on_message(self, conn: Any, msgtype: str, is_clock: bool, data: bytes) -> None:
        stamp = sample_stamp_ns(msgtype, data)
        if stamp is not None and stamp > _MAX_LOG_NS:
            stamp = None
        if is_clock and stamp is not None:
            self._clock_ns = max(self._clock_ns, stamp)
        self._writer.write(conn, self._clock_ns if stamp is None else stamp, data)
        self._writer.maybe_flush()

    def _flush(self) -> None:
        if not self._closed:
            self._writer.flush()

    # -- the graph's nodes and their parameters -------------------------------------------
    def _discover(self) -> None:
        """Read the parameters of nodes that appeared; forget the ones that left (a
        restarted node is read again); subscribe topics whose type the graph now shows."""
        if self._closed:
            return
        me = self.get_fully_qualified_name()
        present = {_fqn(ns, name) for name, ns in self.get_node_names_and_namespaces()} - {me}
        self._read_nodes &= present
        now = time.monotonic()
        for fqn in sorted(present):
            reader = self._readers.get(fqn)
            if reader is None:
                reader = self._readers[fqn] = _Reader(self, fqn)
            reader.expire(now)
            if fqn not in self._read_nodes or reader.again:
                reader.start(self._on_parameters)
        missing = [t for t in self._wanted if t not in self._recorded]
        if missing:
            types = dict(self.get_topic_names_and_types())
            for topic in missing:
                found = types.get(self.resolve_topic_name(topic))
                if found:
                    self._subscribe(topic, found[0])

    def _on_parameter_event(self, event: Any) -> None:
        node = str(event.node)
        if node == self.get_fully_qualified_name():
            return
        self._change_at.setdefault(node, self._clock_ns / 1e9)
        reader = self._readers.get(node)
        if reader is not None:
            if not reader.start(self._on_parameters):
                reader.again = True

    def _on_parameters(self, fqn: str, values: dict[str, Any]) -> None:
        """A node's parameters, read: keep them, note what changed, assign its role."""
        self._read_nodes.add(fqn)
        before = self._snapshots.get(fqn)
        self._snapshots[fqn] = values
        at = self._change_at.pop(fqn, self._clock_ns / 1e9)
        if fqn in self._roles.values() and before is not None:
            change = parameter_change(at, fqn, before, values)
            if change is not None:
                self._changes.append(change)
        self._assign_roles()
        self._write_run_yaml()
        reader = self._readers.get(fqn)
        if reader is not None and reader.again:
            reader.start(self._on_parameters)

    def _assign_roles(self) -> None:
        """Which read node is the simulator, the controller, the scenario node."""
        named = {"sim": _node_name(self._naming["sim_node"]),
                 "controller": _node_name(self._naming["controller_node"])}
        ctype = self._naming["controller_type"]
        tests: dict[str, Callable[[dict[str, Any]], bool]] = {
            "sim": is_simulator,
            "controller": lambda v: (controller_type_of(v) == ctype if ctype
                                     else controller_type_of(v) is not None),
            "scenario": is_scenario_node,
        }
        for role, test in tests.items():
            wanted = named.get(role, "")
            if wanted:
                if wanted in self._snapshots:
                    self._roles[role] = wanted
                else:
                    self._roles.pop(role, None)
                continue
            if self._roles.get(role) in self._snapshots:
                continue
            found = next((n for n, v in sorted(self._snapshots.items()) if test(v)), None)
            if found is not None:
                self._roles[role] = found
        for role, node in self._roles.items():
            self._start_values.setdefault(role + ":" + node, dict(self._snapshots[node]))

    def _scenario(self) -> Scenario | None:
        text = self._naming["scenario"]
        node = self._roles.get("scenario")
        if not text and node is not None:
            text = str(self._snapshots[node].get("scenario", ""))
        if not text:
            return None
        found = self._scenarios.get(text)
        if found is None:
            from experiments.scenario_file import resolve_scenario

            try:
                found = resolve_scenario(text)
            except (ValueError, OSError) as err:
                found = str(err).splitlines()[0]
                self.get_logger().warning(f"scenario {text!r}: {found}; run.yaml has none")
            self._scenarios[text] = found
        return found if isinstance(found, Scenario) else None

    def run_yaml(self) -> dict[str, Any]:
        """``run.yaml`` as the graph says it now (:func:`graph_run_yaml`)."""

        def role(name: str, start: bool) -> NodeParameters | None:
            node = self._roles.get(name)
            if node is None:
                return None
            values = self._start_values[name + ":" + node] if start else self._snapshots[node]
            return NodeParameters(node, values)

        nodes = [NodeParameters(n, self._snapshots[n]) for n in sorted(set(self._roles.values()))]
        return graph_run_yaml(
            self.bag.name, sim=role("sim", True), controller=role("controller", True),
            controller_type=self._naming["controller_type"],
            controller_name=self._naming["controller_name"], scenario=self._scenario(),
            scenario_node=self._roles.get("scenario"), nodes=nodes, changes=self._changes)

    def _write_run_yaml(self) -> None:
        doc = self.run_yaml()
        text = repr(doc)
        if text == self._last_run_yaml:
            return
        self._last_run_yaml = text
        write_run_yaml(self.bag, doc, "Written by recorder_node from the graph's parameters:"
                       " the run's plant, controller and scenario as the nodes said them.")

    # -- parameters of this node ----------------------------------------------------------
    def _check_naming(self, naming: dict[str, Any]) -> None:
        ctype = naming["controller_type"]
        if ctype and ctype not in CONTROLLER_TYPES:
            raise ValueError(f"controller_type: {ctype!r} is not a registered controller type"
                             f" ({', '.join(CONTROLLER_TYPES)})")

    def _on_set(self, params: list[Any]) -> Any:
        naming = dict(self._naming)
        for p in params:
            if p.name in naming:
                if not isinstance(p.value, str):
                    return rt.SetParametersResult(successful=False,
                                                  reason=f"{p.name}: expected a string")
                naming[p.name] = p.value
        try:
            self._check_naming(naming)
        except ValueError as err:
            return rt.SetParametersResult(successful=False, reason=str(err))
        if naming != self._naming:
            self._naming = naming
            self._roles.clear()
            self._assign_roles()
            self._write_run_yaml()
        return rt.SetParametersResult(successful=True, reason="")

    # -- the end ----------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the bag: the last run.yaml, the summary and ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        try:
            self._write_run_yaml()
        finally:
            self._writer.close()
        self.get_logger().info(f"finished {self.bag}: {self._writer.message_count} messages")

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return rt.run_node(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
