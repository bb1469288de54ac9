"""Per-sample latencies with bounded memory: all-time count, mean, maximum and
percentiles, and percentiles over the most recent samples.

The simulator records, for every sample ``k``, the wall time from publishing
``joint_states(k)`` to receiving ``motor_voltages(k)`` (``docs/graph.md``, "Real time");
its diagnostics report them through :meth:`LatencyStats.summary`. Memory is one ring of
``window`` floats and one histogram of :data:`RUN_BINS` counts however long the run.

The whole run's percentiles come from a histogram with logarithmic bins: bin ``i``
holds the latencies in ``(RUN_LOW_S * RUN_RATIO**(i-1), RUN_LOW_S * RUN_RATIO**i]``
(bin 0 everything up to :data:`RUN_LOW_S`, the last everything above
``RUN_LOW_S * RUN_RATIO**(RUN_BINS-2)``). A percentile is the upper edge of the bin that
holds its rank, at most the largest latency recorded: never below the exact value, and
above it by at most the ratio (0.1 %), or :data:`RUN_LOW_S` for values up to it.
"""

from __future__ import annotations

import math
from array import array

import numpy as np

__all__ = ["RUN_BINS", "RUN_LOW_S", "RUN_RATIO", "LatencyStats", "RunHistogram"]

#: The upper edge of the histogram's first bin, s.
RUN_LOW_S = 1e-6
#: The ratio of one bin's upper edge to the previous one's (the percentiles' resolution).
RUN_RATIO = 1.001
#: Bins of the histogram: from :data:`RUN_LOW_S` to beyond 100 s.
RUN_BINS = math.ceil(math.log(1e8) / math.log(RUN_RATIO)) + 2
_LOG_RATIO = math.log(RUN_RATIO)


class RunHistogram:
    """Counts of latencies in logarithmic bins (module docstring): percentiles of a whole
    run to 0.1 % in constant memory."""

    def __init__(self) -> None:
        self._counts = array("q", bytes(8 * RUN_BINS))
        self.count = 0
        self.max_s = math.nan

    @staticmethod
    def bin_of(seconds: float) -> int:
        """The bin that holds a latency of ``seconds``."""
        if not seconds > RUN_LOW_S:  # NaN and up to RUN_LOW_S: the first bin
            return 0
        i = math.ceil(math.log(seconds / RUN_LOW_S) / _LOG_RATIO)
        return min(max(i, 1), RUN_BINS - 1)

    @staticmethod
    def upper_edge(i: int) -> float:
        """The upper edge of bin ``i``, s (infinite for the last)."""
        return math.inf if i >= RUN_BINS - 1 else RUN_LOW_S * RUN_RATIO ** i

    def record(self, seconds: float) -> None:
        """Count one latency (s)."""
        self._counts[self.bin_of(seconds)] += 1
        if self.count == 0 or seconds > self.max_s:
            self.max_s = seconds
        self.count += 1

    def percentiles(self, qs: list[float]) -> list[float]:
        """The ``q``-th percentiles (0..100) of every latency recorded: for each, the
        upper edge of the bin holding the ``ceil(q/100 * count)``-th smallest (at least
        the first), at most :attr:`max_s`; NaN before the first latency."""
        if self.count == 0:
            return [math.nan for _ in qs]
        cumulative = np.cumsum(np.frombuffer(self._counts, dtype=np.int64))
        out = []
        for q in qs:
            if not 0.0 <= q <= 100.0:
                raise ValueError(f"percentile: expected 0..100, got {q!r}")
            rank = max(1, math.ceil(q / 100.0 * self.count))
            i = int(np.searchsorted(cumulative, rank))
            out.append(min(self.upper_edge(i), self.max_s))
        return out


class LatencyStats:
    """Latencies in seconds: count, sum, max and p50/p99 over all (:class:`RunHistogram`),
    p50/p99 over the last ``window`` recorded.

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
        self.total_s = 0.0
        #: Every latency recorded, binned: the whole run's percentiles, count and max.
        self.run = RunHistogram()

    @property
    def count(self) -> int:
        return self.run.count

    @property
    def max_s(self) -> float:
        return self.run.max_s

    def record(self, seconds: float) -> None:
        """Add one latency (s)."""
        self._ring[self.run.count % self.window] = seconds
        self.run.record(seconds)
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
        ``latency_mean_s``, ``latency_max_s``, ``latency_run_p50_s`` and
        ``latency_run_p99_s`` (over all); NaN where there is none."""
        values = self.recent()
        p50, p99 = (np.percentile(values, [50.0, 99.0]).tolist() if values.size
                    else (math.nan, math.nan))
        mean = self.total_s / self.count if self.count else math.nan
        run_p50, run_p99 = self.run.percentiles([50.0, 99.0])
        return {"latency_count": self.count, "latency_p50_s": p50, "latency_p99_s": p99,
                "latency_mean_s": mean, "latency_max_s": self.max_s,
                "latency_run_p50_s": run_p50, "latency_run_p99_s": run_p99}
