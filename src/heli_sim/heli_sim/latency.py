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
    """Latencies in seconds: count, sum and max over all, p50/p99 over the last
    ``window`` recorded.

    Args:
        window: How many of the most recent latencies the percentiles are taken over
            (>= 1).

    Attributes:
        count: Latencies recorded since the start.
        total_s: Their sum, s.
        max_s: The largest, s (NaN before the first).
        window: The size of the percentile window.
    """

    def __init__(self, window: int = 1024) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"window: expected an integer >= 1, got {window!r}")
        self._ring = array("d", bytes(8 * window))
        self.window = window
        self.count = 0
        self.total_s = 0.0
        self.max_s = math.nan

    def record(self, seconds: float) -> None:
        """Add one latency (s)."""
        self._ring[self.count % self.window] = seconds
        if self.count == 0 or seconds > self.max_s:
            self.max_s = seconds
        self.count += 1
        self.total_s += seconds

    def recent(self) -> np.ndarray:
        """The latencies of the window, oldest first (a copy)."""
        ring = np.frombuffer(self._ring, dtype=np.float64)
        n = min(self.count, self.window)
        start = self.count % self.window if self.count > self.window else 0
        return np.roll(ring, -start)[:n].copy()

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0..100, linear interpolation) over the window; NaN
        before the first latency."""
        values = self.recent()
        return float(np.percentile(values, q)) if values.size else math.nan

    def summary(self) -> dict[str, float | int]:
        """``latency_count``, ``latency_p50_s``, ``latency_p99_s`` (over the window),
        ``latency_mean_s`` and ``latency_max_s`` (over all); NaN where there is none."""
        values = self.recent()
        p50, p99 = (np.percentile(values, [50.0, 99.0]).tolist() if values.size
                    else (math.nan, math.nan))
        mean = self.total_s / self.count if self.count else math.nan
        return {"latency_count": self.count, "latency_p50_s": p50, "latency_p99_s": p99,
                "latency_mean_s": mean, "latency_max_s": self.max_s}
