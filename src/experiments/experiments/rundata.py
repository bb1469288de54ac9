"""The signals of one closed-loop run, as arrays: what a bag holds, in the analysis' shape.

A :class:`RunData` is what :mod:`experiments.bag` reads out of a rosbag2 directory and
what :mod:`experiments.runner` records in memory before writing one. Metrics and figures
take a :class:`RunData` and never care how it was made.

Time is kept as integer nanoseconds of sim time (the bags' stamps), so a metric window
selects samples exactly, with no floating-point rounding at its ends. A run's time is
counted from its first ``joint_states`` stamp (0 in the bags this package writes; a bag
stamped with wall-clock time is analysed on the same footing).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["RunData"]


@dataclass
class RunData:
    """Signals of one run (SI units, radians).

    Attributes:
        stamps_ns: ``(N+1,)`` int64, sim time of each ``joint_states`` sample ``t_k``.
        position: ``(N+1, 2)`` measured ``[θ, ψ]``, rad.
        velocity: ``(N+1, 2)`` ``[θ̇, ψ̇]``, rad/s.
        setpoint: ``(N+1, 2)`` ``[θ_ref, ψ_ref]`` in force at ``t_k`` (held between messages), rad.
        disturbance: ``(N+1, 2)`` ``[τ_pitch, τ_yaw]`` in force at ``t_k``, N·m.
        command_stamps_ns: ``(M,)`` int64, stamps of the ``motor_voltages`` messages.
        command: ``(M, 2)`` ``[V_mp, V_my]`` sent at each stamp (applied until the next), V.
        requested: ``(M, 2)`` the controller's requested voltages before any clipping
            (from ``diagnostics``; NaN where a bag has no such value), V.
        solve_time_s: ``(M,)`` controller solve time per step, s (NaN where unknown).
        name: The run's name (the bag directory's name).
        info: Free-form extra data, e.g. the parsed ``run.yaml``.
    """

    stamps_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    setpoint: np.ndarray
    disturbance: np.ndarray
    command_stamps_ns: np.ndarray
    command: np.ndarray
    requested: np.ndarray
    solve_time_s: np.ndarray
    name: str = "run"
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.stamps_ns.shape[0]
        m = self.command_stamps_ns.shape[0]
        for label, arr, rows in (
            ("position", self.position, n), ("velocity", self.velocity, n),
            ("setpoint", self.setpoint, n), ("disturbance", self.disturbance, n),
            ("command", self.command, m), ("requested", self.requested, m),
        ):
            if arr.shape != (rows, 2):
                raise ValueError(f"{label}: expected shape ({rows}, 2), got {arr.shape}")
        if self.solve_time_s.shape != (m,):
            raise ValueError(f"solve_time_s: expected shape ({m},), got {self.solve_time_s.shape}")
        if n < 2:
            raise ValueError(f"joint_states: need at least 2 samples, got {n}")
        if np.any(np.diff(self.stamps_ns) <= 0):
            raise ValueError("joint_states: stamps must be strictly increasing")

    @property
    def origin_ns(self) -> int:
        """The run's time origin: the first ``joint_states`` stamp, ns (0 for our bags)."""
        return int(self.stamps_ns[0])

    @property
    def rel_stamps_ns(self) -> np.ndarray:
        """``joint_states`` stamps from the run's origin, ns."""
        return self.stamps_ns - self.origin_ns

    @property
    def rel_command_stamps_ns(self) -> np.ndarray:
        """``motor_voltages`` stamps from the run's origin, ns."""
        return self.command_stamps_ns - self.origin_ns

    @property
    def t(self) -> np.ndarray:
        """Sample times of ``joint_states`` from the run's origin, s (the run's time)."""
        return self.rel_stamps_ns * 1e-9

    @property
    def command_t(self) -> np.ndarray:
        """Stamps of ``motor_voltages`` from the run's origin, s."""
        return self.rel_command_stamps_ns * 1e-9

    @property
    def Ts(self) -> float:
        """Sampling time, s: the median spacing of ``joint_states`` stamps."""
        return float(np.median(np.diff(self.stamps_ns))) * 1e-9

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``r - y`` per axis, rad, shape ``(N+1, 2)``."""
        return self.setpoint - self.position

    @property
    def duration(self) -> float:
        """Time from the first to the last ``joint_states`` stamp, s."""
        return float(self.stamps_ns[-1] - self.stamps_ns[0]) * 1e-9
