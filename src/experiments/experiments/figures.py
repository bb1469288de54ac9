"""Figures replicating the paper's Figs 3-8 (matplotlib, Agg backend; PNG and PDF).

Angles are plotted in degrees and voltages in volts (the only place the project uses
degrees); one line per controller, references dashed. Every voltage plot shows, beside
the applied voltage, the requested one wherever the two differ (a clipping controller,
dotted), and the actuator limits as a legend entry. Disturbance intervals and the Table
II window are shaded and named in the legend. A figure's time axis spans exactly the
interval its title names. Each figure is saved at print resolution (PNG, 300 dpi) and as
vector PDF beside it; its title and caption name the paper's figure it reproduces.
Every figure is drawn from :class:`~experiments.rundata.RunData` read back from the bags.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.rundata import RunData

__all__ = [
    "DPI",
    "FigureRun",
    "FigureTask",
    "Shade",
    "control_figure",
    "draw_figures",
    "outputs_figure",
    "plot_control",
    "plot_outputs",
    "save_figure",
    "scenario_figure_tasks",
]

_DEG = 180.0 / np.pi
_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown")
#: Print resolution of the PNG files, dots per inch.
DPI = 300
#: Vector formats saved beside each PNG.
VECTOR_FORMATS: tuple[str, ...] = ("pdf",)
#: Requested and applied voltages further apart than this are drawn apart, V.
_CLIPPED_V = 1e-3


@dataclass
class FigureRun:
    """One run to draw: its signals and its legend text."""

    data: RunData
    label: str


@dataclass(frozen=True)
class Shade:
    """A time interval ``[t0, t1)`` shaded on every axis of a figure, named in the legend."""

    t0: float
    t1: float
    label: str
    colour: str = "tab:orange"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _span(t: np.ndarray, window: tuple[float, float] | None) -> slice:
    if window is None:
        return slice(0, t.size)
    lo = int(np.searchsorted(t, window[0] - 1e-9, side="left"))
    hi = int(np.searchsorted(t, window[1] + 1e-9, side="right"))
    return slice(lo, hi)


def _time_range(runs: Sequence[FigureRun], window: tuple[float, float] | None
                ) -> tuple[float, float]:
    """The time axis' range: the window, or the runs' whole span."""
    if window is not None:
        return window
    return (min(float(r.data.t[0]) for r in runs),
            max(float(r.data.t[-1]) for r in runs))


def _shade(axes: Any, shades: Sequence[Shade], xlim: tuple[float, float]) -> None:
    """Shade each interval that reaches into ``xlim``; label it once (the first axis)."""
    for i, ax in enumerate(axes):
        for s in shades:
            lo, hi = max(s.t0, xlim[0]), min(s.t1, xlim[1])
            if hi > lo:
                ax.axvspan(lo, hi, color=s.colour, alpha=0.13, linewidth=0,
                           label=s.label if i == 0 else None)


def _finish(fig: Any, axes: Any, title: str, xlim: tuple[float, float]) -> Any:
    """Time axis to ``xlim``, labels, one legend above the plots (every entry of every
    axis, once), fixed margins (``tight_layout`` costs a third of a figure's time)."""
    for ax in axes:
        ax.set_xlim(*xlim)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    handles: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    rows = -(-len(handles) // 3)
    top = 0.93 - 0.032 * rows
    fig.legend(list(handles.values()), list(handles), loc="upper center", ncol=3,
               fontsize=7, frameon=False, bbox_to_anchor=(0.5, 0.955))
    fig.suptitle(title, fontsize=10, y=0.995)
    fig.subplots_adjust(left=0.1, right=0.98, top=top, bottom=0.09, hspace=0.12)
    return fig


def save_figure(fig: Any, path: str | Path) -> Path:
    """Save ``fig`` as PNG at :data:`DPI` (light compression: the PNG encoder is the other
    big cost) with the :data:`VECTOR_FORMATS` beside it, and close it."""
    from heli_contract.atomic_files import replacing

    path = Path(path)
    try:
        with replacing(path) as tmp:  # each file whole or not there (a crash mid-save)
            fig.savefig(tmp, format="png", dpi=DPI, pil_kwargs={"compress_level": 3})
        for fmt in VECTOR_FORMATS:
            with replacing(path.with_suffix(f".{fmt}")) as tmp:
                fig.savefig(tmp, format=fmt)
    finally:
        _pyplot().close(fig)
    return path


def outputs_figure(runs: Sequence[FigureRun], *, title: str,
                   window: tuple[float, float] | None = None,
                   shades: Sequence[Shade] = ()) -> Any:
    """Pitch and yaw against their references, degrees against seconds (not saved)."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
    xlim = _time_range(runs, window)
    _shade(axes, shades, xlim)
    for i, (ax, name) in enumerate(zip(axes, ("pitch θ", "yaw ψ"), strict=True)):
        d0 = runs[0].data
        sl = _span(d0.t, window)
        ax.step(d0.t[sl], d0.setpoint[sl, i] * _DEG, where="post", color="black",
                linestyle="--", linewidth=1.0, label="reference")
        for c, run in enumerate(runs):
            d = run.data
            sl = _span(d.t, window)
            ax.plot(d.t[sl], d.position[sl, i] * _DEG, color=_COLOURS[c % len(_COLOURS)],
                    linewidth=1.2, label=run.label)
        ax.set_ylabel(f"{name} (deg)")
    return _finish(fig, axes, title, xlim)


def plot_outputs(runs: Sequence[FigureRun], path: str | Path, *, title: str,
                 window: tuple[float, float] | None = None,
                 shades: Sequence[Shade] = ()) -> Path:
    """The figure of :func:`outputs_figure`, saved at ``path`` (PNG, a PDF beside it)."""
    return save_figure(outputs_figure(runs, title=title, window=window, shades=shades), path)


def plot_control(runs: Sequence[FigureRun], path: str | Path, *, title: str,
                 window: tuple[float, float] | None = None,
                 limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
                 requested: bool = True, shades: Sequence[Shade] = ()) -> Path:
    """The figure of :func:`control_figure`, saved at ``path`` (PNG, a PDF beside it)."""
    return save_figure(control_figure(runs, title=title, window=window, limits=limits,
                                      requested=requested, shades=shades), path)


def control_figure(runs: Sequence[FigureRun], *, title: str,
                   window: tuple[float, float] | None = None,
                   limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
                   requested: bool = True, shades: Sequence[Shade] = ()) -> Any:
    """Applied motor voltages and, with ``requested``, the requested ones wherever they
    differ from the applied (what a clipping controller asked for, dotted); the actuator
    limits ``(v_min, v_max)`` as grey lines. Volts against seconds.

    With ``limits`` the voltage axis spans the actuator range and a quarter of it either
    side, so the applied voltages stay readable; a requested voltage beyond that leaves
    the axis, and a note in the corner gives its range (e.g. "solidary, clipping:
    requested -71 to 117 V").
    """
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
    xlim = _time_range(runs, window)
    _shade(axes, shades, xlim)
    for j, (ax, name) in enumerate(zip(axes, ("V_mp", "V_my"), strict=True)):
        shown = None
        if limits is not None:
            lo, hi = limits[0][j], limits[1][j]
            pad = 0.25 * (hi - lo)
            shown = (lo - pad, hi + pad)
        off_scale = []
        for c, run in enumerate(runs):
            d = run.data
            sl = _span(d.command_t, window)
            colour = _COLOURS[c % len(_COLOURS)]
            ax.step(d.command_t[sl], d.command[sl, j], where="post", color=colour,
                    linewidth=1.2, label=run.label)
            if requested:
                req = d.requested[sl, j]
                if np.any(np.abs(req - d.command[sl, j]) > _CLIPPED_V):
                    ax.step(d.command_t[sl], req, where="post", color=colour, linewidth=0.9,
                            linestyle=":", label=f"{run.label} (requested)")
                    known = req[np.isfinite(req)]
                    if shown is not None and (known.min() < shown[0] or known.max() > shown[1]):
                        off_scale.append(f"{run.label}: requested {known.min():.0f} to"
                                         f" {known.max():.0f} V")
        if limits is not None and shown is not None:
            for k, bound in enumerate((limits[0][j], limits[1][j])):
                ax.axhline(bound, color="grey", linewidth=0.8, linestyle="-.",
                           label="actuator limits" if k == 0 else None)
            ax.set_ylim(*shown)
        if off_scale:
            ax.text(0.995, 0.97, "beyond the axis: " + "; ".join(off_scale),
                    transform=ax.transAxes, fontsize=6.5, va="top", ha="right",
                    bbox={"facecolor": "white", "alpha": 0.8, "linewidth": 0})
        ax.set_ylabel(f"{name} (V)")
    return _finish(fig, axes, title, xlim)


@dataclass
class FigureTask:
    """One figure to draw: :func:`plot_outputs` or :func:`plot_control` and its arguments,
    and the caption the report gives it."""

    kind: str  # "outputs" or "control"
    runs: Sequence[FigureRun]
    path: Path
    options: dict[str, Any]
    caption: str = ""
    paper_figure: int | None = field(default=None)

    def draw(self) -> Path:
        plot = plot_outputs if self.kind == "outputs" else plot_control
        return plot(self.runs, self.path, **self.options)


def scenario_figure_tasks(stem: str, runs: Sequence[FigureRun], out_dir: str | Path, *,
                          title: str, zoom: tuple[float, float] | None,
                          limits: tuple[tuple[float, float], tuple[float, float]] | None,
                          numbers: Sequence[int] | None = None,
                          outputs_only: bool = False,
                          shades: Sequence[Shade] = ()) -> list[FigureTask]:
    """The figures of one scenario: outputs and control, and their zooms if ``zoom``.

    ``outputs_only`` keeps the outputs figure alone (for extra runs). ``numbers`` gives the
    paper's figure numbers (outputs, control, zoom outputs, zoom control) used in the file
    names (``fig5_exp2_constrained_outputs.png``), titles and captions. A zoom shows
    ``[zoom[0] - 0.5, zoom[1]]`` s, half a second of lead-in before the window. ``shades``
    are shaded on every figure they reach into.
    """
    out_dir = Path(out_dir)
    nums = list(numbers) if numbers is not None else []
    controllers = " vs ".join(r.label for r in runs)

    def task(i: int, kind: str, what: str, suffix: str, **options: Any) -> FigureTask:
        number = nums[i] if i < len(nums) else None
        prefix = f"fig{number}_" if number is not None else ""
        paper = f"Fig. {number} of the paper" if number is not None else "Extra, not in the paper"
        return FigureTask(kind, runs, out_dir / f"{prefix}{stem}_{suffix}.png",
                          {"title": f"{paper} — {title}: {what}", "shades": shades,
                           **options},
                          caption=f"{paper}: {what}; {title}; {controllers}.",
                          paper_figure=number)

    tasks = [task(0, "outputs", "pitch and yaw against their references", "outputs")]
    if outputs_only:
        return tasks
    tasks.append(task(1, "control", "motor voltages, applied and requested", "control",
                      limits=limits))
    if zoom is not None:
        span = (max(0.0, zoom[0] - 0.5), zoom[1])
        zoomed = f"{span[0]:g}-{span[1]:g} s"
        tasks.append(task(2, "outputs", f"pitch and yaw, {zoomed}", "zoom_outputs",
                          window=span))
        tasks.append(task(3, "control", f"motor voltages, applied and requested, {zoomed}",
                          "zoom_control", window=span, limits=limits))
    return tasks


_TASKS: list[FigureTask] = []


def _draw_one(index: int) -> Path:
    return _TASKS[index].draw()


def draw_figures(tasks: Sequence[FigureTask], *, jobs: int = 1) -> list[Path]:
    """Draw ``tasks`` (in forked workers when ``jobs > 1``, see
    :func:`~experiments.parallel.fork_map`); their PNG paths, in order."""
    from experiments.parallel import fork_map

    for task in tasks:
        task.path.parent.mkdir(parents=True, exist_ok=True)
    _pyplot()  # imported once, before any fork
    _TASKS[:] = tasks
    try:
        return list(fork_map(_draw_one, len(tasks), jobs))
    finally:
        _TASKS.clear()
