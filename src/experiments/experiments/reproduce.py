"""The pipeline: scenarios -> deterministic runs -> bags -> metrics -> figures -> report.

:func:`reproduce` is the paper reproduction (``heli-experiments reproduce``): both
experiments with all their controllers, plus experiment 2 on the ``table_i`` plant as a
clearly labelled extra. Outputs under ``DIR``: ``bags/<run>/``, ``metrics.json``,
``report.md``, ``figures/*.png``. They are built in a temporary directory beside
``DIR`` and moved into place at the end, so a failed reproduction leaves ``DIR`` as it
was.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments.analysis import analyse_bag, metrics_document
from experiments.parallel import default_jobs, fork_map
from experiments.recording import record_run
from experiments.runner import prepare_run, run_controller, run_name
from experiments.scenario import PlantSpec, Scenario
from experiments.scenario_file import (
    load_scenario,
    resolve_scenario,
    scenario_dir,
    shipped_scenarios,
)

__all__ = [
    "OUTPUTS",
    "PAPER_FIGURES",
    "REPRODUCTION",
    "PipelineError",
    "RunTiming",
    "Timings",
    "analyse_bags",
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
TABLE_I_SUFFIX = "_table_i"

Progress = Callable[[str], None]


class PipelineError(RuntimeError):
    """A pipeline step that cannot go on (the message says which and why)."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def table_i_variant(scenario: Scenario) -> Scenario:
    """``scenario`` on the printed Table I plant, named ``<name>_table_i``."""
    plant = PlantSpec(parameter_set="table_i", overrides={}, v_min=scenario.plant.v_min,
                      v_max=scenario.plant.v_max)
    return dataclasses.replace(scenario, name=scenario.name + TABLE_I_SUFFIX, plant=plant,
                               description=scenario.description + " (extra: Table I plant)")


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


#: Work of the forked run workers: (scenario, spec, prepared run, bags directory).
_WORK: list[tuple[Scenario, Any, Any, Path]] = []


def _run_one(index: int) -> tuple[Path, RunTiming]:
    """Run and record ``_WORK[index]`` (in the pipeline's process or a forked worker)."""
    sc, spec, ready, bags_dir = _WORK[index]
    result = run_controller(sc, spec, ready)
    start = time.perf_counter()
    path = record_run(result, bags_dir)
    bag_s = time.perf_counter() - start
    return path, RunTiming(result.name, sc.duration, result.wall_s, bag_s,
                           result.diagnostics_s)


def run_scenarios(scenarios: Sequence[Scenario], bags_dir: Path, *,
                  controllers: Sequence[str] | None = None, jobs: int | None = None,
                  progress: Progress | None = _stderr) -> tuple[list[Path], list[RunTiming]]:
    """Run every controller of every scenario and record each run in ``bags_dir``.

    Every plant and controller is built first, so a refused parameter stops everything
    before the first run. With ``jobs > 1`` (default
    :func:`~experiments.parallel.default_jobs`) runs go to forked worker processes where
    that is safe (:func:`~experiments.parallel.fork_map`); each run is deterministic on
    its own, so the bags do not depend on ``jobs``.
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
    _WORK[:] = [(sc, spec, ready, bags_dir)
                for (sc, spec), ready in zip(plan, prepared, strict=True)]
    paths, timings = [], []
    try:
        results = fork_map(_run_one, len(plan), jobs)
        for i, ((sc, spec), (path, timing)) in enumerate(zip(plan, results, strict=True), 1):
            paths.append(path)
            timings.append(timing)
            if progress is not None:
                progress(f"[{i}/{len(plan)}] {sc.name} / {spec.name} ... {sc.duration:g} s"
                         f" simulated in {timing.stepping_s:.2f} s"
                         f" ({timing.realtime_factor:.0f}x real time), diagnostics"
                         f" {timing.diagnostics_s:.2f} s, bag {timing.bag_s:.2f} s")
    finally:
        _WORK.clear()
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


def make_figures(doc: dict[str, Any], data: dict[str, Any], figures_dir: Path, *,
                 jobs: int | None = None) -> list[Path]:
    """The figures of every scenario in ``doc`` (Figs 3-8 for the paper's scenarios)."""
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
                                       outputs_only=extra)
    return draw_figures(tasks, jobs=default_jobs() if jobs is None else jobs)


def write_outputs(out: Path, doc: dict[str, Any], data: dict[str, Any], *, command: str,
                  figures: bool = True, timings: Timings | None = None,
                  jobs: int | None = None) -> None:
    """Write ``metrics.json``, ``figures/`` and ``report.md`` into ``out``."""
    from experiments.report import render_report

    start = time.perf_counter()
    (out / "metrics.json").write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n",
                                      encoding="utf-8")
    t_metrics = time.perf_counter()
    fig_paths: list[Path] = []
    if figures:
        fig_dir = out / "figures"
        if fig_dir.exists():
            shutil.rmtree(fig_dir)
        fig_paths = make_figures(doc, data, fig_dir, jobs=jobs)
    t_figures = time.perf_counter()
    rel = [str(p.relative_to(out)) for p in fig_paths]
    (out / "report.md").write_text(render_report(doc, figures=rel, command=command),
                                   encoding="utf-8")
    if timings is not None:
        timings.metrics_s += t_metrics - start
        timings.figures_s = t_figures - t_metrics
        timings.report_s = time.perf_counter() - t_figures


def _swap_into(tmp: Path, out: Path) -> None:
    """Move the pipeline outputs from ``tmp`` into ``out``, replacing every previous
    pipeline output there (:data:`OUTPUTS`); other files are left alone."""
    out.mkdir(parents=True, exist_ok=True)
    for name in OUTPUTS:  # an output this pipeline did not make (no figures) goes too
        src, dst = tmp / name, out / name
        if dst.is_dir() and not dst.is_symlink():
            shutil.rmtree(dst)
        elif dst.exists() or dst.is_symlink():
            dst.unlink()
        if src.exists():
            os.replace(src, dst)
    shutil.rmtree(tmp, ignore_errors=True)


def run_pipeline(scenarios: Sequence[Scenario], out: Path, *, command: str,
                 controllers: Sequence[str] | None = None, figures: bool = True,
                 table2_scenario: str | None = None, jobs: int | None = None,
                 progress: Progress | None = _stderr) -> tuple[dict[str, Any], Timings]:
    """Run, record, analyse and report ``scenarios`` into ``out`` (all or nothing)."""
    start = time.perf_counter()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise PipelineError(f"--out: {out} exists and is not a directory")
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    timings = Timings()
    try:
        tmp.mkdir(parents=True)
        bags, timings.runs = run_scenarios(scenarios, tmp / "bags", controllers=controllers,
                                           jobs=jobs, progress=progress)
        t0 = time.perf_counter()
        doc, data = analyse_bags(bags, tmp, table2_scenario=table2_scenario, command=command)
        timings.metrics_s = time.perf_counter() - t0
        write_outputs(tmp, doc, data, command=command, figures=figures, timings=timings,
                      jobs=jobs)
        _swap_into(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    timings.total_s = time.perf_counter() - start
    if progress is not None:
        progress(f"wrote {out}/: {len(timings.runs)} bags, metrics.json, report.md"
                 f"{', figures/' if figures else ''} in {timings.total_s:.1f} s")
    return doc, timings


def reproduce(out: str | Path, *, extra_table_i: bool = True, figures: bool = True,
              jobs: int | None = None,
              progress: Progress | None = _stderr) -> tuple[dict[str, Any], Timings]:
    """The paper reproduction into ``out`` (see the module docstring)."""
    shipped = shipped_scenarios()
    missing = [n for n in REPRODUCTION if n not in shipped]
    if missing:
        raise PipelineError(f"shipped scenario {missing[0]!r} not found in {scenario_dir()}")
    scenarios = [load_scenario(shipped[n]) for n in REPRODUCTION]
    if extra_table_i:
        scenarios.append(table_i_variant(scenarios[1]))
    command = f"heli-experiments reproduce --out {out}"
    return run_pipeline(scenarios, Path(out), command=command, figures=figures,
                        table2_scenario=REPRODUCTION[1], jobs=jobs, progress=progress)
