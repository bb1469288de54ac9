"""Progress of a pipeline on stderr: one updating status line on a terminal, one line per
run otherwise, nothing with ``--quiet``.

Runs report the samples they have stepped through :class:`StepCounts` (shared memory, so
forked workers report too); :class:`Reporter` turns them into a status line with the sim
time done, the real-time factor (sim time over wall time since the runs started, summed
over parallel workers) and the time left at that rate.
"""

from __future__ import annotations

import multiprocessing.sharedctypes
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, TextIO

__all__ = ["Reporter", "StepCounts", "count_steps", "format_duration", "reporter_for"]

#: Least time between two refreshes of the status line, s.
REFRESH_S = 0.2
#: A run publishes its step count every this many steps.
PUBLISH_EVERY = 128


def format_duration(seconds: float) -> str:
    """``seconds`` for a reader: ``8.3 s``, ``42 s``, ``3 min 05 s``, ``1 h 02 min``."""
    if seconds != seconds or seconds == float("inf"):
        return "?"
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class StepCounts:
    """Samples stepped so far by each run of a pipeline, in memory that forked workers
    share with the parent (one ``int64`` per run)."""

    def __init__(self, totals: Sequence[int], Ts: Sequence[float]) -> None:
        self.totals = list(totals)
        self.Ts = list(Ts)
        self._done = multiprocessing.sharedctypes.RawArray("q", len(self.totals))

    def set(self, index: int, steps: int) -> None:
        self._done[index] = steps

    def finish(self, index: int) -> None:
        self._done[index] = self.totals[index]

    def sim_done_s(self) -> float:
        return sum(d * ts for d, ts in zip(self._done, self.Ts, strict=True))

    def sim_total_s(self) -> float:
        return sum(n * ts for n, ts in zip(self.totals, self.Ts, strict=True))


def count_steps(plant: Any, counts: StepCounts, index: int,
                tick: Callable[[], None] | None = None) -> None:
    """Have ``plant.step`` publish run ``index``'s step count to ``counts`` every
    :data:`PUBLISH_EVERY` steps (and call ``tick``, in the process that draws the status).

    The runner steps the plant once per sample, so its calls are the run's progress; the
    wrapper costs one counter increment per step.
    """
    step = plant.step
    done = 0

    def counted_step(*args: Any, **kwargs: Any) -> Any:
        nonlocal done
        done += 1
        if done % PUBLISH_EVERY == 0:
            counts.set(index, done)
            if tick is not None:
                tick()
        return step(*args, **kwargs)

    plant.step = counted_step


class Reporter:
    """Where a pipeline's progress goes.

    ``line(text)``: a line that stays (one per run, the final summary). ``status(text)``
    and ``tick()``: the updating line, drawn only when ``live`` (a terminal), at most every
    :data:`REFRESH_S`, cleared before a lasting line and at the end. ``quiet`` drops
    everything.
    """

    def __init__(self, stream: TextIO | None = None, *, live: bool = False,
                 quiet: bool = False) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.live = live and not quiet
        self.quiet = quiet
        self.counts: StepCounts | None = None
        self.runs_done = 0
        self.runs_total = 0
        self._started = 0.0
        self._shown = ""
        self._last = 0.0

    def line(self, text: str) -> None:
        """Print ``text`` as a lasting line (the status line, if any, stays below it)."""
        if self.quiet:
            return
        self._clear()
        print(text, file=self.stream, flush=True)
        if self.live and self.counts is not None:
            self._shown = self._fit(self.runs_text())
        self._redraw()

    def start_runs(self, counts: StepCounts) -> None:
        """Runs begin: the status line follows ``counts`` from now on."""
        self.counts = counts
        self.runs_total = len(counts.totals)
        self.runs_done = 0
        self._started = time.perf_counter()
        self.tick(force=True)

    def run_finished(self, index: int) -> None:
        """Run ``index`` is done (shown with the next line or tick)."""
        if self.counts is not None:
            self.counts.finish(index)
        self.runs_done += 1

    def runs_text(self) -> str:
        """The status of the runs: ``[3/8 runs] sim 45.0 of 155 s (29 %), 320x real time,
        ETA 0.5 s``."""
        assert self.counts is not None
        done, total = self.counts.sim_done_s(), self.counts.sim_total_s()
        wall = time.perf_counter() - self._started
        text = (f"[{self.runs_done}/{self.runs_total} runs] sim {done:.1f} of {total:g} s"
                f" ({100.0 * done / total if total else 100.0:.0f} %)")
        if done > 0 and wall > 0:
            rate = done / wall
            text += (f", {rate:.0f}x real time, ETA {format_duration((total - done) / rate)}")
        return text

    def tick(self, force: bool = False) -> None:
        """Redraw the runs' status line if it is due."""
        if self.live and self.counts is not None:
            self.status(self.runs_text(), force=force)

    def end_runs(self) -> None:
        self.counts = None
        self.status("", force=True)

    def status(self, text: str, *, force: bool = True) -> None:
        """Show ``text`` as the updating line (``""`` clears it)."""
        if not self.live:
            return
        now = time.perf_counter()
        if not force and now - self._last < REFRESH_S:
            return
        self._last = now
        self._clear()
        self._shown = self._fit(text)
        self._redraw()

    def close(self) -> None:
        self.status("")

    def _fit(self, text: str) -> str:
        """``text`` cut to the terminal's width (a wrapped line could not be redrawn); as it
        is where the width is not known."""
        try:
            width = os.get_terminal_size(self.stream.fileno()).columns - 1
        except (AttributeError, OSError, ValueError):
            return text
        if width < 10:  # a terminal that does not say
            return text
        return text if len(text) <= width else text[:width - 1] + "…"

    def _clear(self) -> None:
        if self.live and self._shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def _redraw(self) -> None:
        if self.live and self._shown:
            self.stream.write(self._shown)
            self.stream.flush()


def reporter_for(stream: TextIO | None = None, *, quiet: bool = False) -> Reporter:
    """The reporter of a command: live on a terminal, lines otherwise, silent if ``quiet``."""
    stream = stream if stream is not None else sys.stderr
    try:
        live = stream.isatty()
    except (AttributeError, ValueError):
        live = False
    return Reporter(stream, live=live, quiet=quiet)
