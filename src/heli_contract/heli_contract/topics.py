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
    "LOOKAHEAD_QOS",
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

#: ``setpoint`` and ``disturbance``: as :data:`CONTROL_QOS`, keeping 100 samples. In
#: lockstep the scenario publishes up to ``lookahead`` samples ahead of the clock
#: (``docs/graph.md``), so ``lookahead + 1`` messages can be in flight at once; the
#: depth holds them without a drop for any ``lookahead`` up to 99.
LOOKAHEAD_QOS = Qos(depth=100, reliability="reliable", durability="volatile")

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
    """One topic of the graph."""

    #: Relative topic name.
    name: str
    #: ROS 2 message type (``package/msg/Name``).
    type: str
    #: Profile of its publisher and subscribers.
    qos: Qos
    #: The message fields the graph fills, with units.
    fields: tuple[Field, ...]
    #: Who publishes it (-> who subscribes), when, and what it means.
    description: str

    @property
    def bag_name(self) -> str:
        """The name as a bag records it (:func:`bag_name`)."""
        return bag_name(self.name)


def bag_name(name: str) -> str:
    """A relative topic name resolved in the root namespace: ``"/" + name``."""
    return "/" + name.lstrip("/")


_STAMP = Field("header.stamp", "s", ("sim time t_k",))
_JOINTS = Field("name", "", JOINT_NAMES)
_JOINT_STATE = "sensor_msgs/msg/JointState"
_FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"

JOINT_STATES = Topic("joint_states", _JOINT_STATE, CONTROL_QOS, (
    _STAMP, _JOINTS, Field("position", "rad", ("theta", "psi")),
    Field("velocity", "rad/s", ("theta_dot", "psi_dot"))),
    "heli_sim -> controller, recorder: the measured angles and the rates at t_k, 100 Hz")
MOTOR_VOLTAGES = Topic("motor_voltages", _FLOAT64_ARRAY, CONTROL_QOS, (
    Field("data", "V", ("V_mp", "V_my")),),
    "controller -> heli_sim: the command answering t_k, applied over [t_k, t_k+1)")
SETPOINT = Topic("setpoint", _JOINT_STATE, LOOKAHEAD_QOS, (
    _STAMP, _JOINTS, Field("position", "rad", ("theta_ref", "psi_ref"))),
    "scenario -> controller: the reference, at t_0 and on change, held in between")
DISTURBANCE = Topic("disturbance", _FLOAT64_ARRAY, LOOKAHEAD_QOS, (
    Field("data", "N·m", ("tau_pitch", "tau_yaw")),),
    "scenario -> heli_sim: torques added to eqs (13)-(14), at t_0 and on change, held")
DIAGNOSTICS = Topic("diagnostics", "diagnostic_msgs/msg/DiagnosticArray", CONTROL_QOS, (
    _STAMP, Field("status", "", ("one status: heli_contract.diagnostics",))),
    "controller: what the step answering t_k did, with each command")
CLOCK = Topic("clock", "rosgraph_msgs/msg/Clock", CLOCK_QOS, (
    Field("clock", "s", ("sim time t_k",)),),
    "heli_sim -> every node with use_sim_time: sim time, every sample")

#: Every topic of the graph by relative name (in the README table's order, which is
#: also the order in which a bag's connections are added).
TOPICS: Mapping[str, Topic] = MappingProxyType({
    t.name: t for t in (JOINT_STATES, MOTOR_VOLTAGES, SETPOINT, DISTURBANCE, DIAGNOSTICS, CLOCK)
})

#: Bag topic name -> message type, in the order of :data:`TOPICS`.
BAG_TOPIC_TYPES: Mapping[str, str] = MappingProxyType(
    {t.bag_name: t.type for t in TOPICS.values()}
)
