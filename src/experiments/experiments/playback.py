"""What a bag player publishes, and when: the pure half of
:mod:`experiments.bag_player` (no middleware).

A bag's messages come in recorded order (log time, ties in file order: the order they
were written). :func:`plan_playback` selects topics, applies remaps and the start offset
and gives each message the topic it goes out on; :func:`lockstep_samples` groups the
plan by sample for the lockstep mode, in which the player stands in for the simulator
and the scenario of ``docs/graph.md``'s protocol: per sample ``t_k`` of ``/joint_states``,
the other topics' messages logged up to ``t_k``, then ``setpoint`` and ``disturbance``
stamped ``t_k`` (the values in force then, held as the analysis holds them), then the
recorded ``joint_states(k)``; the controller's own topics (``motor_voltages``,
``diagnostics``) are not replayed, the live controller publishes them.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from experiments.bag_common import BagError, typestore
from experiments.bag_metadata import check_bag_directory
from experiments.bag_reindex import unfinished_reason
from heli_contract.topics import (
    CLOCK,
    DIAGNOSTICS,
    DISTURBANCE,
    JOINT_STATES,
    MOTOR_VOLTAGES,
    SETPOINT,
    bag_name,
)

__all__ = [
    "ALL_TOPICS",
    "BagMessage",
    "LockstepSample",
    "Planned",
    "lockstep_samples",
    "parse_remaps",
    "plan_playback",
    "read_bag",
]

#: ``topics`` entry meaning every topic of the bag.
ALL_TOPICS = "*"
#: Topics the lockstep mode does not replay: what the live controller answers with.
LOCKSTEP_ANSWERS = frozenset({MOTOR_VOLTAGES.bag_name, DIAGNOSTICS.bag_name})


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: bag topic name, type, log time (ns), CDR bytes."""

    topic: str
    msgtype: str
    log_ns: int
    data: bytes


@dataclass(frozen=True)
class Planned:
    """A message to publish: the recorded one and the topic it goes out on."""

    message: BagMessage
    out_topic: str


def read_bag(path: str | Path) -> list[BagMessage]:
    """Every message of the bag directory ``path`` in recorded order.

    Raises:
        BagError: Not a bag, a hostile one (:func:`~experiments.bag_metadata.check_bag_directory`),
            or one whose writer did not finish (naming the command that makes it whole).
    """
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory (no such directory)")
    check_bag_directory(path)
    unfinished = unfinished_reason(path)
    if unfinished is not None:
        raise BagError(unfinished)
    try:
        with Reader(path) as reader:
            return [BagMessage(c.topic, c.msgtype, int(t), bytes(d))
                    for c, t, d in reader.messages()]
    except Exception as err:  # rosbags' own error types, OSError
        raise BagError(f"{path}: cannot read bag: {err}") from None


def parse_remaps(entries: Sequence[str]) -> dict[str, str]:
    """``{bag topic: output topic}`` of ``FROM:=TO`` entries (empty entries ignored; FROM
    with or without its leading slash).

    Raises:
        ValueError: ``remap[i]``: an entry that is not ``FROM:=TO``.
    """
    out: dict[str, str] = {}
    for i, entry in enumerate(entries):
        if not entry.strip():
            continue
        source, sep, target = entry.partition(":=")
        if not sep or not source.strip() or not target.strip():
            raise ValueError(f"remap[{i}]: {entry!r} is not FROM:=TO (e.g."
                             " joint_states:=replay/joint_states)")
        out[bag_name(source.strip())] = target.strip()
    return out


def plan_playback(messages: Sequence[BagMessage], *, topics: Sequence[str] = (ALL_TOPICS,),
                  remaps: dict[str, str] | None = None, start_offset: float = 0.0,
                  skip: frozenset[str] = frozenset()) -> list[Planned]:
    """The messages to publish, in recorded order.

    Args:
        messages: The bag's messages (:func:`read_bag`).
        topics: Bag topics to play (with or without the leading slash; ``*`` = all).
        remaps: Bag topic -> output topic; the others go out on their name without the
            leading slash (relative, so the player's namespace moves them).
        start_offset: s after the bag's first message before which nothing is played.
        skip: Bag topics never played (the player publishes them itself).

    Raises:
        ValueError: ``topics`` names a topic the bag does not have, a remap does, or
            ``start_offset`` is negative or past the bag's end.
    """
    present = list(dict.fromkeys(m.topic for m in messages))
    wanted = set(present) if ALL_TOPICS in topics else {bag_name(t) for t in topics}
    unknown = sorted(wanted - set(present))
    if unknown:
        raise ValueError(f"topics: {unknown[0]} is not in the bag (it has:"
                         f" {', '.join(present) or 'no topics'})")
    remaps = remaps or {}
    stray = sorted(set(remaps) - set(present))
    if stray:
        raise ValueError(f"remap: {stray[0]} is not in the bag (it has:"
                         f" {', '.join(present) or 'no topics'})")
    if not start_offset >= 0:
        raise ValueError(f"start_offset: must be >= 0 s, got {start_offset!r}")
    if not messages:
        return []
    first, last = messages[0].log_ns, max(m.log_ns for m in messages)
    start = first + round(start_offset * 1e9)
    if start > last:
        raise ValueError(f"start_offset: {start_offset:g} s is past the bag's end (it covers"
                         f" {(last - first) / 1e9:g} s)")
    return [Planned(m, remaps.get(m.topic, m.topic.lstrip("/"))) for m in messages
            if m.topic in wanted and m.topic not in skip and m.log_ns >= start]


@dataclass
class LockstepSample:
    """One sample of a lockstep replay.

    Attributes:
        stamp_ns: ``t_k``, the recorded ``joint_states``' stamp (its log time).
        before: Other messages logged up to ``t_k`` (after the previous sample's).
        setpoint: ``[θ_ref, ψ_ref]`` in force at ``t_k``, if the bag has setpoints.
        disturbance: ``[τ_pitch, τ_yaw]`` in force at ``t_k``, if it has disturbances.
        state: The recorded ``joint_states(k)``.
    """

    stamp_ns: int
    before: list[Planned]
    setpoint: tuple[float, float] | None
    disturbance: tuple[float, float] | None
    state: Planned
    after: list[Planned] = field(default_factory=list)


def _values(message: BagMessage) -> tuple[float, float]:
    """The two values of a recorded setpoint (positions) or disturbance (data)."""
    msg = typestore().deserialize_cdr(message.data, message.msgtype)
    values = msg.position if message.msgtype == SETPOINT.type else msg.data
    if len(values) != 2:
        raise BagError(f"{message.topic}: a message with {len(values)} values, expected 2")
    return float(values[0]), float(values[1])


def _held(events: list[tuple[int, tuple[float, float]]], stamp_ns: int
          ) -> tuple[float, float] | None:
    """The value in force at ``stamp_ns``: the latest event logged at or before it."""
    at = bisect.bisect_right([t for t, _ in events], stamp_ns)
    return events[at - 1][1] if at else None


def lockstep_samples(plan: Sequence[Planned], held: Sequence[BagMessage] = ()
                     ) -> list[LockstepSample]:
    """``plan`` grouped by sample (see the module docstring): each ``joint_states`` stamp
    once (a repeated one, a resend, is left out); the ``setpoint`` and ``disturbance``
    messages of ``held`` (the bag's messages before the start offset) and ``plan`` become
    the values in force at each stamp (the latest logged at or before it), not messages;
    ``clock`` is left out (the player publishes its own). The other messages go with the
    first sample at or after their log time, those after the last sample into its
    ``after``.

    Raises:
        ValueError: ``plan`` holds no ``joint_states``.
    """
    state_topic, sp_topic, dist_topic = (JOINT_STATES.bag_name, SETPOINT.bag_name,
                                         DISTURBANCE.bag_name)
    events: dict[str, list[tuple[int, tuple[float, float]]]] = {sp_topic: [], dist_topic: []}
    for m in [*held, *(p.message for p in plan)]:
        if m.topic in events:
            events[m.topic].append((m.log_ns, _values(m)))
    for series in events.values():
        series.sort(key=lambda e: e[0])
    loop = {state_topic, sp_topic, dist_topic, CLOCK.bag_name}
    others = [p for p in plan if p.message.topic not in loop]
    samples: list[LockstepSample] = []
    seen: set[int] = set()
    taken = 0
    for p in plan:
        t = p.message.log_ns
        if p.message.topic != state_topic or t in seen:
            continue
        seen.add(t)
        first = taken
        while taken < len(others) and others[taken].message.log_ns <= t:
            taken += 1
        samples.append(LockstepSample(t, others[first:taken], _held(events[sp_topic], t),
                                      _held(events[dist_topic], t), p))
    if not samples:
        raise ValueError(f"topics: the lockstep mode needs {state_topic}, and the selection"
                         " has none")
    samples[-1].after = others[taken:]
    return samples
