"""The pipeline: scenarios -> deterministic runs -> bags -> metrics -> figures -> report.

:func:`reproduce` is the paper reproduction (``heli-experiments reproduce``): both
experiments with all their controllers, plus experiment 2 on the ``table_i`` plant as a
clearly labelled extra. Outputs under ``DIR``: ``bags/<run>/``, ``metrics.json``,
``report.md``, ``figures/*.png``. They are built in a temporary directory beside
``DIR`` and moved into place at the end, so a failed reproduction leaves ``DIR`` as it
was.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments.analysis import analyse_bag, metrics_document
from experiments.parallel import default_jobs, fork_map
from experiments.progress import Reporter, StepCounts, count_steps
from experiments.recording import record_run
from experiments.report import portable_command
from experiments.runner import prepare_run, run_controller, run_name
from experiments.scenario import Scenario
from experiments.scenario_file import (
    load_scenario,
    resolve_scenario,
    scenario_dir,
    shipped_scenarios,
)
from experiments.staging import create_partial, remove_stale_partials, swap_into
from experiments.variants import TABLE_I_SUFFIX, table_i_variant

__all__ = [
    "OUTPUTS",
    "PAPER_FIGURES",
    "REPRODUCTION",
    "PipelineError",
    "RunTiming",
    "Timings",
    "analyse_bags",
    "figure_shades",
    "make_figures",
    "reproduce",
    "resolve_scenario",
    "run_scenarios",
    "shipped_scenarios",
    "write_outputs",
]

#: The scenarios of the paper reproduction, in order.
REPRODUCTION: tuple[str, str] = ("exp1_lqr_vs_clipping", "exp2_constrained")
#: The paper's figure numbers per scenario: outputs, control, zoom outputs, zoom control.
PAPER_FIGURES: dict[str, tuple[int, ...]] = {
    "exp1_lqr_vs_clipping": (3, 4),
    "exp2_constrained": (5, 6, 7, 8),
}
#: What a pipeline writes under its output directory (and replaces there).
OUTPUTS: tuple[str, ...] = ("bags", "figures", "metrics.json", "report.md")

class PipelineError(RuntimeError):
    """A pipeline step that cannot go on (the message says which and why)."""




@dataclass
class RunTiming:
    """Where one run's time went, s."""

    run: str
    simulated_s: float
    stepping_s: float
    bag_s: float
    diagnostics_s: float = 0.0

    @property
    def realtime_factor(self) -> float:
        return self.simulated_s / self.stepping_s if self.stepping_s > 0 else float("inf")


@dataclass
class Timings:
    """Where a pipeline's time went, s."""

    runs: list[RunTiming] = field(default_factory=list)
    metrics_s: float = 0.0
    figures_s: float = 0.0
    report_s: float = 0.0
    total_s: float = 0.0


@dataclass
class _Work:
    """The runs of :func:`run_scenarios`, read by forked workers (inherited, not pickled):
    (scenario, spec, prepared run) each, the bags directory, the shared step counts, and
    the status line's refresh, called only in the pipeline's own process."""

    runs: list[tuple[Scenario, Any, Any]]
    bags_dir: Path
    counts: StepCounts
    tick: Callable[[], None] | None
    parent_pid: int


_WORK: list[_Work] = []


def _run_one(index: int) -> tuple[Path, RunTiming]:
    """Run and record run ``index`` of ``_WORK`` (in the pipeline's process or a forked
    worker), publishing its step count as it goes."""
    work = _WORK[0]
    sc, spec, ready = work.runs[index]
    tick = work.tick if os.getpid() == work.parent_pid else None
    count_steps(ready.plant, work.counts, index, tick)
    result = run_controller(sc, spec, ready)
    start = time.perf_counter()
    path = record_run(result, work.bags_dir)
    bag_s = time.perf_counter() - start
    return path, RunTiming(result.name, sc.duration, result.wall_s, bag_s,
                           result.diagnostics_s)


def run_scenarios(scenarios: Sequence[Scenario], bags_dir: Path, *,
                  controllers: Sequence[str] | None = None, jobs: int | None = None,
                  progress: Reporter | None = None) -> tuple[list[Path], list[RunTiming]]:
    """Run every controller of every scenario and record each run in ``bags_dir``.

    Every plant and controller is built first, so a refused parameter stops everything
    before the first run. With ``jobs > 1`` (default
    :func:`~experiments.parallel.default_jobs`) runs go to forked worker processes where
    that is safe (:func:`~experiments.parallel.fork_map`); each run is deterministic on
    its own, so the bags do not depend on ``jobs``. ``progress`` gets a line per run and,
    on a terminal, the updating status (:class:`~experiments.progress.Reporter`).
    """
    plan = [(sc, c) for sc in scenarios for c in sc.controllers
            if controllers is None or c.name in controllers]
    if controllers is not None:
        known = {c.name for sc in scenarios for c in sc.controllers}
        missing = [c for c in controllers if c not in known]
        if missing:
            raise PipelineError(f"--controller: {missing[0]!r} is not a controller of"
                                f" the scenario (has: {', '.join(sorted(known))})")
    names = [run_name(sc, c) for sc, c in plan]
    if len(set(names)) != len(names):
        raise PipelineError("two runs would share one bag directory name")
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise PipelineError(f"--jobs: must be >= 1, got {jobs}")
    prepared = [prepare_run(sc, spec) for sc, spec in plan]
    bags_dir.mkdir(parents=True, exist_ok=True)
    counts = StepCounts([sc.n_steps for sc, _ in plan], [sc.Ts for sc, _ in plan])
    tick = progress.tick if progress is not None else None
    _WORK[:] = [_Work([(sc, spec, ready) for (sc, spec), ready in zip(plan, prepared,
                                                                        strict=True)],
                      bags_dir, counts, tick, os.getpid())]
    paths, timings = [], []
    try:
        if progress is not None:
            progress.start_runs(counts)
        results = fork_map(_run_one, len(plan), jobs, tick=tick)
        for i, ((sc, spec), (path, timing)) in enumerate(zip(plan, results, strict=True), 1):
            paths.append(path)
            timings.append(timing)
            if progress is not None:
                progress.run_finished(i - 1)
                progress.line(f"[{i}/{len(plan)}] {sc.name} / {spec.name} ... {sc.duration:g} s"
                              f" simulated in {timing.stepping_s:.2f} s"
                              f" ({timing.realtime_factor:.0f}x real time), diagnostics"
                              f" {timing.diagnostics_s:.2f} s, bag {timing.bag_s:.2f} s")
    finally:
        _WORK.clear()
        if progress is not None:
            progress.end_runs()
    return paths, timings


def analyse_bags(bags: Sequence[Path], base: Path, *, table2_scenario: str | None = None,
                 windows: dict[str, tuple[float, float]] | None = None,
                 command: str | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Metrics of every bag: the ``metrics.json`` document and each run's signals."""
    entries, data = [], {}
    names = [bag.name for bag in bags]
    for bag in bags:
        run, entry = analyse_bag(bag, windows=windows, base=base)
        key = bag.name if names.count(bag.name) == 1 else entry["bag"]  # keep keys unique
        entries.append((key, entry))
        data[key] = run
    return metrics_document(entries, table2_scenario=table2_scenario, command=command), data


def figure_shades(entry: dict[str, Any]) -> list[Any]:
    """The intervals the figures of a run entry's scenario shade: each disturbance
    ``[at, at + duration)`` and the Table II window."""
    from experiments.figures import Shade

    shades = [Shade(float(ev["at"]), float(ev["at"]) + float(ev["duration"]),
                    f"{ev['axis']} disturbance torque {ev['value']:g} N·m")
              for ev in entry.get("events", []) if ev.get("kind") == "disturbance"]
    name = entry.get("table2_window")
    if name and name in entry.get("windows", {}):
        w = entry["windows"][name]
        shades.append(Shade(float(w["t0"]), float(w["t1"]), "Table II window", "tab:grey"))
    return shades


def make_figures(doc: dict[str, Any], data: dict[str, Any], figures_dir: Path, *,
                 jobs: int | None = None) -> list[tuple[Path, str]]:
    """The figures of every scenario in ``doc`` (Figs 3-8 for the paper's scenarios):
    each PNG's path (a PDF beside it) and its caption."""
    from experiments.figures import FigureRun, draw_figures, scenario_figure_tasks

    tasks = []
    scenarios = dict.fromkeys(e["scenario"] for e in doc["runs"].values())
    for scen in scenarios:
        members = [(n, e) for n, e in doc["runs"].items() if e["scenario"] == scen]
        runs = [FigureRun(data[n], e.get("label") or e["controller"]) for n, e in members]
        first = members[0][1]
        zoom = None
        if first.get("zoom_window"):
            w = first["windows"][first["zoom_window"]]
            zoom = (w["t0"], w["t1"])
        limits = (tuple(first["limits"]["v_min"]), tuple(first["limits"]["v_max"]))
        extra = scen.endswith(TABLE_I_SUFFIX) and scen[:-len(TABLE_I_SUFFIX)] in PAPER_FIGURES
        title = scen + (" (extra: Table I plant)" if extra else "")
        tasks += scenario_figure_tasks(scen, runs, figures_dir, title=title, zoom=zoom,
                                       limits=limits, numbers=PAPER_FIGURES.get(scen),
                                       outputs_only=extra, shades=figure_shades(first))
    paths = draw_figures(tasks, jobs=default_jobs() if jobs is None else jobs)
    return [(path, task.caption) for path, task in zip(paths, tasks, strict=True)]


def write_outputs(out: Path, doc: dict[str, Any], data: dict[str, Any], *, command: str,
                  figures: bool = True, timings: Timings | None = None,
                  jobs: int | None = None) -> None:
    """Write ``metrics.json``, ``figures/`` and ``report.md`` into ``out`` (``command``,
    as the report names it, should hold no absolute path: see
    :func:`~experiments.report.portable_command`)."""
    from experiments.report import render_report
    from heli_contract.atomic_files import write_text_atomically

    start = time.perf_counter()
    write_text_atomically(out / "metrics.json",
                          json.dumps(doc, indent=1, allow_nan=False) + "\n")
    t_metrics = time.perf_counter()
    drawn: list[tuple[Path, str]] = []
    if figures:
        fig_dir = out / "figures"
        if fig_dir.exists():
            shutil.rmtree(fig_dir)
        drawn = make_figures(doc, data, fig_dir, jobs=jobs)
    t_figures = time.perf_counter()
    listed = [(str(p.relative_to(out)), caption) for p, caption in drawn]
    write_text_atomically(out / "report.md",
                          render_report(doc, figures=listed, command=command))
    if timings is not None:
        timings.metrics_s += t_metrics - start
        timings.figures_s = t_figures - t_metrics
        timings.report_s = time.perf_counter() - t_figures


def run_pipeline(scenarios: Sequence[Scenario], out: Path, *, command: str,
                 controllers: Sequence[str] | None = None, figures: bool = True,
                 table2_scenario: str | None = None, jobs: int | None = None,
                 progress: Reporter | None = None) -> tuple[dict[str, Any], Timings]:
    """Run, record, analyse and report ``scenarios`` into ``out`` (all or nothing).

    The outputs are built in a partial directory beside ``out`` (:mod:`experiments.staging`)
    and moved into place at the end; on any error or interrupt it is removed, and a later
    pipeline removes one whose process died. ``progress``: see :func:`run_scenarios`.
    """
    start = time.perf_counter()
    out = Path(out)
    command = portable_command(command, out)  # as metrics.json and report.md name it
    if out.exists() and not out.is_dir():
        raise PipelineError(f"--out {out}: exists and is not a directory")
    try:
        remove_stale_partials(out)
        tmp = create_partial(out)
    except OSError as err:
        raise PipelineError(f"--out {out}: cannot write there:"
                            f" {err.strerror or err}") from None
    timings = Timings()
    try:
        bags, timings.runs = run_scenarios(scenarios, tmp / "bags", controllers=controllers,
                                           jobs=jobs, progress=progress)
        t0 = time.perf_counter()
        if progress is not None:
            progress.status(f"metrics of {len(bags)} bags ...")
        doc, data = analyse_bags(bags, tmp, table2_scenario=table2_scenario, command=command)
        timings.metrics_s = time.perf_counter() - t0
        if progress is not None:
            progress.status("figures and report.md ..." if figures else "report.md ...")
        write_outputs(tmp, doc, data, command=command, figures=figures, timings=timings,
                      jobs=jobs)
        # Every output is replaced, also one this pipeline did not make (no figures).
        swap_into(tmp, out, OUTPUTS)
    except BaseException:
        if progress is not None:
            progress.close()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    timings.total_s = time.perf_counter() - start
    if progress is not None:
        progress.close()
        progress.line(f"wrote {out}/: {len(timings.runs)} bags, metrics.json, report.md"
                      f"{', figures/' if figures else ''} in {timings.total_s:.1f} s")
    return doc, timings


def reproduce(out: str | Path, *, extra_table_i: bool = True, figures: bool = True,
              jobs: int | None = None,
              progress: Reporter | None = None) -> tuple[dict[str, Any], Timings]:
    """The paper reproduction into ``out`` (see the module docstring)."""
    shipped = shipped_scenarios()
    missing = [n for n in REPRODUCTION if n not in shipped]
    if missing:
        raise PipelineError(f"shipped scenario {missing[0]!r} not found in {scenario_dir()}")
    scenarios = [load_scenario(shipped[n]) for n in REPRODUCTION]
    if extra_table_i:
        scenarios.append(table_i_variant(scenarios[1]))
    command = shlex.join(["heli-experiments", "reproduce", "--out", str(out)])
    return run_pipeline(scenarios, Path(out), command=command, figures=figures,
                        table2_scenario=REPRODUCTION[1], jobs=jobs, progress=progress)
