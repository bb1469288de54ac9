"""Quality of service, as rclpy spells it, and rmw_zenoh's compact QoS string.

The classes mirror ``rclpy.qos`` (``QoSProfile``, ``ReliabilityPolicy``, ...) with the
numeric values of ``rmw/types.h``, because those numbers are what rmw_zenoh writes into
liveliness tokens (``qos_to_keyexpr`` in ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from .clock import Duration

__all__ = [
    "DurabilityPolicy",
    "HistoryPolicy",
    "LivelinessPolicy",
    "QoSProfile",
    "ReliabilityPolicy",
    "adapt",
    "qos_from_keyexpr",
    "qos_profile_parameter_events",
    "qos_profile_parameters",
    "qos_profile_sensor_data",
    "qos_profile_services_default",
    "qos_profile_system_default",
    "qos_to_keyexpr",
]


class HistoryPolicy(IntEnum):
    """``rmw_qos_history_policy_e``."""

    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class ReliabilityPolicy(IntEnum):
    """``rmw_qos_reliability_policy_e``."""

    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class DurabilityPolicy(IntEnum):
    """``rmw_qos_durability_policy_e``."""

    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class LivelinessPolicy(IntEnum):
    """``rmw_qos_liveliness_policy_e``."""

    SYSTEM_DEFAULT = 0
    AUTOMATIC = 1
    MANUAL_BY_TOPIC = 3
    UNKNOWN = 4
    BEST_AVAILABLE = 5


#: ``RMW_DURATION_INFINITE`` as (sec, nsec): what rmw_zenoh substitutes for "unspecified".
DURATION_INFINITE = (9223372036, 854775807)
#: rmw_zenoh's defaults (``rmw_zenoh_cpp/src/detail/qos.cpp``): a component equal to its
#: default is left empty in the liveliness token.
ZENOH_DEFAULT_DEPTH = 42


def _duration_pair(value: Duration | None) -> tuple[int, int]:
    """(sec, nsec) of a QoS duration; zero (rclpy's "unspecified") means infinite."""
    if value is None:
        return DURATION_INFINITE
    ns = value.nanoseconds
    if ns == 0:
        return DURATION_INFINITE
    return ns // 1_000_000_000, ns % 1_000_000_000


@dataclass
class QoSProfile:
    """A QoS profile with rclpy's constructor and defaults.

    ``QoSProfile(depth=10)`` is reliable, volatile, keep-last, like rclpy's; as in rclpy a
    keep-last profile needs a depth. A bare integer given to
    ``create_publisher``/``create_subscription`` means ``QoSProfile(depth=n)``.
    """

    history: HistoryPolicy = HistoryPolicy.KEEP_LAST
    depth: int | None = None
    reliability: ReliabilityPolicy = ReliabilityPolicy.RELIABLE
    durability: DurabilityPolicy = DurabilityPolicy.VOLATILE
    deadline: Duration | None = None
    lifespan: Duration | None = None
    liveliness: LivelinessPolicy = LivelinessPolicy.SYSTEM_DEFAULT
    liveliness_lease_duration: Duration | None = None
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        self.history = HistoryPolicy(self.history)
        if self.depth is None:
            if self.history == HistoryPolicy.KEEP_LAST:
                raise ValueError("QoSProfile needs a depth (or history=KEEP_ALL), as in rclpy")
            self.depth = 0
        self.reliability = ReliabilityPolicy(self.reliability)
        self.durability = DurabilityPolicy(self.durability)
        self.liveliness = LivelinessPolicy(self.liveliness)
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 0:
            raise ValueError(f"QoSProfile.depth must be a non-negative int, got {self.depth!r}")
        for name in ("deadline", "lifespan", "liveliness_lease_duration"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Duration):
                raise TypeError(f"QoSProfile.{name} must be a Duration, got {value!r}")


def as_profile(qos: QoSProfile | int) -> QoSProfile:
    """rclpy's rule: an ``int`` is a keep-last depth with otherwise default QoS."""
    if isinstance(qos, QoSProfile):
        return qos
    if isinstance(qos, int) and not isinstance(qos, bool):
        return QoSProfile(depth=qos)
    raise TypeError(f"qos_profile must be a QoSProfile or an int depth, got {qos!r}")


def adapt(qos: QoSProfile) -> QoSProfile:
    """Resolve SYSTEM_DEFAULT/BEST_AVAILABLE and depth 0 as rmw_zenoh does
    (``QoS::best_available_qos``): reliable, volatile, keep-last, depth 42."""
    history = qos.history
    if history in (HistoryPolicy.SYSTEM_DEFAULT, HistoryPolicy.UNKNOWN):
        history = HistoryPolicy.KEEP_LAST
    reliability = qos.reliability
    if reliability in (ReliabilityPolicy.SYSTEM_DEFAULT, ReliabilityPolicy.UNKNOWN,
                       ReliabilityPolicy.BEST_AVAILABLE):
        reliability = ReliabilityPolicy.RELIABLE
    durability = qos.durability
    if durability in (DurabilityPolicy.SYSTEM_DEFAULT, DurabilityPolicy.UNKNOWN,
                      DurabilityPolicy.BEST_AVAILABLE):
        durability = DurabilityPolicy.VOLATILE
    liveliness = qos.liveliness
    if liveliness in (LivelinessPolicy.SYSTEM_DEFAULT, LivelinessPolicy.UNKNOWN,
                      LivelinessPolicy.BEST_AVAILABLE):
        liveliness = LivelinessPolicy.AUTOMATIC
    return QoSProfile(
        history=history,
        depth=qos.depth or ZENOH_DEFAULT_DEPTH,
        reliability=reliability,
        durability=durability,
        deadline=qos.deadline,
        lifespan=qos.lifespan,
        liveliness=liveliness,
        liveliness_lease_duration=qos.liveliness_lease_duration,
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )


def qos_to_keyexpr(qos: QoSProfile) -> str:
    """The QoS chunk of a liveliness token, as rmw_zenoh's ``qos_to_keyexpr`` writes it.

    Layout ``<rel>:<dur>:<hist>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liv>,<lease s>,<ns>``
    where every component equal to rmw_zenoh's default is left empty: a reliable, volatile,
    keep-last depth-7 profile gives ``::,7:,:,:,,`` (the talker example of rmw_zenoh's
    design doc).
    """
    q = adapt(qos)
    inf = DURATION_INFINITE

    def comp(value: int, default: int) -> str:
        return "" if value == default else str(int(value))

    depth = 0 if q.depth is None else q.depth  # never None after QoSProfile.__post_init__
    deadline = _duration_pair(q.deadline)
    lifespan = _duration_pair(q.lifespan)
    lease = _duration_pair(q.liveliness_lease_duration)
    return (
        f"{comp(q.reliability, ReliabilityPolicy.RELIABLE)}:"
        f"{comp(q.durability, DurabilityPolicy.VOLATILE)}:"
        f"{comp(q.history, HistoryPolicy.KEEP_LAST)},{comp(depth, ZENOH_DEFAULT_DEPTH)}:"
        f"{comp(deadline[0], inf[0])},{comp(deadline[1], inf[1])}:"
        f"{comp(lifespan[0], inf[0])},{comp(lifespan[1], inf[1])}:"
        f"{comp(q.liveliness, LivelinessPolicy.AUTOMATIC)},"
        f"{comp(lease[0], inf[0])},{comp(lease[1], inf[1])}"
    )


def qos_from_keyexpr(text: str) -> QoSProfile:
    """Parse a token's QoS chunk (inverse of :func:`qos_to_keyexpr`); ValueError if malformed."""
    parts = text.split(":")
    if len(parts) < 6:
        raise ValueError(f"QoS chunk {text!r} has {len(parts)} ':'-separated parts, expected 6")
    history = parts[2].split(",")
    deadline = parts[3].split(",")
    lifespan = parts[4].split(",")
    liveliness = parts[5].split(",")
    if len(history) < 2 or len(deadline) < 2 or len(lifespan) < 2 or len(liveliness) < 3:
        raise ValueError(f"QoS chunk {text!r} has a malformed component")

    def num(value: str, default: int) -> int:
        if value == "":
            return default
        if not value.isdigit():
            raise ValueError(f"QoS chunk {text!r}: {value!r} is not a non-negative integer")
        return int(value)

    def dur(pair: list[str]) -> Duration | None:
        sec, nsec = num(pair[0], DURATION_INFINITE[0]), num(pair[1], DURATION_INFINITE[1])
        if (sec, nsec) == DURATION_INFINITE:
            return None
        return Duration(seconds=sec, nanoseconds=nsec)

    return QoSProfile(
        reliability=ReliabilityPolicy(num(parts[0], ReliabilityPolicy.RELIABLE)),
        durability=DurabilityPolicy(num(parts[1], DurabilityPolicy.VOLATILE)),
        history=HistoryPolicy(num(history[0], HistoryPolicy.KEEP_LAST)),
        depth=num(history[1], ZENOH_DEFAULT_DEPTH),
        deadline=dur(deadline),
        lifespan=dur(lifespan),
        liveliness=LivelinessPolicy(num(liveliness[0], LivelinessPolicy.AUTOMATIC)),
        liveliness_lease_duration=dur(liveliness[1:3]),
    )


# rclpy's predefined profiles (rmw/qos_profiles.h values).
qos_profile_sensor_data = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE)
qos_profile_system_default = QoSProfile(
    history=HistoryPolicy.SYSTEM_DEFAULT, depth=0,
    reliability=ReliabilityPolicy.SYSTEM_DEFAULT, durability=DurabilityPolicy.SYSTEM_DEFAULT)
qos_profile_services_default = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)
qos_profile_parameters = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)
qos_profile_parameter_events = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)
