"""Metrics of recorded runs, from their bag directories only, and the ``metrics.json`` document.

Each bag is read back (:func:`experiments.bag.read_run_bag`); its windows, limits and
scenario facts come from the ``run.yaml`` beside it (or from the caller for a bag made
elsewhere). The document holds every run, every window and both conventions, plus the
top-level ``table2`` list compared with the paper's Table II.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bag import read_run_bag
from experiments.metrics import EmptyWindowError, run_metrics
from experiments.rundata import RunData

__all__ = [
    "TABLE2_CONTROLLERS",
    "analyse_bag",
    "metrics_document",
    "table2_entries",
]

#: Table II's controllers, in the paper's row order.
TABLE2_CONTROLLERS: tuple[str, str, str] = (
    "solidary-clipping", "selfish-constrained", "solidary-constrained")
METRICS_FORMAT = "heli-experiments/metrics/1"


def _paper_limits() -> tuple[tuple[float, float], tuple[float, float]]:
    from heli_contract import paper

    return tuple(paper.V_MIN), tuple(paper.V_MAX)  # type: ignore[return-value]


def analyse_bag(bag: str | Path, *, windows: Mapping[str, tuple[float, float]] | None = None,
                base: str | Path | None = None) -> tuple[RunData, dict[str, Any]]:
    """Read one bag and compute its metrics entry.

    Args:
        bag: The bag directory.
        windows: Named windows ``[t0, t1)`` in s; default: the scenario's (from
            ``run.yaml``) or, for a bag without one, the whole bag as ``full``.
        base: Directory the entry's ``bag`` path is written relative to.

    Returns:
        The run's signals and its ``metrics.json`` entry.

    Raises:
        BagError: The bag cannot be read as a run.
        EmptyWindowError: A window holds no sample of the bag (it names bag and window).
    """
    bag = Path(bag)
    data = read_run_bag(bag)
    info = data.info or {}
    scenario = info.get("scenario") or {}
    plant_cfg = (info.get("plant") or {}).get("config") or {}
    default_min, default_max = _paper_limits()
    v_min = tuple(plant_cfg.get("v_min", default_min))
    v_max = tuple(plant_cfg.get("v_max", default_max))
    if windows is None:
        windows = {k: (float(v[0]), float(v[1]))
                   for k, v in (scenario.get("windows") or {}).items()}
        if not windows:
            windows = {"full": (float(data.t[0]), float(data.t[-1]) + data.Ts)}
    try:
        metrics = run_metrics(data, windows, v_min=v_min, v_max=v_max)
    except EmptyWindowError as err:
        raise EmptyWindowError(err.t0, err.t1, err.covered, name=err.name,
                               source=str(bag)) from None
    controller = info.get("controller") or {}
    solve = data.solve_time_s[np.isfinite(data.solve_time_s)]
    rel = str(bag.relative_to(base)) if base is not None and bag.is_relative_to(base) else str(bag)
    entry: dict[str, Any] = {
        "bag": rel,
        "scenario": info.get("scenario_name", scenario.get("name")),
        "controller": info.get("controller_name", controller.get("name", data.name)),
        "controller_type": controller.get("type"),
        "label": (scenario.get("controllers") or [{}])[0].get("label"),
        "plant_parameter_set": (info.get("plant") or {}).get("parameter_set"),
        "Ts": data.Ts,
        "duration": data.duration,
        "samples": int(data.stamps_ns.size),
        "limits": {"v_min": list(v_min), "v_max": list(v_max)},
        "events": scenario.get("events", []),
        # Only windows computed here (``--window`` replaces the scenario's).
        "table2_window": scenario.get("table2_window") if scenario.get("table2_window")
        in metrics else None,
        "zoom_window": scenario.get("zoom_window") if scenario.get("zoom_window")
        in metrics else None,
        "solve_time_s": ({"mean": float(solve.mean()), "max": float(solve.max())}
                         if solve.size else None),
        "windows": metrics,
    }
    return data, entry


def table2_entries(runs: Mapping[str, Mapping[str, Any]],
                   scenario: str | None = None) -> list[dict[str, Any]]:
    """The ``table2`` list: one object per Table II controller found among ``runs``.

    Args:
        runs: ``metrics.json`` run entries by run name.
        scenario: Take the runs of this scenario (default: the first scenario that has a
            run of a Table II controller with a ``table2_window``).
    """
    candidates = [(name, e) for name, e in runs.items()
                  if e.get("controller") in TABLE2_CONTROLLERS and e.get("table2_window")]
    if scenario is None and candidates:
        scenario = candidates[0][1].get("scenario")
    out = []
    for controller in TABLE2_CONTROLLERS:
        for name, e in candidates:
            if e.get("controller") == controller and e.get("scenario") == scenario:
                window = e["windows"][e["table2_window"]]
                total = window["indices"]["paper"]["total"]
                out.append({"controller": controller, "run": name, "ISE": total["ISE"],
                            "IAE": total["IAE"], "ITAE": total["ITAE"],
                            "window": [window["t0"], window["t1"]], "convention": "paper",
                            "scenario": scenario})
                break
    return out


def metrics_document(entries: Sequence[tuple[str, dict[str, Any]]], *,
                     table2_scenario: str | None = None,
                     command: str | None = None) -> dict[str, Any]:
    """The ``metrics.json`` document for run entries ``[(run name, entry), ...]``."""
    from heli_contract import paper

    runs = dict(entries)
    by_scenario: dict[str, list[dict[str, Any]]] = {}
    for scen in dict.fromkeys(e.get("scenario") for e in runs.values()):
        if scen is not None:
            rows = table2_entries(runs, scen)
            if len(rows) == len(TABLE2_CONTROLLERS):
                by_scenario[scen] = rows
    return {
        "format": METRICS_FORMAT,
        "command": command,
        "conventions": {
            "paper": "sums over the window's samples, errors in rad, time weight = absolute"
                     " sim time t_k: ISE = sum e^2, IAE = sum |e|, ITAE = sum t_k |e|"
                     " (Table II's convention, docs/paper-errata.md §8)",
            "integral": "left-rectangle integrals, time from the window start t0:"
                        " ISE = Ts sum e^2, IAE = Ts sum |e|, ITAE = Ts sum (t_k - t0) |e|",
            "window": "samples with t0 <= t_k < t1; e = setpoint - measured angle, per axis;"
                      " total = pitch + yaw",
        },
        "table2": table2_entries(runs, table2_scenario),
        "table2_by_scenario": by_scenario,
        "paper_table2": [{"controller": c, **dict(paper.TABLE_II[c])} for c in TABLE2_CONTROLLERS],
        "runs": runs,
    }

