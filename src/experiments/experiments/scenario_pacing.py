"""When a scenario node publishes each sample, and when it sets scheduled parameters.

Pure bookkeeping of ``docs/graph.md`` (no clock, no middleware): the scenario node feeds
a :class:`ScenarioPacer` what it sees -- the sim time's sample on ``clock``, the last
sample the controller has answered (its ``diagnostics`` stamps), the replies to its
parameter changes -- and asks it which samples to publish now and which change to
request.

- **Lockstep**: samples are published up to ``lookahead`` ahead of the clock's sample
  (``0..lookahead`` before the first clock). A change at sample ``k`` stops the
  publishing at ``k-1``; the change is requested once the controller has answered
  ``k-1`` (at once for ``k = 0``), and sample ``k`` is published once it is applied.
- **Real time**: each sample is published when the clock reaches it; a change is
  requested when the clock reaches its sample, and publishing goes on meanwhile.

The scenario is over when every sample ``0..N`` is published, the clock has reached
``t_N`` and no change awaits its reply.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["MODES", "ScenarioPacer"]

#: Modes of the graph's loop (``docs/graph.md``).
MODES: tuple[str, ...] = ("lockstep", "realtime")


class ScenarioPacer:
    """The publishing schedule of one scenario run.

    Args:
        n_steps: ``N``: samples ``0..N`` are published.
        changes: The samples at which a parameter change takes effect.
        lookahead: Lockstep: how many samples ahead of the clock to publish (>= 0).
        mode: ``"lockstep"`` or ``"realtime"``.
    """

    def __init__(self, n_steps: int, changes: Iterable[int], lookahead: int,
                 mode: str = "lockstep") -> None:
        if mode not in MODES:
            raise ValueError(f"mode: must be one of {', '.join(MODES)}, got {mode!r}")
        if not isinstance(lookahead, int) or isinstance(lookahead, bool) or lookahead < 0:
            raise ValueError(f"lookahead: must be an integer >= 0, got {lookahead!r}")
        self.n_steps = int(n_steps)
        self.mode = mode
        self.lookahead = lookahead
        self._pending = sorted(k for k in set(changes) if 0 <= k <= self.n_steps)
        #: Next sample to publish.
        self.next_k = 0
        #: Latest sample seen on ``clock`` (``None`` before the first).
        self.clock_k: int | None = None
        #: Latest sample the controller has answered (``None`` before the first answer).
        self.answered_k: int | None = None
        #: The change requested and not yet applied (its sample), if any.
        self.in_flight: int | None = None
        self._applied: list[int] = []

    @property
    def lockstep(self) -> bool:
        return self.mode == "lockstep"

    @property
    def applied(self) -> tuple[int, ...]:
        """The samples whose change has been applied, in order."""
        return tuple(self._applied)

    def on_clock(self, k: int) -> None:
        """The clock has reached sample ``k`` (an older sample changes nothing)."""
        if self.clock_k is None or k > self.clock_k:
            self.clock_k = k

    def on_answer(self, k: int) -> None:
        """The controller has answered sample ``k``."""
        if self.answered_k is None or k > self.answered_k:
            self.answered_k = k

    def limit(self) -> int:
        """The last sample that may be published now (``-1``: none)."""
        if self.lockstep:
            ahead = (self.clock_k or 0) + self.lookahead
        else:
            ahead = -1 if self.clock_k is None else self.clock_k
        return min(ahead, self.n_steps)

    def _blocked_at(self, k: int) -> bool:
        """Lockstep: sample ``k`` waits for its change to be applied."""
        return self.lockstep and bool(self._pending) and self._pending[0] == k

    def to_publish(self) -> list[int]:
        """The samples to publish now, in order (and counted as published)."""
        out = []
        last = self.limit()
        while self.next_k <= last and not self._blocked_at(self.next_k):
            out.append(self.next_k)
            self.next_k += 1
        return out

    def change_due(self) -> int | None:
        """The sample whose change is to be requested now, if any (``None`` while one is
        in flight). Lockstep: once publishing has stopped before it and the controller
        has answered the sample before it. Real time: once the clock has reached it."""
        if self.in_flight is not None or not self._pending:
            return None
        k = self._pending[0]
        if self.lockstep:
            if self.next_k != k:
                return None
            if k > 0 and (self.answered_k is None or self.answered_k < k - 1):
                return None
            return k
        if self.clock_k is not None and self.clock_k >= k:
            return k
        return None

    def requested(self, k: int) -> None:
        """The change of sample ``k`` (from :meth:`change_due`) has been requested."""
        if self.in_flight is not None or not self._pending or self._pending[0] != k:
            raise ValueError(f"k: the change of sample {k} is not the one due")
        self.in_flight = k

    def applied_change(self, k: int) -> None:
        """The change of sample ``k`` has been applied (its reply came back)."""
        if self.in_flight != k:
            raise ValueError(f"k: the change of sample {k} is not in flight")
        self.in_flight = None
        self._pending.pop(0)
        self._applied.append(k)

    def waiting_for_answer(self) -> int | None:
        """Lockstep: the sample whose answer is awaited before the next change, if the
        publishing is stopped for it."""
        if not self.lockstep or self.in_flight is not None or not self._pending:
            return None
        k = self._pending[0]
        if self.next_k == k and k > 0 and (self.answered_k is None
                                           or self.answered_k < k - 1):
            return k - 1
        return None

    def resend_window(self) -> range:
        """The samples already published that a newly matched subscriber still needs
        (from the clock's sample on): lockstep only, else empty."""
        if not self.lockstep:
            return range(0)
        return range(min(self.clock_k or 0, self.next_k), self.next_k)

    @property
    def finished(self) -> bool:
        """Every sample published, the clock at ``t_N``, no change awaiting its reply."""
        return (self.next_k > self.n_steps and self.clock_k is not None
                and self.clock_k >= self.n_steps and self.in_flight is None
                and not self._pending)
