"""The simulator's step loop: when to advance the plant, and with which command and
disturbance, in lockstep and in real time.

A pure state machine around :class:`~heli_sim.plant.HeliPlant` (no middleware, no clock,
no threads) implementing the simulator's side of ``docs/graph.md`` ("Lockstep", "Real
time", "Faults and bad input"). The node (:mod:`heli_sim.node`) feeds it the stamped
messages it receives and the wall time (``now``, seconds on any monotonic clock), and
publishes the :class:`Sample` it returns; tests pass explicit times.

Sample ``k`` is published at sim time ``t_k = k·Ts`` with the measured angles and the
rates of the state ``x_k``; the plant then advances over ``[t_k, t_k+1)`` with the
command and the disturbance torques held (zero-order hold, eqs (13)-(14) integrated by
:class:`HeliPlant`). Stamps are integer nanoseconds ``k·round(Ts·1e9)``, as the bags'.

- **Lockstep**: the step happens as soon as the command and the disturbance stamped
  ``t_k`` are both held (any arrival order). Without them, ``poll`` resends sample ``k``
  every ``lockstep_resend`` s and after ``lockstep_timeout`` s steps anyway, with the
  command for ``t_k`` if it came, else the held one (or the safe voltages once the
  watchdog has expired), and the disturbance for ``t_k`` if it came, else the last one.
- **Real time**: ``tick`` (every ``Ts`` of wall time) steps with the command answering
  the last published sample if it has arrived; if not, the tick counts as **late** and
  the held command is applied; a command arriving after its tick is dropped (``late``).
  The disturbance applied is the newest one received stamped no later than ``t_k``.
- **Watchdog**: ``watchdog_timeout`` s of wall time without a well-formed command
  message makes the held command the safe voltages until a command is accepted again.
- Messages are held in bounded buffers: one command slot (the sample being waited for)
  and the disturbances of at most ``buffer_samples`` samples ahead. Whatever is refused
  is counted by topic and reason (:data:`REASONS`), nothing raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heli_contract.topics import DISTURBANCE, MOTOR_VOLTAGES
from heli_contract.validation import FieldError, as_choice, as_float, as_int, as_pair
from heli_sim.latency import LatencyStats
from heli_sim.plant import HeliPlant

__all__ = [
    "AHEAD",
    "COMMAND_TOPIC",
    "DISTURBANCE_TOPIC",
    "DUPLICATE",
    "FUTURE",
    "LATE",
    "LATENCY_WINDOW",
    "LOCKSTEP",
    "MALFORMED",
    "MODES",
    "OFF_GRID",
    "REALTIME",
    "REASONS",
    "STALE",
    "UNSTAMPED",
    "LoopCounters",
    "LoopSettings",
    "Sample",
    "SimLoop",
]

LOCKSTEP = "lockstep"
REALTIME = "realtime"
#: The values of the ``mode`` parameter.
MODES: tuple[str, ...] = (LOCKSTEP, REALTIME)

#: Topics the loop receives, as its counters name them.
COMMAND_TOPIC = MOTOR_VOLTAGES.name
DISTURBANCE_TOPIC = DISTURBANCE.name

# Why a message is dropped (the counters' reasons).
#: Refused by the message checks: not two finite values, a bad stamp label, ...
MALFORMED = "malformed"
#: Lockstep: no stamp label, so it answers no sample.
UNSTAMPED = "unstamped"
#: The stamp is not a whole number of samples.
OFF_GRID = "off_grid"
#: Stamped for a sample already stepped (a re-answer of a resent state, an old message).
STALE = "stale"
#: Real time: the command for a sample whose tick has passed.
LATE = "late"
#: A command for a sample not published yet.
FUTURE = "future"
#: A second message for a sample already held (the first is kept).
DUPLICATE = "duplicate"
#: A disturbance further ahead than the buffer holds.
AHEAD = "ahead"
#: Every reason, in the order diagnostics list them.
REASONS: tuple[str, ...] = (MALFORMED, UNSTAMPED, OFF_GRID, STALE, LATE, FUTURE, DUPLICATE,
                            AHEAD)

#: Publication times kept for the latency of late answers (real time), in samples.
_HISTORY = 16
#: Samples the latency percentiles are taken over (the most recent).
LATENCY_WINDOW = 1024

Pair = tuple[float, float]


@dataclass(frozen=True)
class LoopSettings:
    """The loop's configuration (the node's parameters of the same names).

    Attributes:
        mode: :data:`LOCKSTEP` or :data:`REALTIME`.
        lockstep_timeout: Wall s at sample ``k`` before stepping without its messages.
        lockstep_resend: Wall s between publications of sample ``k`` while waiting.
        watchdog_timeout: Wall s without a command before the safe voltages apply.
        safe_voltages: ``(V_mp, V_my)`` applied when commands stop, V.
        startup_timeout: Wall s to wait for the graph before sample 0 (0: none).
        buffer_samples: Disturbances held at most this many samples ahead (>= 1).
    """

    mode: str = LOCKSTEP
    lockstep_timeout: float = 1.0
    lockstep_resend: float = 0.1
    watchdog_timeout: float = 0.5
    safe_voltages: Pair = (0.0, 0.0)
    startup_timeout: float = 10.0
    buffer_samples: int = 1000

    def __post_init__(self) -> None:
        values: dict[str, Any] = {
            "mode": as_choice("mode", self.mode, MODES),
            "lockstep_timeout": as_float("lockstep_timeout", self.lockstep_timeout,
                                         positive=True, unit="s"),
            "lockstep_resend": as_float("lockstep_resend", self.lockstep_resend,
                                        positive=True, unit="s"),
            "watchdog_timeout": as_float("watchdog_timeout", self.watchdog_timeout,
                                         positive=True, unit="s"),
            "safe_voltages": as_pair("safe_voltages", self.safe_voltages),
            "startup_timeout": as_float("startup_timeout", self.startup_timeout,
                                        nonneg=True, unit="s"),
            "buffer_samples": as_int("buffer_samples", self.buffer_samples, minimum=1,
                                     strict=True),
        }
        for name, value in values.items():
            object.__setattr__(self, name, value)


@dataclass(frozen=True, slots=True)
class Sample:
    """What the simulator publishes for sample ``k``: ``clock`` and ``joint_states``.

    Attributes:
        k: Sample index.
        stamp_ns: ``t_k`` in ns.
        position: Measured ``[θ, ψ]``, rad (``HeliPlant.measure``, taken once per sample).
        velocity: True ``[θ̇, ψ̇]``, rad/s.
    """

    k: int
    stamp_ns: int
    position: Pair
    velocity: Pair


@dataclass
class LoopCounters:
    """What happened since the start, for the diagnostics."""

    #: Plant steps taken.
    steps: int = 0
    #: Lockstep samples stepped without their messages after ``lockstep_timeout``.
    timeouts: int = 0
    #: Lockstep publications of a sample again.
    resends: int = 0
    #: Real-time ticks without the command answering the last published sample.
    late: int = 0
    #: Times the watchdog expired.
    watchdog_activations: int = 0
    #: Well-formed ``motor_voltages`` received (applied or not).
    commands: int = 0
    #: Well-formed ``disturbance`` received (applied or not).
    disturbances: int = 0
    #: Dropped messages by ``(topic, reason)``.
    dropped: dict[tuple[str, str], int] = field(default_factory=dict)

    def drop(self, topic: str, reason: str) -> None:
        """Count one message of ``topic`` dropped for ``reason``."""
        key = (topic, reason)
        self.dropped[key] = self.dropped.get(key, 0) + 1

    @property
    def dropped_total(self) -> int:
        """Every dropped message."""
        return sum(self.dropped.values())


class SimLoop:
    """The step loop of ``docs/graph.md`` around ``plant`` (see the module docstring).

    Args:
        plant: The plant, at its initial state (``plant.k == 0``).
        settings: Mode, timeouts, safe voltages, buffer size.
        now: Wall time the loop is created, s (the start-up wait counts from it).

    Attributes (read them; the loop's methods change them):
        plant: The plant stepped.
        settings: The configuration in force (:meth:`reconfigure` replaces it).
        counters: What happened since the start (:class:`LoopCounters`).
        latency: State→command latency of the samples (:class:`LatencyStats`).
        started: Whether sample 0 has been published.
        k: The sample published last, the one waited for (0 before the start).
        stamp_ns: ``t_k`` in ns.
        sample: The :class:`Sample` published last (``None`` before the start).
        watchdog_active: Whether the safe voltages are held because commands stopped.
        applied_source: Where the last step's command came from: ``command`` (the one
            for its sample), ``held`` (an earlier one) or ``safe`` (the safe voltages).
        disturbance: The disturbance torques of the last step (held), N·m.
    """

    def __init__(self, plant: HeliPlant, settings: LoopSettings, now: float) -> None:
        if not isinstance(settings, LoopSettings):
            raise TypeError(f"settings: expected LoopSettings, got {type(settings).__name__}")
        self.plant = plant
        self.settings = settings
        self._lockstep = settings.mode == LOCKSTEP
        self._ts_ns = round(plant.config.Ts * 1e9)
        self.counters = LoopCounters()
        self.latency = LatencyStats(LATENCY_WINDOW)
        self._created = now
        self.started = False
        self.k = 0
        self.stamp_ns = 0
        self.sample: Sample | None = None
        self._published_at = now  # wall time of the first publication of sample k
        self._sent_at = now  # of the latest publication (resends included)
        # Publication time and whether answered, of the last samples (ring by k).
        self._history: list[list[Any]] = [[-1, 0.0, True] for _ in range(_HISTORY)]
        self._sent_k = -1  # the last sample whose publication time came from sent()
        self._command: Pair | None = None  # the command for t_k, once it came
        self._held: Pair | None = None  # the last command applied from a message; None: safe
        self._tau_buffer: dict[int, Pair] = {}  # disturbances by sample
        self.disturbance: Pair = (0.0, 0.0)  # the disturbance applied last (held)
        self._tau_k = -1  # the sample of the held disturbance's stamp
        self._last_command = now
        self.watchdog_active = False
        self.applied_source = "safe"

    # -- state ---------------------------------------------------------------------

    @property
    def ready(self) -> bool:
        """Lockstep: the command and the disturbance stamped ``t_k`` are both held."""
        return self._command is not None and self.k in self._tau_buffer

    @property
    def waiting_for(self) -> tuple[str, ...]:
        """The topics whose message for ``t_k`` has not come yet (lockstep; empty in
        real time and before the start)."""
        if not (self.started and self._lockstep):
            return ()
        missing = []
        if self._command is None:
            missing.append(COMMAND_TOPIC)
        if self.k not in self._tau_buffer:
            missing.append(DISTURBANCE_TOPIC)
        return tuple(missing)

    @property
    def applied(self) -> Pair:
        """The saturated voltages of the last step, V."""
        v0, v1 = self.plant.applied.tolist()
        return (v0, v1)

    def reconfigure(self, settings: LoopSettings) -> None:
        """Use ``settings`` from the next decision on; the mode cannot change.

        Raises:
            FieldError: ``mode`` differs.
        """
        if not isinstance(settings, LoopSettings):
            raise TypeError(f"settings: expected LoopSettings, got {type(settings).__name__}")
        if settings.mode != self.settings.mode:
            raise FieldError("mode", f"mode: cannot change while the loop runs (is "
                                     f"{self.settings.mode!r}, asked {settings.mode!r})",
                             settings.mode)
        self.settings = settings

    # -- start-up ------------------------------------------------------------------

    def may_start(self, now: float, subscribed: bool) -> bool:
        """Whether sample 0 may be published: once ``joint_states`` has a subscriber
        (``subscribed``) and, in lockstep, the disturbance stamped 0 is held, or
        ``startup_timeout`` s after the loop was created; never again once started."""
        if self.started:
            return False
        if now - self._created >= self.settings.startup_timeout:
            return True
        return subscribed and (not self._lockstep or 0 in self._tau_buffer)

    def start(self, now: float) -> Sample:
        """Publish sample 0: the sample to send. The watchdog counts from here.

        Raises:
            RuntimeError: already started.
        """
        if self.started:
            raise RuntimeError("the loop has already started")
        self.started = True
        self._last_command = now
        x = self.plant.state.tolist()
        return self._publish(x[2], x[3], now)

    # -- messages ------------------------------------------------------------------

    def _sample_of(self, stamp_ns: int | None) -> int | None:
        """The sample index of a stamp; ``None`` when it is off the sample grid."""
        if stamp_ns is None:
            return self.k
        j, rest = divmod(stamp_ns, self._ts_ns)
        return None if rest else j

    def offer_command(self, stamp_ns: int | None, values: ArrayLike, now: float) -> str | None:
        """A ``motor_voltages`` ``[V_mp, V_my]`` (V) stamped ``stamp_ns`` (``None``: no
        stamp) arrived at wall time ``now``: ``None`` when it is held as the command for
        ``t_k``, else the reason it is dropped (counted). Any command of two finite
        values resets the watchdog, whatever its stamp."""
        command = _finite_pair(values)
        if command is None:
            return self._drop(COMMAND_TOPIC, MALFORMED)
        self.counters.commands += 1
        self._last_command = now
        self.watchdog_active = False
        if stamp_ns is None and self._lockstep:
            return self._drop(COMMAND_TOPIC, UNSTAMPED)
        j = self._sample_of(stamp_ns)
        if j is None:
            return self._drop(COMMAND_TOPIC, OFF_GRID)
        k = self.k
        if j == k and self.started:
            if self._command is not None:
                return self._drop(COMMAND_TOPIC, DUPLICATE)
            self._command = command
            self._answered(j, now)
            return None
        if j > k or not self.started:
            return self._drop(COMMAND_TOPIC, FUTURE)
        if self._lockstep:
            return self._drop(COMMAND_TOPIC, STALE)
        self._answered(j, now)
        return self._drop(COMMAND_TOPIC, LATE)

    @property
    def held_disturbances(self) -> int:
        """Disturbances held for samples not stepped yet (at most ``buffer_samples + 1``)."""
        return len(self._tau_buffer)

    def offer_disturbance(self, stamp_ns: int | None, values: ArrayLike) -> str | None:
        """A well-formed ``disturbance`` ``[τ_p, τ_y]`` (N·m) stamped ``stamp_ns`` (``None``:
        no stamp) arrived: ``None`` when it is held for its sample, else the reason it is
        dropped (counted)."""
        tau = _finite_pair(values)
        if tau is None:
            return self._drop(DISTURBANCE_TOPIC, MALFORMED)
        self.counters.disturbances += 1
        if stamp_ns is None and self._lockstep:
            return self._drop(DISTURBANCE_TOPIC, UNSTAMPED)
        j = self._sample_of(stamp_ns)
        if j is None:
            return self._drop(DISTURBANCE_TOPIC, OFF_GRID)
        if j < (self.k if self._lockstep else self._tau_k + 1):
            return self._drop(DISTURBANCE_TOPIC, STALE)
        buffer = self._tau_buffer
        if j in buffer:
            return self._drop(DISTURBANCE_TOPIC, DUPLICATE)
        if j - self.k > self.settings.buffer_samples:
            return self._drop(DISTURBANCE_TOPIC, AHEAD)
        buffer[j] = tau
        return None

    def drop_malformed(self, topic: str) -> str:
        """Count a message of ``topic`` refused by the message checks; returns the
        reason (:data:`MALFORMED`)."""
        return self._drop(topic, MALFORMED)

    def _drop(self, topic: str, reason: str) -> str:
        self.counters.drop(topic, reason)
        return reason

    def sent(self, k: int, now: float) -> None:
        """Sample ``k``'s ``joint_states`` goes out at wall time ``now`` (a node calls this
        just before its first publication): its latency counts from here rather than from
        the ``now`` it was made at (the plant step and the ``clock`` publication come in
        between). Later calls for the same sample (resends) change nothing."""
        entry = self._history[k % _HISTORY]
        if entry[0] == k and k > self._sent_k:
            entry[1], self._sent_k = now, k

    def _answered(self, j: int, now: float) -> None:
        """Record the latency of the first answer to sample ``j`` (if still known)."""
        entry = self._history[j % _HISTORY]
        if entry[0] == j and not entry[2]:
            entry[2] = True
            self.latency.record(now - entry[1])

    # -- stepping ------------------------------------------------------------------

    def step(self, now: float) -> Sample:
        """Lockstep: step with the command and the disturbance stamped ``t_k`` (both
        held, :attr:`ready`) and publish sample ``k+1``: the sample to send.

        Raises:
            RuntimeError: not :attr:`ready`.
        """
        command = self._command
        tau = self._tau_buffer.pop(self.k, None)
        if command is None or tau is None:
            if tau is not None:
                self._tau_buffer[self.k] = tau
            raise RuntimeError(f"sample {self.k}: waiting for {', '.join(self.waiting_for)}")
        self.applied_source = "command"
        self._held = command
        return self._advance(command, tau, self.k, now)

    def poll(self, now: float) -> Sample | None:
        """Lockstep, on a wall-time timer: the sample to publish again (resend) or the
        new sample after a timeout; ``None`` when there is nothing to do (also before
        the start and in real time). Also runs the watchdog."""
        if not self.started or not self._lockstep:
            return None
        self._check_watchdog(now)
        if now - self._published_at >= self.settings.lockstep_timeout:
            self.counters.timeouts += 1
            tau = self._tau_buffer.pop(self.k, None)
            return self._advance(self._choose_command(), self.disturbance if tau is None else tau,
                                 self._tau_k if tau is None else self.k, now)
        if now - self._sent_at >= self.settings.lockstep_resend:
            self.counters.resends += 1
            self._sent_at = now
            return self.sample
        return None

    def tick(self, now: float) -> Sample | None:
        """Real time, every ``Ts`` of wall time: step with the command answering the last
        published sample, or count the tick late and apply the held one; then publish
        sample ``k+1``: the sample to send (``None`` before the start and in lockstep)."""
        if not self.started or self._lockstep:
            return None
        self._check_watchdog(now)
        if self._command is None:
            self.counters.late += 1
        command = self._choose_command()
        k = self.k
        buffer = self._tau_buffer
        tau, tau_k = self.disturbance, self._tau_k
        if buffer:
            due = [j for j in buffer if j <= k]
            if due:
                tau_k = max(due)
                tau = buffer[tau_k]
                for j in due:
                    del buffer[j]
        return self._advance(command, tau, tau_k, now)

    def _check_watchdog(self, now: float) -> None:
        if not self.watchdog_active and now - self._last_command >= self.settings.watchdog_timeout:
            self.watchdog_active = True
            self._held = None
            self.counters.watchdog_activations += 1

    def _choose_command(self) -> Pair:
        """The command for ``t_k`` if it came, else the held one, else the safe voltages
        (also once the watchdog has expired); sets :attr:`applied_source`."""
        if self._command is not None:
            self.applied_source = "command"
            self._held = self._command
            return self._command
        if self._held is not None and not self.watchdog_active:
            self.applied_source = "held"
            return self._held
        self.applied_source = "safe"
        return self.settings.safe_voltages

    def _advance(self, command: Pair, tau: Pair, tau_k: int, now: float) -> Sample:
        """Step the plant over ``[t_k, t_k+1)`` with ``command`` and ``tau`` held, then
        publish sample ``k+1``."""
        x = self.plant.step(command, tau).tolist()
        self.disturbance, self._tau_k = tau, tau_k
        self._command = None
        self.k += 1
        self.counters.steps += 1
        return self._publish(x[2], x[3], now)

    def _publish(self, rate_pitch: float, rate_yaw: float, now: float) -> Sample:
        k = self.k
        y = self.plant.measure().tolist()
        self.stamp_ns = stamp = k * self._ts_ns
        sample = Sample(k, stamp, (y[0], y[1]), (rate_pitch, rate_yaw))
        self.sample = sample
        self._published_at = self._sent_at = now
        entry = self._history[k % _HISTORY]
        entry[0], entry[1], entry[2] = k, now, False
        return sample


def _finite_pair(values: Any) -> Pair | None:
    """``values`` as two finite floats, or ``None`` (the node's message checks refuse
    such messages first; this keeps the loop from ever stepping on them)."""
    try:
        a, b = values.tolist() if type(values) is np.ndarray else values
        a = float(a)
        b = float(b)
    except (TypeError, ValueError):
        return None
    return (a, b) if math.isfinite(a) and math.isfinite(b) else None
