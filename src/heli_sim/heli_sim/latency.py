"""Per-sample latencies with bounded memory: all-time count, mean and maximum, and
percentiles over the most recent samples.

The simulator records, for every sample ``k``, the wall time from publishing
``joint_states(k)`` to receiving ``motor_voltages(k)`` (``docs/graph.md``, "Real time");
its diagnostics report them through :meth:`LatencyStats.summary`. Memory is one ring of
``window`` floats however long the run.
"""

from __future__ import annotations

import math
from array import array

import numpy as np

__all__ = ["LatencyStats"]


class LatencyStats:
    """Latencies in seconds: count, mean and max over all, p50/p99 over the last
    ``window`` recorded.

    Args:
        window: How many of the most recent latencies the percentiles are taken over
            (>= 1).
    """

    def __init__(self, window: int = 1024) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"window: expected an integer >= 1, got {window!r}")
        self._ring = array("d", bytes(8 * window))
        self._window = window
        self._count = 0
        self._sum = 0.0
        self._max = -math.inf

    @property
    def count(self) -> int:
        """Latencies recorded since the start."""
        return self._count

    @property
    def window(self) -> int:
        """Size of the percentile window."""
        return self._window

    @property
    def max(self) -> float:
        """The largest latency recorded (NaN before the first)."""
        return self._max if self._count else math.nan

    @property
    def mean(self) -> float:
        """The mean of every latency recorded (NaN before the first)."""
        return self._sum / self._count if self._count else math.nan

    def record(self, seconds: float) -> None:
        """Add one latency (s)."""
        self._ring[self._count % self._window] = seconds
        self._count += 1
        self._sum += seconds
        if seconds > self._max:
            self._max = seconds

    def recent(self) -> np.ndarray:
        """The latencies of the window, oldest first (a copy)."""
        ring = np.frombuffer(self._ring, dtype=np.float64)
        n = min(self._count, self._window)
        start = self._count % self._window if self._count > self._window else 0
        return np.roll(ring, -start)[:n].copy()

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0..100, linear interpolation) over the window; NaN
        before the first latency."""
        values = self.recent()
        return float(np.percentile(values, q)) if values.size else math.nan

    def summary(self) -> dict[str, float | int]:
        """``latency_count``, ``latency_p50_s``, ``latency_p99_s`` (over the window),
        ``latency_mean_s`` and ``latency_max_s`` (over all)."""
        values = self.recent()
        p50, p99 = (np.percentile(values, [50.0, 99.0]).tolist() if values.size
                    else (math.nan, math.nan))
        return {"latency_count": self._count, "latency_p50_s": p50, "latency_p99_s": p99,
                "latency_mean_s": self.mean, "latency_max_s": self.max}
