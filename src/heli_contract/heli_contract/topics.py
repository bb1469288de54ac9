"""The graph contract: each topic's name, message type, field units and QoS, as data.

Names are relative (``joint_states``), so a namespace or a remap moves a whole graph; a
bag records them resolved in the root namespace, with a leading slash
(:func:`bag_name`). Units are SI and angles radians (REP-103). QoS profiles are plain
data that a node turns into its middleware's profile (``rclpy.qos.QoSProfile`` takes
the same four values).

The table in the README ("Graph contract") describes these topics for readers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

__all__ = [
    "BAG_TOPIC_TYPES",
    "CLOCK",
    "CLOCK_QOS",
    "CONTROL_QOS",
    "DIAGNOSTICS",
    "DISTURBANCE",
    "JOINT_NAMES",
    "JOINT_STATES",
    "MOTOR_VOLTAGES",
    "SETPOINT",
    "TOPICS",
    "Field",
    "Qos",
    "Topic",
    "bag_name",
]

#: ``JointState.name`` of ``joint_states`` and ``setpoint``: the order of every two-vector
#: of angles.
JOINT_NAMES: tuple[str, str] = ("pitch", "yaw")


@dataclass(frozen=True)
class Qos:
    """A QoS profile as plain data.

    Attributes:
        depth: Samples kept (history ``keep_last``).
        reliability: ``"reliable"`` or ``"best_effort"``.
        durability: ``"volatile"`` or ``"transient_local"``.
        history: ``"keep_last"`` (the only history the graph uses).
    """

    depth: int
    reliability: str
    durability: str
    history: str = "keep_last"


#: The graph's data topics: every sample delivered (reliable), none replayed to a late
#: subscriber (volatile: a lockstep loop acts on the current sample only), keep last 10,
#: which is rclpy's default profile (``create_publisher(type, name, 10)``).
CONTROL_QOS = Qos(depth=10, reliability="reliable", durability="volatile")

#: ``clock``: rclpy's own clock subscription (its ``TimeSource``): keep last 1, best
#: effort, volatile. A reliable publisher serves it as well.
CLOCK_QOS = Qos(depth=1, reliability="best_effort", durability="volatile")


@dataclass(frozen=True)
class Field:
    """One field of a topic's message and what it holds.

    Attributes:
        name: Path of the field in the message (``"position"``, ``"header.stamp"``).
        unit: SI unit of its values (``""`` for names and text).
        entries: What each element of an array field is, in order (empty for a scalar).
    """

    name: str
    unit: str
    entries: tuple[str, ...] = ()


@dataclass(frozen=True)
class Topic:
    """One topic of the graph.

    Attributes:
        name: Relative topic name.
        type: ROS 2 message type (``package/msg/Name``).
        qos: Profile of its publisher and subscribers.
        source: The node role that publishes it.
        sinks: The node roles that subscribe to it.
        fields: The message fields the graph fills, with units.
        description: When it is published and what it means.
    """

    name: str
    type: str
    qos: Qos
    source: str
    sinks: tuple[str, ...]
    fields: tuple[Field, ...]
    description: str

    @property
    def bag_name(self) -> str:
        """The name as a bag records it (:func:`bag_name`)."""
        return bag_name(self.name)


def bag_name(name: str) -> str:
    """A relative topic name resolved in the root namespace: ``"/" + name``."""
    return "/" + name.lstrip("/")


JOINT_STATES = Topic(
    name="joint_states",
    type="sensor_msgs/msg/JointState",
    qos=CONTROL_QOS,
    source="heli_sim",
    sinks=("controller", "recorder"),
    fields=(
        Field("header.stamp", "s", ("sim time t_k",)),
        Field("name", "", JOINT_NAMES),
        Field("position", "rad", ("theta", "psi")),
        Field("velocity", "rad/s", ("theta_dot", "psi_dot")),
    ),
    description="the measured angles and the rates at t_k, every sample (100 Hz)",
)

MOTOR_VOLTAGES = Topic(
    name="motor_voltages",
    type="std_msgs/msg/Float64MultiArray",
    qos=CONTROL_QOS,
    source="controller",
    sinks=("heli_sim", "recorder"),
    fields=(Field("data", "V", ("V_mp", "V_my")),),
    description="the command answering the state of t_k, applied over [t_k, t_k+1)",
)

SETPOINT = Topic(
    name="setpoint",
    type="sensor_msgs/msg/JointState",
    qos=CONTROL_QOS,
    source="scenario",
    sinks=("controller", "recorder"),
    fields=(
        Field("header.stamp", "s", ("sim time t_k",)),
        Field("name", "", JOINT_NAMES),
        Field("position", "rad", ("theta_ref", "psi_ref")),
    ),
    description="the reference, published at t_0 and on change, held between messages",
)

DISTURBANCE = Topic(
    name="disturbance",
    type="std_msgs/msg/Float64MultiArray",
    qos=CONTROL_QOS,
    source="scenario",
    sinks=("heli_sim", "recorder"),
    fields=(Field("data", "N·m", ("tau_pitch", "tau_yaw")),),
    description="torques added to eqs (13)-(14), published at t_0 and on change, held",
)

DIAGNOSTICS = Topic(
    name="diagnostics",
    type="diagnostic_msgs/msg/DiagnosticArray",
    qos=CONTROL_QOS,
    source="controller",
    sinks=("recorder",),
    fields=(
        Field("header.stamp", "s", ("sim time t_k",)),
        Field("status", "", ("the controller's diagnostics (heli_contract.diagnostics)",)),
    ),
    description="what the step answering t_k did, with each command",
)

CLOCK = Topic(
    name="clock",
    type="rosgraph_msgs/msg/Clock",
    qos=CLOCK_QOS,
    source="heli_sim",
    sinks=("every node with use_sim_time",),
    fields=(Field("clock", "s", ("sim time t_k",)),),
    description="sim time, every sample",
)

#: Every topic of the graph by relative name (in the README table's order, which is
#: also the order in which a bag's connections are added).
TOPICS: Mapping[str, Topic] = MappingProxyType({
    t.name: t for t in (JOINT_STATES, MOTOR_VOLTAGES, SETPOINT, DISTURBANCE, DIAGNOSTICS, CLOCK)
})

#: Bag topic name -> message type, in the order of :data:`TOPICS`.
BAG_TOPIC_TYPES: Mapping[str, str] = MappingProxyType(
    {t.bag_name: t.type for t in TOPICS.values()}
)
