"""Progress: step counts shared with the status line, the line itself, quiet mode."""

from __future__ import annotations

import io

import pytest

from experiments.progress import (
    PUBLISH_EVERY,
    Reporter,
    StepCounts,
    count_steps,
    format_duration,
)


@pytest.mark.parametrize(("seconds", "text"), [
    (0.04, "0.0 s"), (8.26, "8.3 s"), (42.4, "42 s"), (185, "3 min 05 s"),
    (3725, "1 h 02 min"), (float("inf"), "?"), (float("nan"), "?"),
])
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


def test_a_plant_publishes_its_steps():
    from heli_sim import HeliPlant, parameter_set

    plant = HeliPlant(parameter_set("identified"))
    counts = StepCounts([1000, 50], [0.01, 0.01])
    ticks = []
    count_steps(plant, counts, 0, tick=lambda: ticks.append(1))
    x_before = plant.state.copy()
    for _ in range(2 * PUBLISH_EVERY + 5):
        plant.step([18.0, -7.5], [0.0, 0.0])
    assert counts.sim_done_s() == pytest.approx(2 * PUBLISH_EVERY * 0.01)
    assert len(ticks) == 2
    assert not (plant.state == x_before).all()  # the wrapped step still steps the plant
    counts.finish(1)
    assert counts.sim_done_s() == pytest.approx((2 * PUBLISH_EVERY + 50) * 0.01)
    assert counts.sim_total_s() == pytest.approx(10.5)


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_live_status_line_with_sim_time_rate_and_eta():
    stream = _Terminal()
    rep = Reporter(stream, live=True)
    counts = StepCounts([3600, 3600], [0.01, 0.01])
    rep.start_runs(counts)
    counts.set(0, 1800)
    rep.tick(force=True)
    rep.run_finished(1)
    rep.line("[1/2] second run done")
    rep.end_runs()
    rep.line("wrote out/")
    text = stream.getvalue()
    assert text.startswith("[0/2 runs] sim 0.0 of 72 s (0 %)")
    assert "\r\x1b[K[0/2 runs] sim 18.0 of 72 s (25 %), " in text
    assert "x real time, ETA " in text
    # A lasting line clears the status first and draws it again below.
    assert "\r\x1b[K[1/2] second run done\n[1/2 runs] sim 54.0 of 72 s (75 %)" in text
    assert text.endswith("\r\x1b[Kwrote out/\n")


def test_lines_only_off_a_terminal_and_nothing_when_quiet():
    for quiet, expected in ((False, "[1/1] run\nwrote out/\n"), (True, "")):
        stream = io.StringIO()
        rep = Reporter(stream, live=False, quiet=quiet)
        counts = StepCounts([100], [0.01])
        rep.start_runs(counts)
        counts.set(0, 50)
        rep.tick(force=True)
        rep.status("metrics ...")
        rep.run_finished(0)
        rep.line("[1/1] run")
        rep.end_runs()
        rep.line("wrote out/")
        assert stream.getvalue() == expected
