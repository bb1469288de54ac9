"""``heli-experiments counterfactual``: what another controller would have commanded, fed a
recorded bag's measurements and setpoints open loop, written as a bag with its figure.

:func:`counterfactual` reads the bag (:func:`experiments.bag.read_run_bag`; ``Ts``, the
scenario and the recorded controller from its ``run.yaml``), chooses the controller
(:mod:`experiments.controller_spec`) and runs :func:`experiments.open_loop.open_loop`.
:func:`write_counterfactual` writes ``DIR/<bag>__counterfactual__<controller>/``: the
recorded ``clock``, ``joint_states``, ``setpoint`` and ``disturbance``, the
counterfactual ``motor_voltages`` and ``diagnostics``, a ``run.yaml`` saying what it is,
and in it the figure of the recorded against the counterfactual voltages (PNG and PDF).

A bag without ``run.yaml`` (recorded from the graph) is read too: ``Ts`` is then its
``joint_states`` spacing, and there is no recorded controller or scheduled change.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bag import read_run_bag
from experiments.controller_spec import choose_controller, with_controller
from experiments.open_loop import open_loop
from experiments.recording import write_bag_directory
from experiments.rundata import RunData
from experiments.runner import plain
from experiments.scenario import ControllerSpec, Event, Scenario, ScenarioError
from experiments.scenario_file import scenario_from_mapping
from heli_contract.controller import make_controller

__all__ = [
    "FIGURE",
    "FORMAT",
    "SEMANTICS",
    "Counterfactual",
    "CounterfactualError",
    "counterfactual",
    "counterfactual_name",
    "draw_counterfactual",
    "write_counterfactual",
]

FORMAT = "heli-experiments/counterfactual/1"
#: The figure's file name (PNG; a PDF beside it) inside the counterfactual's bag directory.
FIGURE = "counterfactual_voltages.png"
SEMANTICS = (
    "open loop: at each t_k but the last the controller was given the recorded joint_states"
    " (the measurement it declares) and the recorded setpoint in force, and its answer is"
    " motor_voltages at t_k; the plant never received these commands, so joint_states,"
    " setpoint, disturbance and clock are the recorded run's (its tracking metrics are the"
    " recorded controller's; the input metrics are this controller's)")
_HEADER = ("# Written by heli-experiments counterfactual: another controller's commands fed"
           " the recorded measurements, open loop (not a run of it).")


class CounterfactualError(ValueError):
    """A bag that cannot be fed to a controller (the message names it and why)."""


@dataclass
class Counterfactual:
    """A computed counterfactual, not yet written.

    Attributes:
        name: ``<bag>__counterfactual__<controller>``.
        bag: The recorded bag directory.
        recorded: The recorded run.
        data: The recorded run with the controller's commands.
        diagnostics: The controller's diagnostics of each command.
        controller: The controller (``params`` = its full configuration).
        scenario: The recorded scenario with this controller (``None`` without ``run.yaml``).
        text: ``--controller`` as given.
        parameter_changes: Whether the recorded scheduled changes were applied.
    """

    name: str
    bag: Path
    recorded: RunData
    data: RunData
    diagnostics: list[dict[str, Any]]
    controller: ControllerSpec
    scenario: Scenario | None
    text: str
    parameter_changes: bool

    def largest_difference(self) -> tuple[float, float]:
        """The largest ``|V_counterfactual - V_recorded|`` of each input over the samples
        both answered, V."""
        _, mine, theirs = np.intersect1d(self.data.command_stamps_ns,
                                         self.recorded.command_stamps_ns, return_indices=True)
        if mine.size == 0:
            return math.nan, math.nan
        worst = np.max(np.abs(self.data.command[mine] - self.recorded.command[theirs]), axis=0)
        return float(worst[0]), float(worst[1])

    def run_yaml(self) -> dict[str, Any]:
        """The content of its ``run.yaml``."""
        info = self.recorded.info or {}
        changes = [ev for ev in (info.get("scenario") or {}).get("events") or ()
                   if isinstance(ev, dict) and ev.get("kind") == "parameters"]
        scenario_doc = None
        if self.scenario is not None:  # never compared with Table II: not this run's errors
            scenario_doc = plain(self.scenario.as_dict())
            scenario_doc.pop("table2_window", None)
        scenario_name = info.get("scenario_name")
        return {
            "format": FORMAT,
            "run": self.name,
            "scenario_name": f"{scenario_name}__counterfactual" if scenario_name else None,
            "controller_name": self.controller.name,
            "semantics": SEMANTICS,
            "counterfactual": {
                "of_bag": self.bag.name,
                "of_run": info.get("run", self.bag.name),
                "recorded_controller": info.get("controller"),
                "controller_argument": self.text,
                "parameter_changes": ("none recorded" if not changes else
                                      "applied" if self.parameter_changes else "left out"),
            },
            "plant": info.get("plant"),
            "controller": {"name": self.controller.name, "type": self.controller.type,
                           "config": plain(dict(self.controller.params))},
            "scenario": scenario_doc,
        }


def counterfactual_name(bag: Path, controller: str) -> str:
    """The counterfactual's bag directory name: ``<bag>__counterfactual__<controller>``."""
    return f"{bag.name}__counterfactual__{controller}"


def _sampling_time(recorded: RunData, bag: Path) -> float:
    """A bag without ``run.yaml``: its ``joint_states`` spacing, if uniform (to 1 µs)."""
    spacing = np.diff(recorded.stamps_ns) * 1e-9
    Ts = float(np.median(spacing))
    if float(np.max(np.abs(spacing - Ts))) > 1e-6:
        raise CounterfactualError(
            f"{bag}: no run.yaml and its joint_states are not evenly spaced ({spacing.min():g}"
            f" to {spacing.max():g} s), so its sampling time is unknown")
    return Ts


def counterfactual(bag: str | Path, text: str, *, name: str | None = None,
                   parameter_changes: bool = True, out: str | Path | None = None
                   ) -> Counterfactual:
    """The counterfactual of the bag directory ``bag`` with the controller ``text``
    (``--controller SPEC``; ``name``: ``--name``). With ``out``, a target
    :func:`write_counterfactual` would refuse is refused before anything is computed.

    Raises:
        BagError: Not a bag of the contract.
        ControllerChoiceError: ``text`` is refused (naming the field or parameter).
        CounterfactualError: The bag's sampling time is unknown; the target is refused.
        ScenarioError: The bag's ``run.yaml`` scenario is refused.
    """
    bag = Path(bag)
    recorded = read_run_bag(bag)
    info = recorded.info or {}
    scenario = None
    if info.get("scenario") is not None:
        scenario = scenario_from_mapping(info["scenario"], source=f"{bag / 'run.yaml'}#scenario")
    Ts = scenario.Ts if scenario is not None else _sampling_time(recorded, bag)
    own = scenario.controllers[0] if scenario is not None else None
    spec = choose_controller(text, Ts=Ts, recorded=own, name=name)
    replaced = None
    if scenario is not None:
        replaced = with_controller(scenario, spec, text, parameter_changes=parameter_changes)
    cf_name = counterfactual_name(bag, spec.name)
    if out is not None:
        _check_target(Path(out), cf_name)
    controller = make_controller(spec.type, spec.params)
    try:
        data, diagnostics = open_loop(recorded, controller, Ts, replaced)
    except ValueError as err:
        if isinstance(err, ScenarioError):
            raise
        raise CounterfactualError(f"{bag}: {err}") from None
    data.name = cf_name
    return Counterfactual(cf_name, bag, recorded, data, diagnostics, spec, replaced, text,
                          parameter_changes)


def _limits(info: dict[str, Any]) -> tuple[tuple[float, float], tuple[float, float]]:
    from heli_contract import paper

    config = (info.get("plant") or {}).get("config") or {}
    lo, hi = config.get("v_min", paper.V_MIN), config.get("v_max", paper.V_MAX)
    return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))


def _shades(scenario: Scenario | None) -> list[Any]:
    from experiments.figures import Shade

    events = scenario.events if scenario is not None else ()
    return [Shade(ev.at, ev.at + (ev.duration or 0.0),
                  f"{ev.axis} disturbance torque {ev.value:g} N·m")
            for ev in events if isinstance(ev, Event) and ev.kind == "disturbance"]


def draw_counterfactual(cf: Counterfactual, path: Path) -> Path:
    """The figure of the recorded against the counterfactual motor voltages, applied and
    requested (a clipping controller's request dotted), at ``path`` (PNG, a PDF beside it)."""
    from experiments.figures import FigureRun, control_figure, save_figure

    info = cf.recorded.info or {}
    own = (info.get("controller") or {}).get("name") or "controller"
    scenario = (info.get("scenario") or {})
    label = ((scenario.get("controllers") or [{}])[0].get("label")) or own
    runs = [FigureRun(cf.recorded, f"recorded: {label}"),
            FigureRun(cf.data, f"counterfactual: {cf.controller.legend}")]
    fig = control_figure(runs, title=f"Counterfactual (open loop) — {cf.bag.name}: recorded vs"
                         f" {cf.controller.name}",
                         limits=_limits(info), requested=True, shades=_shades(cf.scenario))
    return save_figure(fig, path)


def _check_target(out: Path, name: str) -> Path:
    """``out/name``, refused if ``out`` is no directory or ``out/name`` exists."""
    if out.exists() and not out.is_dir():
        raise CounterfactualError(f"--out {out}: exists and is not a directory")
    path = out / name
    if path.exists():
        raise CounterfactualError(f"{path}: exists already (a bag is never overwritten);"
                                  " remove it or give another --out or --name")
    return path


def write_counterfactual(cf: Counterfactual, out: str | Path, *,
                         figure: bool = True) -> Path:
    """Write ``out/<cf.name>/`` (bag, ``run.yaml`` and, with ``figure``, the figure
    :data:`FIGURE` with a PDF beside it).

    Returns:
        The bag directory. Nothing is left behind if writing fails or is interrupted.

    Raises:
        CounterfactualError: ``out`` is not a directory, or the bag directory exists.
    """
    out = Path(out)
    path = _check_target(out, cf.name)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CounterfactualError(f"--out {out}: cannot write there:"
                                  f" {err.strerror or err}") from None
    write_bag_directory(path, cf.data, cf.diagnostics, controller_type=cf.controller.type,
                        run_yaml=cf.run_yaml(), header=_HEADER)
    try:
        if figure:
            draw_counterfactual(cf, path / FIGURE)
    except BaseException:
        shutil.rmtree(path, ignore_errors=True)
        raise
    return path

