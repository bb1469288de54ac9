"""The simulator's step loop (heli_sim.sim_loop, docs/graph.md): lockstep gating on
stamps, resend and timeout, watchdog, real-time ticks, latency, bounded buffers.

Wall times are explicit arguments: no clock, no threads."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from heli_contract.validation import FieldError
from heli_sim import HeliPlant, PlantConfig, parameter_set, trim
from heli_sim.latency import RUN_BINS, RUN_LOW_S, RUN_RATIO, LatencyStats, RunHistogram
from heli_sim.sim_loop import (
    AHEAD,
    DUPLICATE,
    FUTURE,
    LATE,
    MALFORMED,
    OFF_GRID,
    STALE,
    UNSTAMPED,
    LoopSettings,
    SimLoop,
)

P = parameter_set("identified")
TS_NS = 10_000_000
V_TRIM = tuple(trim(P).tolist())
CMD = "motor_voltages"
TAU = "disturbance"


def plant(**config: object) -> HeliPlant:
    return HeliPlant(P, PlantConfig(**config), x0=[0.1, 0.0, 0.0, 0.0])  # type: ignore[arg-type]


def loop(mode: str = "lockstep", now: float = 0.0, plant_config: dict | None = None,
         **settings: object) -> SimLoop:
    """A started loop (sample 0 published at ``now``) of ``mode``."""
    sim = SimLoop(plant(**(plant_config or {})), LoopSettings(mode=mode, **settings), now)
    sim.start(now)
    return sim


def ns(k: int) -> int:
    return k * TS_NS


# -- lockstep: gating on stamps -------------------------------------------------------


@pytest.mark.parametrize("command_first", [True, False])
def test_lockstep_steps_once_both_messages_of_the_sample_are_held(command_first: bool) -> None:
    sim = loop()
    assert not sim.ready and sim.waiting_for == (CMD, TAU)
    if command_first:
        assert sim.offer_command(ns(0), (18.0, -7.0), 0.001) is None
        assert not sim.ready and sim.waiting_for == (TAU,)
        assert sim.offer_disturbance(ns(0), (0.01, 0.02)) is None
    else:
        assert sim.offer_disturbance(ns(0), (0.01, 0.02)) is None
        assert not sim.ready and sim.waiting_for == (CMD,)
        assert sim.offer_command(ns(0), (18.0, -7.0), 0.001) is None
    assert sim.ready and sim.waiting_for == ()
    sample = sim.step(0.002)
    ref = plant()
    x = ref.step((18.0, -7.0), (0.01, 0.02))
    assert sample.k == 1 and sample.stamp_ns == ns(1) and sim.k == 1
    assert sample.position == tuple(x[:2].tolist()) and sample.velocity == tuple(x[2:].tolist())
    assert sim.applied == (18.0, -7.0) and sim.disturbance == (0.01, 0.02)
    assert sim.applied_source == "command" and sim.counters.steps == 1
    assert sim.waiting_for == (CMD, TAU)


def test_lockstep_waiting_for_names_what_is_missing() -> None:
    sim = loop()
    assert sim.waiting_for == (CMD, TAU)
    sim.offer_disturbance(ns(0), (0.0, 0.0))
    assert sim.waiting_for == (CMD,)
    with pytest.raises(RuntimeError, match="waiting for motor_voltages"):
        sim.step(0.0)
    assert sim.k == 0 and sim.waiting_for == (CMD,)  # the refused step changed nothing


def test_lockstep_equals_the_plant_stepped_directly_under_any_arrival_order() -> None:
    """Random commands and torques, delivered in a random order among duplicates, stale
    and future-stamped messages, with noisy measurements and a resend at every sample:
    the samples equal a plant stepped directly and measured once per sample (a resend
    draws no new noise)."""
    rng = np.random.default_rng(7)
    n = 60
    volts = np.column_stack([rng.uniform(0, 20, n), rng.uniform(-10, 10, n)]).tolist()
    taus = rng.normal(0.0, 0.05, (n + 3, 2)).tolist()
    noisy = {"noise_std": (0.001, 0.002), "seed": 3}
    sim = loop(plant_config=noisy, lockstep_resend=0.01)
    ref = plant(**noisy)
    expected = [tuple(ref.measure().tolist())]
    got = [sim.sample.position]  # type: ignore[union-attr]
    now = 0.0
    for k in range(n):
        now += 0.001
        assert sim.poll(now + 0.02) is sim.sample  # a resend: the same sample
        messages = [("tau", k, taus[k]), ("tau", k + 3, taus[k + 3]),  # the scenario, ahead
                    ("cmd", k + 2, [1.0, 1.0])]  # answers nothing published
        if k:
            messages += [("cmd", k - 1, [5.0, 5.0]), ("tau", k - 1, [9.0, 9.0])]  # stale
        order = [messages[i] for i in rng.permutation(len(messages))]
        at = int(rng.integers(0, len(order) + 1))
        order[at:at] = [("cmd", k, volts[k]), ("cmd", k, [0.0, 0.0])]  # answer, duplicate
        for kind, j, values in order:
            if kind == "cmd":
                sim.offer_command(ns(j), values, now)
            else:
                sim.offer_disturbance(ns(j), values)
            if sim.ready:
                got.append(sim.step(now).position)
        assert sim.k == k + 1
        x = ref.step(volts[k], taus[k])
        expected.append(tuple(ref.measure().tolist()))
        assert sim.plant.state.tolist() == x.tolist()
    assert got == expected
    c = sim.counters
    assert c.steps == n and c.timeouts == 0 and c.resends == n
    assert c.dropped.get((CMD, DUPLICATE), 0) + c.dropped.get((CMD, STALE), 0) == 2 * n - 1
    assert c.dropped[(CMD, FUTURE)] == n
    # stale: every tau(k-1); tau(k) again after its copy sent 3 samples ahead: stale or
    # duplicate, depending on whether sample k has been stepped when it comes
    assert c.dropped[(TAU, STALE)] + c.dropped[(TAU, DUPLICATE)] == (n - 1) + (n - 3)


def test_duplicates_keep_the_first_message() -> None:
    sim = loop()
    assert sim.offer_command(ns(0), (10.0, 1.0), 0.0) is None
    assert sim.offer_command(ns(0), (12.0, 2.0), 0.0) == DUPLICATE
    assert sim.offer_disturbance(ns(0), (0.1, 0.0)) is None
    assert sim.offer_disturbance(ns(0), (0.2, 0.0)) == DUPLICATE
    sim.step(0.0)
    assert sim.applied == (10.0, 1.0) and sim.disturbance == (0.1, 0.0)
    assert sim.counters.dropped == {(CMD, DUPLICATE): 1, (TAU, DUPLICATE): 1}


def test_stale_and_future_stamps_are_dropped_in_lockstep() -> None:
    sim = loop()
    sim.offer_command(ns(0), (10.0, 1.0), 0.0)
    sim.offer_disturbance(ns(0), (0.0, 0.0))
    sim.step(0.0)
    assert sim.offer_command(ns(0), (10.0, 1.0), 0.0) == STALE  # a re-answer of sample 0
    assert sim.offer_disturbance(ns(0), (0.0, 0.0)) == STALE
    assert sim.offer_command(ns(2), (10.0, 1.0), 0.0) == FUTURE  # answers nothing published
    assert not sim.ready and sim.waiting_for == (CMD, TAU)
    assert sim.offer_disturbance(ns(2), (0.3, 0.0)) is None  # the scenario is ahead: kept
    assert sim.offer_disturbance(ns(1), (0.1, 0.0)) is None
    for k in (1, 2):
        sim.offer_command(ns(k), (10.0, 1.0), 0.0)
        assert sim.ready
        sim.step(0.0)
        assert sim.disturbance == ((0.1, 0.0) if k == 1 else (0.3, 0.0))


def test_unstamped_and_off_grid_messages_answer_no_sample_in_lockstep() -> None:
    sim = loop()
    assert sim.offer_command(None, (10.0, 1.0), 0.0) == UNSTAMPED
    assert sim.offer_disturbance(None, (0.0, 0.0)) == UNSTAMPED
    assert sim.offer_command(ns(0) + 1, (10.0, 1.0), 0.0) == OFF_GRID
    assert sim.offer_disturbance(5_000_000, (0.0, 0.0)) == OFF_GRID
    assert sim.waiting_for == (CMD, TAU)
    assert sim.counters.dropped_total == 4


@pytest.mark.parametrize("values", [(math.nan, 1.0), (1.0, math.inf), (1.0,), (1.0, 2.0, 3.0),
                                    "ab", None])
def test_malformed_values_are_counted_and_do_not_feed_the_watchdog(values: object) -> None:
    sim = loop(watchdog_timeout=0.5)
    assert sim.offer_command(ns(0), values, 0.4) == MALFORMED  # type: ignore[arg-type]
    assert sim.offer_disturbance(ns(0), values) == MALFORMED  # type: ignore[arg-type]
    assert sim.waiting_for == (CMD, TAU) and sim.counters.commands == 0
    sim.poll(0.5)
    assert sim.watchdog_active  # 0.5 s after the start, the malformed command did not count
    assert sim.drop_malformed(CMD) == MALFORMED
    assert sim.counters.dropped == {(CMD, MALFORMED): 2, (TAU, MALFORMED): 1}


def test_nothing_is_taken_before_the_start() -> None:
    sim = SimLoop(plant(), LoopSettings(), 0.0)
    assert sim.offer_command(ns(0), (10.0, 1.0), 0.0) == FUTURE
    assert sim.offer_disturbance(ns(0), (0.1, 0.0)) is None  # the scenario may come first
    assert sim.poll(100.0) is None and sim.tick(100.0) is None and sim.sample is None
    assert sim.waiting_for == () and not sim.ready


# -- start-up --------------------------------------------------------------------------


def test_lockstep_starts_with_a_subscriber_and_the_first_disturbance() -> None:
    sim = SimLoop(plant(), LoopSettings(startup_timeout=5.0), 0.0)
    assert not sim.may_start(1.0, subscribed=False)
    assert not sim.may_start(1.0, subscribed=True)  # no disturbance(0) yet
    sim.offer_disturbance(ns(1), (0.0, 0.0))
    assert not sim.may_start(1.0, subscribed=True)
    sim.offer_disturbance(ns(0), (0.0, 0.0))
    assert not sim.may_start(1.0, subscribed=False)
    assert sim.may_start(1.0, subscribed=True)
    sample = sim.start(1.0)
    assert sample.k == 0 and sample.stamp_ns == 0 and sample.position == (0.1, 0.0)
    assert sample.velocity == (0.0, 0.0) and sim.started
    assert not sim.may_start(1.0, subscribed=True)
    with pytest.raises(RuntimeError, match="already started"):
        sim.start(1.0)


def test_realtime_starts_with_a_subscriber_and_either_mode_after_the_startup_timeout() -> None:
    rt_loop = SimLoop(plant(), LoopSettings(mode="realtime", startup_timeout=5.0), 0.0)
    assert not rt_loop.may_start(4.9, subscribed=False)
    assert rt_loop.may_start(1.0, subscribed=True)
    lock = SimLoop(plant(), LoopSettings(startup_timeout=5.0), 0.0)
    assert not lock.may_start(4.99, subscribed=True)
    assert lock.may_start(5.0, subscribed=False)
    assert SimLoop(plant(), LoopSettings(startup_timeout=0.0), 0.0).may_start(0.0, False)


# -- lockstep: resend, timeout ---------------------------------------------------------


def test_resend_repeats_the_sample_every_resend_period() -> None:
    sim = loop(lockstep_resend=0.1, lockstep_timeout=1.0)
    first = sim.sample
    assert sim.poll(0.05) is None
    assert sim.poll(0.1) is first and sim.counters.resends == 1
    assert sim.poll(0.15) is None
    assert sim.poll(0.2) is first and sim.counters.resends == 2
    assert sim.k == 0 and sim.counters.steps == 0


def test_timeout_steps_with_the_held_command_and_the_last_disturbance() -> None:
    sim = loop(lockstep_timeout=0.3, lockstep_resend=1.0, watchdog_timeout=10.0)
    sim.offer_command(ns(0), (15.0, -5.0), 0.01)
    sim.offer_disturbance(ns(0), (0.02, 0.0))
    sim.step(0.01)
    assert sim.poll(0.3) is None  # 0.29 s at sample 1
    sample = sim.poll(0.31)
    assert sample is not None and sample.k == 2 and sim.counters.timeouts == 1
    assert sim.applied == (15.0, -5.0) and sim.applied_source == "held"
    assert sim.disturbance == (0.02, 0.0)
    ref = plant()
    ref.step((15.0, -5.0), (0.02, 0.0))
    ref.step((15.0, -5.0), (0.02, 0.0))
    assert sim.plant.state.tolist() == ref.state.tolist()
    # the command of the sample, if it came, is used at the timeout; the disturbance missing
    sim.offer_command(ns(2), (12.0, 3.0), 0.4)
    assert sim.poll(0.62) is not None and sim.applied == (12.0, 3.0)
    assert sim.applied_source == "command" and sim.counters.timeouts == 2
    # a disturbance that arrives after its sample timed out is stale
    assert sim.offer_disturbance(ns(2), (0.5, 0.5)) == STALE


def test_timeout_before_any_command_applies_the_safe_voltages() -> None:
    sim = loop(lockstep_timeout=0.2, watchdog_timeout=10.0, safe_voltages=(1.0, -1.0))
    sim.offer_disturbance(ns(0), (0.0, 0.01))
    assert sim.poll(0.2) is not None
    assert sim.applied == (1.0, -1.0) and sim.applied_source == "safe"
    assert sim.disturbance == (0.0, 0.01)


# -- watchdog ---------------------------------------------------------------------------


def test_watchdog_applies_the_safe_voltages_and_commands_end_it() -> None:
    sim = loop(lockstep_timeout=0.3, watchdog_timeout=0.2, safe_voltages=(2.0, 0.0))
    sim.offer_command(ns(0), (15.0, -5.0), 0.0)
    sim.offer_disturbance(ns(0), (0.0, 0.0))
    sim.step(0.0)
    sim.poll(0.19)
    assert not sim.watchdog_active
    sim.poll(0.2)
    assert sim.watchdog_active and sim.counters.watchdog_activations == 1
    sim.poll(0.3)  # the timeout: safe voltages, not the held command
    assert sim.applied == (2.0, 0.0) and sim.applied_source == "safe"
    assert sim.counters.watchdog_activations == 1  # one activation, however long
    sim.poll(0.61)
    assert sim.applied == (2.0, 0.0) and sim.counters.timeouts == 2
    sim.offer_disturbance(ns(3), (0.0, 0.0))
    assert sim.offer_command(ns(3), (14.0, -4.0), 0.62) is None
    assert not sim.watchdog_active
    sim.step(0.62)
    assert sim.applied == (14.0, -4.0) and sim.applied_source == "command"
    sim.poll(0.83)
    assert sim.watchdog_active and sim.counters.watchdog_activations == 2


def test_any_well_formed_command_feeds_the_watchdog_even_if_dropped() -> None:
    sim = loop(watchdog_timeout=0.2)
    sim.offer_command(ns(5), (1.0, 1.0), 0.15)  # future: dropped, but the controller lives
    sim.poll(0.3)
    assert not sim.watchdog_active
    sim.poll(0.36)
    assert sim.watchdog_active


# -- real time --------------------------------------------------------------------------


def test_realtime_tick_applies_the_answer_or_counts_late_and_holds() -> None:
    sim = loop("realtime", watchdog_timeout=1.0)
    assert sim.offer_command(ns(0), (15.0, -5.0), 0.004) is None
    s1 = sim.tick(0.01)
    assert s1 is not None and s1.k == 1 and sim.applied == (15.0, -5.0)
    assert sim.counters.late == 0 and sim.applied_source == "command"
    s2 = sim.tick(0.02)  # no answer to sample 1: late, the previous command held
    assert s2 is not None and s2.k == 2 and sim.counters.late == 1
    assert sim.applied == (15.0, -5.0) and sim.applied_source == "held"
    assert sim.offer_command(ns(1), (9.0, 9.0), 0.021) == LATE  # dropped when it comes
    assert sim.offer_command(ns(3), (9.0, 9.0), 0.021) == FUTURE
    assert sim.offer_command(None, (11.0, -1.0), 0.022) is None  # unstamped: "now"
    sim.tick(0.03)
    assert sim.applied == (11.0, -1.0) and sim.counters.late == 1
    assert sim.counters.dropped == {(CMD, LATE): 1, (CMD, FUTURE): 1}
    ref = plant()
    for v in ((15.0, -5.0), (15.0, -5.0), (11.0, -1.0)):
        ref.step(v)
    assert sim.plant.state.tolist() == ref.state.tolist()
    assert sim.counters.steps == 3


def test_realtime_applies_the_newest_disturbance_due() -> None:
    sim = loop("realtime")
    sim.offer_disturbance(ns(0), (0.1, 0.0))
    sim.offer_disturbance(ns(2), (0.3, 0.0))  # ahead: waits for its sample
    sim.tick(0.01)
    assert sim.disturbance == (0.1, 0.0)
    sim.tick(0.02)
    assert sim.disturbance == (0.1, 0.0)  # held
    sim.offer_disturbance(ns(1), (0.2, 0.0))  # came late: still the newest due at sample 2
    sim.tick(0.03)
    assert sim.disturbance == (0.3, 0.0)  # sample 2's, the newest of 1 and 2
    assert sim.offer_disturbance(ns(1), (0.9, 0.0)) == STALE  # older than the one applied
    sim.offer_disturbance(None, (0.4, 0.1))  # unstamped: now
    sim.tick(0.04)
    assert sim.disturbance == (0.4, 0.1)


def test_realtime_watchdog_and_resume() -> None:
    sim = loop("realtime", watchdog_timeout=0.05, safe_voltages=(0.0, 0.0))
    t = 0.0
    sim.offer_command(ns(0), (15.0, -5.0), t)
    for _ in range(4):  # the controller dies after sample 0
        t += 0.01
        sim.tick(t)
    assert sim.applied == (15.0, -5.0) and not sim.watchdog_active
    t += 0.01
    sim.tick(t)  # 0.05 s without a command
    assert sim.watchdog_active and sim.applied == (0.0, 0.0) and sim.applied_source == "safe"
    assert sim.counters.late == 4
    sim.offer_command(ns(sim.k), (16.0, -6.0), t + 0.001)
    assert not sim.watchdog_active
    sim.tick(t + 0.01)
    assert sim.applied == (16.0, -6.0) and sim.counters.watchdog_activations == 1


def test_lockstep_and_realtime_entry_points_do_nothing_in_the_other_mode() -> None:
    assert loop("realtime").poll(10.0) is None
    assert loop("lockstep").tick(10.0) is None


# -- latency ---------------------------------------------------------------------------


def test_latency_is_counted_from_the_first_publication_of_each_sample() -> None:
    sim = loop(lockstep_resend=0.01)
    sim.poll(0.01)  # a resend does not move the origin
    sim.offer_disturbance(ns(0), (0.0, 0.0))
    sim.offer_command(ns(0), (10.0, 0.0), 0.015)
    sim.step(0.015)
    sim.offer_disturbance(ns(1), (0.0, 0.0))
    sim.offer_command(ns(1), (10.0, 0.0), 0.020)
    sim.step(0.020)
    stats = sim.latency
    assert stats.count == 2
    assert stats.recent().tolist() == pytest.approx([0.015, 0.005])
    assert stats.max_s == pytest.approx(0.015) and stats.total_s == pytest.approx(0.02)
    summary = stats.summary()
    assert summary["latency_count"] == 2 and summary["latency_mean_s"] == pytest.approx(0.01)
    assert summary["latency_p50_s"] == pytest.approx(0.01)


def test_latency_counts_from_when_the_node_sends_the_state() -> None:
    """``sent(k, t)`` moves sample k's origin to its first publication (after the plant
    step and the clock), once: a resend's ``sent`` and one for another sample do not."""
    sim = loop("realtime")
    sim.sent(0, 0.002)
    sim.sent(0, 0.004)  # a second publication of sample 0
    sim.sent(5, 0.003)  # not a sample in flight
    sim.offer_command(ns(0), (1.0, 1.0), 0.006)
    sim.tick(0.01)
    sim.offer_command(ns(1), (1.0, 1.0), 0.013)  # sample 1: no sent(), from its tick
    assert sim.latency.recent().tolist() == pytest.approx([0.004, 0.003])


def test_realtime_late_answers_count_their_latency_once() -> None:
    sim = loop("realtime")
    sim.tick(0.01)  # sample 0 unanswered: late
    sim.offer_command(ns(0), (1.0, 1.0), 0.013)  # its answer, late
    sim.offer_command(ns(0), (1.0, 1.0), 0.014)  # again
    assert sim.latency.count == 1 and sim.latency.max_s == pytest.approx(0.013)


def test_latency_stats_have_bounded_memory() -> None:
    stats = LatencyStats(window=100)
    for i in range(1000):
        stats.record(i * 1e-3)
    assert stats.count == 1000 and stats.window == 100
    assert stats.recent().tolist() == pytest.approx([i * 1e-3 for i in range(900, 1000)])
    assert stats.max_s == pytest.approx(0.999)
    assert stats.summary()["latency_mean_s"] == pytest.approx(0.4995)
    assert stats.percentile(50) == pytest.approx(0.9495)
    summary = stats.summary()  # the run's percentiles take every sample, not the window's
    assert 0.499 <= summary["latency_run_p50_s"] <= 0.499 * RUN_RATIO
    assert 0.989 <= summary["latency_run_p99_s"] <= 0.989 * RUN_RATIO
    assert math.isnan(LatencyStats(4).max_s)
    empty = LatencyStats(4).summary()
    assert empty["latency_count"] == 0 and math.isnan(empty["latency_p99_s"])  # type: ignore[arg-type]
    assert math.isnan(empty["latency_run_p99_s"])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="window"):
        LatencyStats(0)


def test_run_percentiles_are_the_exact_ones_to_the_bin_ratio() -> None:
    """The histogram's percentile is never below the exact order statistic
    (``inverted_cdf``: the ceil(q n / 100)-th smallest) and above it by at most the bin
    ratio, over a spread from microseconds to seconds."""
    rng = np.random.default_rng(7)
    values = np.concatenate([rng.lognormal(math.log(1.3e-3), 0.4, 5000),
                             rng.uniform(2e-6, 2.0, 50), [5e-7, 0.0, 150.0]])
    rng.shuffle(values)
    run = RunHistogram()
    for v in values:
        run.record(float(v))
    qs = [0.0, 1.0, 50.0, 90.0, 99.0, 99.9, 100.0]
    exact = np.percentile(values, qs, method="inverted_cdf")
    for q, got, want in zip(qs, run.percentiles(qs), exact.tolist(), strict=True):
        assert want * (1 - 1e-12) <= got <= max(want * RUN_RATIO, RUN_LOW_S), (q, got, want)
    assert run.percentiles([100.0]) == [150.0]  # the largest, not the open last bin's edge
    assert run.count == values.size
    with pytest.raises(ValueError, match=r"0\.\.100"):
        run.percentiles([101.0])
    assert all(math.isnan(p) for p in RunHistogram().percentiles([50.0, 99.0]))


def test_run_histogram_bins_cover_every_latency() -> None:
    assert RunHistogram.bin_of(0.0) == 0 and RunHistogram.bin_of(math.nan) == 0
    assert RunHistogram.bin_of(1e6) == RUN_BINS - 1
    assert RunHistogram.upper_edge(RUN_BINS - 1) == math.inf
    for seconds in (1.5e-6, 1e-3, 2e-3, 0.37, 99.0):
        i = RunHistogram.bin_of(seconds)
        assert RunHistogram.upper_edge(i - 1) < seconds <= RunHistogram.upper_edge(i) * (
            1 + 1e-12)


# -- bounded buffers ---------------------------------------------------------------------


def test_disturbances_are_held_at_most_buffer_samples_ahead() -> None:
    sim = loop(buffer_samples=5)
    for j in range(10):
        reason = sim.offer_disturbance(ns(j), (0.0, float(j)))
        assert reason == (None if j <= 5 else AHEAD), j
    assert sim.counters.dropped == {(TAU, AHEAD): 4}
    sim.offer_command(ns(0), (10.0, 0.0), 0.0)
    sim.step(0.0)
    assert sim.offer_disturbance(ns(6), (0.0, 6.0)) is None  # room again, one sample on
    for k in range(1, 7):
        sim.offer_command(ns(k), (10.0, 0.0), 0.0)
        sim.step(0.0)
        assert sim.disturbance == (0.0, float(k))


def test_a_long_run_keeps_the_buffers_small() -> None:
    sim = loop("realtime", buffer_samples=50)
    for k, t in zip(range(5000), itertools.count(0.01, 0.01), strict=False):
        sim.offer_disturbance(ns(k + 20), (0.0, 0.0))
        sim.offer_command(ns(k), (10.0, 0.0), t - 0.005)
        sim.tick(t)
    assert sim.held_disturbances <= 51
    assert sim.latency.count == 5000 and sim.latency.recent().size == 1024
    assert sim.counters.late == 0 and sim.counters.steps == 5000


# -- settings --------------------------------------------------------------------------


@pytest.mark.parametrize(("field", "value", "reason"), [
    ("mode", "fast", "must be one of 'lockstep', 'realtime'"),
    ("lockstep_timeout", 0.0, "> 0"),
    ("lockstep_resend", math.nan, "> 0"),
    ("watchdog_timeout", -1.0, "> 0"),
    ("safe_voltages", (0.0,), "pair"),
    ("safe_voltages", (0.0, math.nan), "finite"),
    ("startup_timeout", -0.1, ">= 0"),
    ("buffer_samples", 0, ">= 1"),
])
def test_settings_refuse_bad_values_naming_the_field(field: str, value: object,
                                                     reason: str) -> None:
    with pytest.raises(FieldError, match=rf"^{field}: .*{reason}") as err:
        LoopSettings(**{field: value})  # type: ignore[arg-type]
    assert err.value.field == field


def test_reconfigure_takes_effect_at_the_next_decision_and_keeps_the_mode() -> None:
    sim = loop(lockstep_timeout=1.0)
    sim.reconfigure(LoopSettings(lockstep_timeout=0.2, safe_voltages=(3.0, 0.0)))
    assert sim.poll(0.2) is not None and sim.applied == (3.0, 0.0)
    with pytest.raises(FieldError, match=r"^mode: cannot change") as err:
        sim.reconfigure(LoopSettings(mode="realtime"))
    assert err.value.field == "mode" and sim.settings.lockstep_timeout == 0.2
    with pytest.raises(TypeError):
        SimLoop(plant(), {"mode": "lockstep"}, 0.0)  # type: ignore[arg-type]
