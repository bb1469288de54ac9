"""The figures as a reader of the paper sees them: legend entries (limits, shaded
intervals, requested voltages of a clipping run), time axes that match their titles,
the paper's figure numbers, print resolution and a PDF beside each PNG."""

from __future__ import annotations

import re
import struct

import numpy as np
import pytest

from experiments.figures import (
    DPI,
    FigureRun,
    Shade,
    control_figure,
    outputs_figure,
    scenario_figure_tasks,
)
from experiments.rundata import RunData

LIMITS = ((0.0, -10.0), (20.0, 10.0))


def _run(name: str, clipped: bool) -> RunData:
    """A 4 s run; the clipping one requests 40 V on V_my over [1, 1.5) s, applied 10 V."""
    t = np.arange(401) * 0.01
    stamps = np.round(t * 1e9).astype(np.int64)
    command = np.tile([18.0, -7.5], (400, 1))
    requested = command.copy()
    step = (t[:-1] >= 1.0) & (t[:-1] < 1.5)
    command[step, 1] = 10.0
    requested[step, 1] = 40.0 if clipped else 10.0
    setpoint = np.zeros((401, 2))
    setpoint[100:, 1] = 0.3
    return RunData(stamps_ns=stamps, position=setpoint.copy(), velocity=np.zeros((401, 2)),
                   setpoint=setpoint, disturbance=np.zeros((401, 2)),
                   command_stamps_ns=stamps[:-1].copy(), command=command, requested=requested,
                   solve_time_s=np.full(400, np.nan), name=name)


@pytest.fixture
def runs():
    return [FigureRun(_run("a", clipped=True), "clipping"),
            FigureRun(_run("b", clipped=False), "constrained")]


SHADES = [Shade(2.0, 3.0, "yaw disturbance torque 0.05 N·m"),
          Shade(1.0, 2.0, "Table II window", "tab:grey")]


def _legend(fig) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def test_control_figure_legend_limits_requested_and_shades(runs):
    import matplotlib.pyplot as plt

    fig = control_figure(runs, title="T", limits=LIMITS, shades=SHADES)
    try:
        labels = _legend(fig)
        assert labels.count("actuator limits") == 1
        assert "clipping (requested)" in labels          # it asked for more than it got
        assert "constrained (requested)" not in labels   # requested = applied: one line
        assert "yaw disturbance torque 0.05 N·m" in labels and "Table II window" in labels
        v_my = fig.axes[1]
        assert v_my.get_xlim() == (0.0, 4.0)
        lo, hi = v_my.get_ylim()
        assert lo < -10.0 and hi > 10.0 and hi < 40.0  # applied range readable
        notes = [t.get_text() for t in v_my.texts]
        assert notes == ["beyond the axis: clipping: requested -8 to 40 V"]
    finally:
        plt.close(fig)


def test_zoom_axes_span_what_their_titles_say(runs, tmp_path):
    tasks = scenario_figure_tasks("exp2_constrained", runs, tmp_path, title="exp2_constrained",
                                  zoom=(1.0, 3.0), limits=LIMITS, numbers=(5, 6, 7, 8),
                                  shades=SHADES)
    assert [t.path.name for t in tasks] == [
        "fig5_exp2_constrained_outputs.png", "fig6_exp2_constrained_control.png",
        "fig7_exp2_constrained_zoom_outputs.png", "fig8_exp2_constrained_zoom_control.png"]
    import matplotlib.pyplot as plt

    for task, number in zip(tasks, (5, 6, 7, 8), strict=True):
        assert task.options["title"].startswith(f"Fig. {number} of the paper — ")
        assert task.caption.startswith(f"Fig. {number} of the paper: ")
        assert task.paper_figure == number
        build = outputs_figure if task.kind == "outputs" else control_figure
        fig = build(task.runs, **task.options)
        try:
            span = re.search(r"(\d+(?:\.\d+)?)-(\d+(?:\.\d+)?) s$", task.options["title"])
            expected = (0.0, 4.0) if span is None else (float(span[1]), float(span[2]))
            if number >= 7:
                assert span is not None and expected == (0.5, 3.0)
            for ax in fig.axes:
                assert ax.get_xlim() == expected, task.path.name
        finally:
            plt.close(fig)


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_figures_are_saved_at_print_resolution_with_a_pdf(runs, tmp_path):
    tasks = scenario_figure_tasks("x", runs, tmp_path, title="x", zoom=None, limits=LIMITS)
    for task in tasks:
        path = task.draw()
        width, height = _png_size(path.read_bytes())
        assert (width, height) == (8 * DPI, 6 * DPI) and DPI >= 300
        assert path.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"


def test_reproduction_figures(reproduction):
    """Every paper figure of the reproduction as PNG and PDF, captioned in the report by
    the paper's figure number."""
    out, _, _ = reproduction
    text = (out / "report.md").read_text()
    for n in range(3, 9):
        (png,) = (out / "figures").glob(f"fig{n}_*.png")
        assert png.with_suffix(".pdf").is_file()
        assert re.search(rf"\(figures/{png.name}\) — Fig\. {n} of the paper: ", text), n
