"""What a controller node does with each sample, without middleware: the answer rules of
``docs/graph.md`` around any :class:`heli_contract.controller.Controller`.

The node hands over checked messages (``joint_states`` as stamp, angles and rates;
``setpoint`` as stamp and angles) and publishes the :class:`Answer` it gets back:

- **lockstep**: ``joint_states(k)`` is answered once a ``setpoint`` stamped ``t_k`` or
  later is held; the setpoint in force is the newest one stamped at most ``t_k`` (the
  scenario publishes one for every sample, so it is the one stamped ``t_k``). Setpoints
  are held by stamp, at most ``setpoint_buffer`` of them (the oldest go first, counted).
  A state that cannot be answered yet waits; a newer state replaces it (counted
  ``superseded_states``: the simulator stepped without this answer).
- **realtime**: every state is answered at once with the newest setpoint received;
  before the first one, with the angles of the first state (the helicopter holds where
  it is).
- In both modes a repeated ``joint_states(k)`` gets the cached answer without a second
  step (``reanswers``), and a state older than the last answered one is dropped.

A dropped message is counted per topic with its reason; the next ``warn_samples``
answers carry that reason (:attr:`Answer.warning`), which the node publishes at WARN
level. Nothing here raises on a message.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from heli_contract.controller import Controller
from heli_contract.topics import JOINT_NAMES
from heli_contract.validation import as_choice

__all__ = ["COUNTERS", "MODES", "Answer", "ControllerLoop"]

FloatArray = NDArray[np.float64]

#: The loop modes (``docs/graph.md``).
MODES: tuple[str, ...] = ("lockstep", "realtime")

#: The node's counters, published in every diagnostics message after the controller's
#: keys (cumulative since the node started).
COUNTERS: tuple[str, ...] = (
    "answered", "reanswers", "superseded_states", "dropped_joint_states",
    "dropped_setpoint", "setpoint_overflow", "parameter_changes", "parameter_refusals",
)


class _Once:
    """A value made on first call, then kept; or discarded unmade."""

    __slots__ = ("_make", "_value")

    def __init__(self, make: Callable[[], dict[str, Any]]) -> None:
        self._make: Callable[[], dict[str, Any]] | None = make
        self._value: dict[str, Any] | None = None

    def __call__(self) -> dict[str, Any]:
        if self._make is not None:
            self._value, self._make = self._make(), None
        assert self._value is not None
        return self._value

    def discard(self) -> bool:
        """Never make the value (a call then raises ``RuntimeError``); whether it was
        still unmade."""
        if self._make is None or self._make is _discarded:
            return False
        self._make = _discarded
        return True


def _discarded() -> dict[str, Any]:
    raise RuntimeError("these diagnostics were discarded (Answer.discard_diagnostics)")


@dataclass(frozen=True)
class Answer:
    """The command answering one sample, and what to publish with it.

    Attributes:
        stamp_ns: ``t_k`` of the state answered, ns (the stamp of both messages).
        command: ``[V_mp, V_my]``, V.
        warning: Why this answer is published at WARN level (a message dropped within
            the last ``warn_samples`` answers), or ``""``.
        repeated: A cached answer sent again, without a step.
    """

    stamp_ns: int
    command: FloatArray
    warning: str
    repeated: bool
    _diagnostics: Callable[[], dict[str, Any]] = field(repr=False, compare=False)
    _discard: Callable[[], None] = field(repr=False, compare=False)

    @property
    def diagnostics(self) -> dict[str, Any]:
        """The controller's ``diagnostics.as_dict()`` of the step, then the node's keys:
        ``mode``, ``setpoint_<joint>`` (the setpoint used, rad), the :data:`COUNTERS` and
        ``last_drop`` (the last dropped message's reason), as they were when the answer
        was given. Made on first read, so that a node can publish the command before
        building them (the loop fixes the step's controller diagnostics before the
        controller steps again, while an answer of the step may still read them).

        Raises:
            RuntimeError: after :meth:`discard_diagnostics`.
        """
        return self._diagnostics()

    def discard_diagnostics(self) -> None:
        """Declare that this answer's diagnostics will not be read (no one subscribes to
        them): they are never made, and the controller's for the step are made only if
        another answer of it still needs them."""
        self._discard()


@dataclass(frozen=True)
class _State:
    stamp_ns: int
    measurement: FloatArray
    position: FloatArray


@dataclass
class _Step:
    """What the last step produced, kept for a repeated state."""

    stamp_ns: int
    command: FloatArray
    controller_diagnostics: _Once  # the controller's as_dict() of this step, made once
    setpoint: FloatArray
    readers: int = 0  # answers given of this step, less those discarded unread


class ControllerLoop:
    """Answers states with a controller's commands, in ``mode`` (:data:`MODES`).

    ``setpoint_buffer`` (setpoints held by stamp, lockstep) and ``warn_samples`` are
    plain attributes that may change between messages; ``on_drop(topic, reason)``, when
    set, is called for every dropped message (the node logs them).
    """

    def __init__(self, controller: Controller, mode: str, *, setpoint_buffer: int = 1000,
                 warn_samples: int = 100) -> None:
        self.controller = controller
        self.mode = as_choice("mode", mode, MODES)
        self.setpoint_buffer = setpoint_buffer
        self.warn_samples = warn_samples
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self.last_drop = ""
        self.on_drop: Callable[[str, str], None] | None = None
        self._warn_left = 0
        self._stamps: list[int] = []                 # held setpoint stamps, ascending
        self._setpoints: dict[int, FloatArray] = {}  # stamp -> setpoint (lockstep)
        self._latest: FloatArray | None = None       # newest setpoint received (realtime)
        self._hold: FloatArray | None = None         # realtime, before any setpoint
        self._pending: _State | None = None
        self._last: _Step | None = None

    # ------------------------------------------------------------------ input
    def on_setpoint(self, stamp_ns: int, position: FloatArray) -> Answer | None:
        """A checked ``setpoint``; the answer to a waiting state it completes, if any."""
        if self.mode == "realtime":
            self._latest = position
            return None
        if stamp_ns not in self._setpoints:
            bisect.insort(self._stamps, stamp_ns)
        self._setpoints[stamp_ns] = position
        while len(self._stamps) > max(1, self.setpoint_buffer):
            del self._setpoints[self._stamps.pop(0)]
            self.counters["setpoint_overflow"] += 1
        return self._answer_pending()

    def on_state(self, stamp_ns: int, position: FloatArray,
                 velocity: FloatArray) -> Answer | None:
        """A checked ``joint_states`` (angles, rad; rates, rad/s); its answer when it can
        be given now."""
        last = self._last
        if last is not None and stamp_ns == last.stamp_ns:
            self.counters["reanswers"] += 1
            return self._publish(last, repeated=True)
        if last is not None and stamp_ns < last.stamp_ns:
            self.dropped("joint_states", f"header.stamp: {stamp_ns} ns is older than the "
                         f"sample answered last ({last.stamp_ns} ns)")
            return None
        measurement = (np.concatenate([position, velocity])
                       if self.controller.measurement == "state" else position)
        state = _State(stamp_ns, measurement, position)
        if self.mode == "realtime":
            if self._hold is None:
                self._hold = position
            setpoint = self._latest if self._latest is not None else self._hold
            return self._step(state, setpoint)
        pending = self._pending
        if pending is not None and stamp_ns < pending.stamp_ns:
            self.dropped("joint_states", f"header.stamp: {stamp_ns} ns is older than the "
                         f"state waiting for its setpoint ({pending.stamp_ns} ns)")
            return None
        if pending is not None and stamp_ns > pending.stamp_ns:
            self.counters["superseded_states"] += 1
        self._pending = state
        return self._answer_pending()

    def reconfigure(self, **changes: Any) -> None:
        """``controller.reconfigure(**changes)``, the last step's diagnostics fixed first
        (a repeated answer still reports the step as it was)."""
        self._fix_last_diagnostics(always=True)  # a repeated answer may come after
        self.controller.reconfigure(**changes)

    def dropped(self, topic: str, reason: str) -> None:
        """Count a message of ``topic`` (``joint_states`` or ``setpoint``) dropped for
        ``reason``; the next ``warn_samples`` answers warn."""
        self.counters[f"dropped_{topic}"] += 1
        self.last_drop = f"{topic}: {reason}"
        self._warn_left = self.warn_samples
        if self.on_drop is not None:
            self.on_drop(topic, reason)

    # ------------------------------------------------------------------ answering
    def _answer_pending(self) -> Answer | None:
        state = self._pending
        if state is None or not self._stamps or self._stamps[-1] < state.stamp_ns:
            return None
        # the newest setpoint stamped at most t_k; the earliest held if every one is later
        # (a controller that joined a running loop)
        index = max(bisect.bisect_right(self._stamps, state.stamp_ns) - 1, 0)
        setpoint = self._setpoints[self._stamps[index]]
        for stamp in self._stamps[:index]:  # no later sample needs them
            del self._setpoints[stamp]
        del self._stamps[:index]
        self._pending = None
        return self._step(state, setpoint)

    def _fix_last_diagnostics(self, *, always: bool = False) -> None:
        """Make the last step's controller diagnostics now, before the controller moves on
        (its ``diagnostics`` describe its latest step and configuration only): if an
        answer of the step may still read them, or ``always``."""
        last = self._last
        if last is not None and (always or last.readers > 0):
            last.controller_diagnostics()

    def _step(self, state: _State, setpoint: FloatArray) -> Answer | None:
        self._fix_last_diagnostics()
        controller = self.controller
        try:
            command = np.asarray(controller.step(state.measurement, setpoint), float)
        except ValueError as err:  # the controller's own check of its input
            self.dropped("joint_states", f"the controller refused it: {err}")
            return None
        self.counters["answered"] += 1
        self._last = _Step(state.stamp_ns, command,
                           _Once(lambda: dict(controller.diagnostics.as_dict())), setpoint)
        return self._publish(self._last, repeated=False)

    def _publish(self, step: _Step, *, repeated: bool) -> Answer:
        mode, counters, last_drop = self.mode, self.counters.copy(), self.last_drop
        warning = last_drop if self._warn_left > 0 else ""
        self._warn_left = max(self._warn_left - 1, 0)
        of_controller = step.controller_diagnostics

        def diagnostics() -> dict[str, Any]:
            out = dict(of_controller())
            out["mode"] = mode
            for name, value in zip(JOINT_NAMES, step.setpoint, strict=True):
                out[f"setpoint_{name}"] = float(value)
            out.update(counters)
            out["last_drop"] = last_drop
            return out

        once = _Once(diagnostics)

        def discard() -> None:
            if once.discard():
                step.readers -= 1
        step.readers += 1
        return Answer(step.stamp_ns, step.command.copy(), warning, repeated, once, discard)
