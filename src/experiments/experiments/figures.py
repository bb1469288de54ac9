"""Figures replicating the paper's Figs 3-8 (matplotlib, Agg backend, PNG).

Angles are plotted in degrees and voltages in volts (the only place the project uses
degrees); one line per controller with a legend, references dashed. Every figure is
drawn from :class:`~experiments.rundata.RunData` read back from the bags.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.rundata import RunData

__all__ = [
    "FigureRun",
    "FigureTask",
    "draw_figures",
    "plot_control",
    "plot_outputs",
    "scenario_figure_tasks",
]

_DEG = 180.0 / np.pi
_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown")
_DPI = 110


@dataclass
class FigureRun:
    """One run to draw: its signals and its legend text."""

    data: RunData
    label: str


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _finish(plt: Any, fig: Any, axes: Any, title: str, path: str | Path) -> Path:
    """Label, lay out (fixed margins: ``tight_layout`` costs a third of a figure's time)
    and save as PNG (light compression: the PNG encoder is the other big cost)."""
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title, fontsize=10)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.93, bottom=0.09, hspace=0.1)
    path = Path(path)
    fig.savefig(path, dpi=_DPI, pil_kwargs={"compress_level": 3})
    plt.close(fig)
    return path


def _span(t: np.ndarray, window: tuple[float, float] | None) -> slice:
    if window is None:
        return slice(0, t.size)
    lo = int(np.searchsorted(t, window[0] - 1e-9, side="left"))
    hi = int(np.searchsorted(t, window[1] + 1e-9, side="right"))
    return slice(lo, hi)


def plot_outputs(runs: Sequence[FigureRun], path: str | Path, *, title: str,
                 window: tuple[float, float] | None = None) -> Path:
    """Pitch and yaw against their references, degrees against seconds."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("pitch θ", "yaw ψ"), strict=True)):
        ref_drawn = False
        for c, run in enumerate(runs):
            d = run.data
            sl = _span(d.t, window)
            if not ref_drawn:
                ax.step(d.t[sl], d.setpoint[sl, i] * _DEG, where="post", color="black",
                        linestyle="--", linewidth=1.0, label="reference")
                ref_drawn = True
            ax.plot(d.t[sl], d.position[sl, i] * _DEG, color=_COLOURS[c % len(_COLOURS)],
                    linewidth=1.2, label=run.label)
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="lower right", fontsize=7, framealpha=0.85)
    return _finish(plt, fig, axes, title, path)


def plot_control(runs: Sequence[FigureRun], path: str | Path, *, title: str,
                 window: tuple[float, float] | None = None,
                 limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
                 requested: bool = False) -> Path:
    """Applied motor voltages (and, with ``requested``, the requested ones where they
    differ: what a clipping controller asked for), volts against seconds."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True)
    for j, (ax, name) in enumerate(zip(axes, ("V_mp", "V_my"), strict=True)):
        for c, run in enumerate(runs):
            d = run.data
            sl = _span(d.command_t, window)
            colour = _COLOURS[c % len(_COLOURS)]
            ax.step(d.command_t[sl], d.command[sl, j], where="post", color=colour,
                    linewidth=1.2, label=f"{run.label}")
            if requested:
                req = d.requested[sl, j]
                if np.any(np.abs(req - d.command[sl, j]) > 1e-3):
                    ax.step(d.command_t[sl], req, where="post", color=colour, linewidth=0.9,
                            linestyle=":", label=f"{run.label} (requested)")
        if limits is not None:
            for bound in (limits[0][j], limits[1][j]):
                ax.axhline(bound, color="grey", linewidth=0.8, linestyle="-.")
        ax.set_ylabel(f"{name} (V)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    return _finish(plt, fig, axes, title, path)


@dataclass
class FigureTask:
    """One figure to draw: :func:`plot_outputs` or :func:`plot_control` and its arguments."""

    kind: str  # "outputs" or "control"
    runs: Sequence[FigureRun]
    path: Path
    options: dict[str, Any]

    def draw(self) -> Path:
        plot = plot_outputs if self.kind == "outputs" else plot_control
        return plot(self.runs, self.path, **self.options)


def scenario_figure_tasks(stem: str, runs: Sequence[FigureRun], out_dir: str | Path, *,
                          title: str, zoom: tuple[float, float] | None,
                          limits: tuple[tuple[float, float], tuple[float, float]] | None,
                          numbers: Sequence[int] | None = None,
                          outputs_only: bool = False) -> list[FigureTask]:
    """The figures of one scenario: outputs and control, and their zooms if ``zoom``.

    ``outputs_only`` keeps the outputs figure alone (for extra runs). ``numbers`` gives the
    paper's figure numbers (outputs, control, zoom outputs, zoom control) used in the file
    names, e.g. ``fig5_exp2_constrained_outputs.png``.
    """
    out_dir = Path(out_dir)
    nums = list(numbers) if numbers is not None else []

    def name(i: int, kind: str) -> Path:
        prefix = f"fig{nums[i]}_" if i < len(nums) else ""
        return out_dir / f"{prefix}{stem}_{kind}.png"

    tasks = [FigureTask("outputs", runs, name(0, "outputs"), {"title": f"{title}: outputs"})]
    if outputs_only:
        return tasks
    tasks.append(FigureTask("control", runs, name(1, "control"),
                            {"title": f"{title}: control efforts", "limits": limits}))
    if zoom is not None:
        span = (max(0.0, zoom[0] - 0.5), zoom[1])
        label = f"{title}: zoom {zoom[0]:g}-{zoom[1]:g} s"
        tasks.append(FigureTask("outputs", runs, name(2, "zoom_outputs"),
                                {"title": f"{label}, outputs", "window": span}))
        tasks.append(FigureTask("control", runs, name(3, "zoom_control"),
                                {"title": f"{label}, control", "window": span,
                                 "limits": limits, "requested": True}))
    return tasks


_TASKS: list[FigureTask] = []


def _draw_one(index: int) -> Path:
    return _TASKS[index].draw()


def draw_figures(tasks: Sequence[FigureTask], *, jobs: int = 1) -> list[Path]:
    """Draw ``tasks`` (in forked workers when ``jobs > 1``, see
    :func:`~experiments.parallel.fork_map`); their paths, in order."""
    from experiments.parallel import fork_map

    for task in tasks:
        task.path.parent.mkdir(parents=True, exist_ok=True)
    _pyplot()  # imported once, before any fork
    _TASKS[:] = tasks
    try:
        return list(fork_map(_draw_one, len(tasks), jobs))
    finally:
        _TASKS.clear()
