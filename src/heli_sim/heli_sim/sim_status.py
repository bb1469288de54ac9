"""The simulator's own diagnostics: the step loop's state and counters as one
``DiagnosticStatus`` (as plain data, :class:`heli_contract.diagnostics.StatusFields`).

:func:`status_values` gives the key/value pairs (mode, the sample waited for, counters,
dropped messages by topic and reason, the voltages and torques of the last step, the
watchdog, the state→command latency); :class:`StatusReporter` makes the status of each
report: level WARN when, since the previous report, a lockstep timeout, a late tick, a
dropped message or a watchdog expiry happened, or while the watchdog holds the safe
voltages (``docs/graph.md``, "Faults and bad input"), else OK; the message says what.
"""

from __future__ import annotations

from heli_contract.diagnostics import (
    HARDWARE_ID,
    LEVEL_OK,
    LEVEL_WARN,
    StatusFields,
    value_text,
)
from heli_sim.sim_loop import REASONS, SimLoop

__all__ = ["StatusReporter", "status_values"]


def status_values(loop: SimLoop) -> dict[str, object]:
    """The simulator's diagnostics keys and values (SI units, as the key names say)."""
    c = loop.counters
    applied = loop.applied
    tau = loop.disturbance
    values: dict[str, object] = {
        "mode": loop.settings.mode,
        "started": loop.started,
        "sample": loop.k,
        "sim_time_s": loop.stamp_ns * 1e-9,
        "waiting_for": " ".join(loop.waiting_for),
        "steps": c.steps,
        "timeouts": c.timeouts,
        "resends": c.resends,
        "late": c.late,
        "commands": c.commands,
        "disturbances": c.disturbances,
        "dropped": c.dropped_total,
    }
    for (topic, reason) in sorted(c.dropped, key=lambda tr: (tr[0], REASONS.index(tr[1]))):
        values[f"dropped.{topic}.{reason}"] = c.dropped[(topic, reason)]
    values.update({
        "watchdog_active": loop.watchdog_active,
        "watchdog_activations": c.watchdog_activations,
        "applied_source": loop.applied_source,
        "applied_v_mp": applied[0],
        "applied_v_my": applied[1],
        "tau_pitch": tau[0],
        "tau_yaw": tau[1],
    })
    values.update(loop.latency.summary())
    return values


class StatusReporter:
    """The simulator's ``DiagnosticStatus`` at each report, WARN on what happened since
    the previous one.

    Args:
        node: The status ``name`` (the node's name, so that receivers tell the
            simulator's status from a controller's on the shared ``diagnostics``).
    """

    _WATCHED = ("timeouts", "late", "dropped", "watchdog_activations")

    def __init__(self, node: str) -> None:
        self._node = node
        self._previous = dict.fromkeys(self._WATCHED, 0)

    def report(self, loop: SimLoop) -> StatusFields:
        """The status of ``loop`` now; remembers the counters for the next report."""
        values = status_values(loop)
        news = []
        for key in self._WATCHED:
            now = int(values[key])  # type: ignore[call-overload]
            if now > self._previous[key]:
                news.append(f"{now - self._previous[key]} {key.replace('_', ' ')}")
            self._previous[key] = now
        if loop.watchdog_active:
            news.append("watchdog: safe voltages applied")
        message = "; ".join(news) if news else "ok"
        return StatusFields(
            level=LEVEL_WARN if news else LEVEL_OK,
            name=self._node,
            message=message,
            hardware_id=HARDWARE_ID,
            values=tuple((key, value_text(value)) for key, value in values.items()),
        )
