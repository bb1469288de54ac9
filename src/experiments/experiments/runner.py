"""Deterministic in-process closed-loop runs of a scenario.

One step has the semantics the node graph uses (``docs/experiments.md``): the state
published at ``t_k`` (measured angles, velocities) and the setpoint in force at ``t_k``
yield the controller's command, which the plant applies, together with the disturbance
in force at ``t_k``, over ``[t_k, t_k+1)`` (zero-order hold). Setpoints and disturbances
are held between events. No clock, no threads, no randomness beyond the plant's own
seeded noise (off by default): a run is a pure function of its scenario.

The cores are used as they are: :mod:`heli_sim` for the plant, and the controller
types of the registry (:mod:`heli_contract.controller`: ``epsac``, ``lqr``) through the
controller interface, each given the measurement it declares. A scheduled parameter
change at ``t_k`` (a ``parameters`` event) is applied with ``reconfigure`` before step
``k``, so sample ``k`` is the first the new values compute (``docs/graph.md``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from experiments.parameter_changes import changed_fields, scheduled_changes
from experiments.rundata import RunData
from experiments.scenario import (
    ControllerSpec,
    Event,
    ParameterEvent,
    Scenario,
    ScenarioError,
    scenario_signals,
)
from heli_contract.controller import CONTROLLER_TYPES, Controller, make_controller
from heli_contract.validation import FieldError

if TYPE_CHECKING:
    from heli_sim import HeliPlant

__all__ = [
    "RUN_FORMAT",
    "SEMANTICS",
    "PreparedRun",
    "RunResult",
    "apply_parameter_change",
    "build_controller",
    "build_plant",
    "diagnostic_columns",
    "plain",
    "prepare_run",
    "run_controller",
    "run_name",
]


#: ``format`` of a bag directory's ``run.yaml``.
RUN_FORMAT = "heli-experiments/run/1"
#: ``semantics`` of ``run.yaml``: what one step of a run is.
SEMANTICS = (
    "the state published at t_k (joint_states) and the setpoint in force at t_k yield the"
    " command (motor_voltages at t_k), applied with the disturbance in force at t_k over"
    " [t_k, t_k+1) (zero-order hold); setpoint and disturbance are published at t_0 and on"
    " change, and held")


def run_name(scenario: Scenario, controller: ControllerSpec) -> str:
    """The run's name, also its bag directory's name: ``<scenario>__<controller>``."""
    return f"{scenario.name}__{controller.name}"


def plain(value: Any) -> Any:
    """``value`` as plain YAML/JSON data: tuples to lists, numpy scalars and arrays to
    Python numbers and lists, mappings to dicts."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


@dataclass
class RunResult:
    """One finished run: the signals, the per-step diagnostics and what made them.

    Attributes:
        name: ``<scenario>__<controller>``.
        scenario: The scenario, holding this run's controller only, with the
            controller's parameters and the plant's values fully resolved.
        controller: The resolved controller spec (``params`` = the full configuration).
        data: Recorded signals (see :class:`~experiments.rundata.RunData`).
        diagnostics: The controller's ``diagnostics.as_dict()`` after each step.
        plant: ``{"parameter_set", "params", "config"}`` of the plant that ran.
        wall_s: Wall time of the closed-loop stepping (plant, controller, signal
            recording), s, without ``diagnostics_s``.
        diagnostics_s: Wall time spent collecting the controller's diagnostics dicts, s.
    """

    name: str
    scenario: Scenario
    controller: ControllerSpec
    data: RunData
    diagnostics: list[dict[str, Any]]
    plant: dict[str, Any]
    wall_s: float
    diagnostics_s: float = 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated time over wall time of the stepping."""
        return self.scenario.duration / self.wall_s if self.wall_s > 0 else math.inf

    def run_yaml(self) -> dict[str, Any]:
        """The content of the bag directory's ``run.yaml`` (deterministic: no timings)."""
        return {
            "format": RUN_FORMAT,
            "run": self.name,
            "scenario_name": self.scenario.name,
            "controller_name": self.controller.name,
            "semantics": SEMANTICS,
            "plant": plain(self.plant),
            "controller": {"name": self.controller.name, "type": self.controller.type,
                           "config": plain(self.controller.params)},
            "scenario": plain(self.scenario.as_dict()),
        }


def build_plant(scenario: Scenario) -> tuple[HeliPlant, dict[str, Any]]:
    """The :class:`heli_sim.HeliPlant` of ``scenario`` and its full description.

    Raises:
        ScenarioError: A plant override or limit is refused by :mod:`heli_sim`.
    """
    from heli_sim import HeliPlant, PlantConfig, parameter_set

    spec = scenario.plant
    try:
        params = parameter_set(spec.parameter_set, **dict(spec.overrides))
    except (ValueError, KeyError, TypeError) as err:
        key = _field_in(err, spec.overrides)
        raise ScenarioError(scenario.source, "plant.overrides", str(err), scenario.line_of(
            "plant", "overrides", *(() if key is None else (key,))), _value(err)) from None
    kwargs: dict[str, Any] = {"Ts": scenario.Ts}
    if spec.v_min is not None:
        kwargs["v_min"] = spec.v_min
    if spec.v_max is not None:
        kwargs["v_max"] = spec.v_max
    try:
        config = PlantConfig(**kwargs)
        plant = HeliPlant(params, config, x0=list(scenario.initial_state))
    except ValueError as err:
        key = _field_in(err, ("v_min", "v_max"))
        raise ScenarioError(scenario.source, "plant", str(err), scenario.line_of(
            "plant", *(() if key is None else (key,))), _value(err)) from None
    description = {
        "parameter_set": spec.parameter_set,
        "params": params.as_dict(),
        "config": plain(dataclasses.asdict(config)),
    }
    return plant, description


def _field_in(error: Exception, keys: Mapping[str, Any] | tuple[str, ...]) -> str | None:
    """The field a refusal names (:attr:`~heli_contract.validation.FieldError.field`) when
    it is one of ``keys``, else ``None``."""
    field = error.field if isinstance(error, FieldError) else None
    return field if field is not None and field in keys else None


def _value(error: Exception) -> object:
    return error.value if isinstance(error, FieldError) else None


def build_controller(spec: ControllerSpec, scenario: Scenario) -> tuple[Controller, dict[str, Any]]:
    """The controller of ``spec`` (its type from the registry of
    :mod:`heli_contract.controller`) and its full configuration (``config.as_dict()``).

    ``Ts`` defaults to the scenario's; a different ``Ts`` in ``params`` is refused.

    Raises:
        ScenarioError: The controller's configuration refuses a parameter (the message
            names the controller and the parameter; the line is the parameter's).
    """
    index = scenario.controllers.index(spec) if spec in scenario.controllers else 0
    field = f"controllers[{index}].params"
    params = dict(spec.params)

    def refuse(reason: str, key: str | None, value: object = None) -> ScenarioError:
        """A refusal naming the parameter (and its line) when it is one of ``params``."""
        path: tuple[str | int, ...] = ("controllers", index, "params")
        if key is not None:
            path = (*path, key)
        return ScenarioError(scenario.source, field + (f".{key}" if key else ""), reason,
                             scenario.line_of(*path), value)

    if "Ts" in params and params["Ts"] != scenario.Ts:
        raise refuse(f"{params['Ts']!r} s differs from the scenario's Ts={scenario.Ts!r} s",
                     "Ts", params["Ts"])
    params["Ts"] = scenario.Ts
    if spec.type not in CONTROLLER_TYPES:  # the validator only lets the known types through
        raise ScenarioError(scenario.source, f"controllers[{index}].type",
                            f"unknown controller type {spec.type!r}")
    try:
        controller = make_controller(spec.type, params)
    except (TypeError, ValueError) as err:
        raise refuse(f"{spec.name}: {err}", _field_in(err, params), _value(err)) from None
    return controller, plain(controller.config.as_dict())


def diagnostic_columns(diagnostics: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """The requested voltages ``(M, 2)`` (V) and solve times ``(M,)`` (s) of one
    diagnostics dict per command (NaN where a controller reports none)."""
    nan = math.nan
    requested = np.array([(d.get("requested_v_mp", nan), d.get("requested_v_my", nan))
                          for d in diagnostics], dtype=float).reshape(-1, 2)
    solve = np.array([d.get("solve_time_s", nan) for d in diagnostics], dtype=float)
    return requested, solve


@dataclass
class PreparedRun:
    """A run's freshly built plant and controller, with their full descriptions."""

    plant: HeliPlant
    plant_desc: dict[str, Any]
    controller: Controller
    config: dict[str, Any]


def prepare_run(scenario: Scenario, spec: ControllerSpec) -> PreparedRun:
    """Build (and so validate) the plant and controller of one run, without running it.

    Raises:
        ScenarioError: The plant or the controller refuses a value.
    """
    plant, plant_desc = build_plant(scenario)
    controller, config = build_controller(spec, scenario)
    return PreparedRun(plant, plant_desc, controller, config)


def run_controller(scenario: Scenario, spec: ControllerSpec,
                   prepared: PreparedRun | None = None) -> RunResult:
    """Run ``scenario`` in closed loop with the controller ``spec`` (deterministic).

    Records, for ``k = 0..N`` (``N = duration/Ts``), the measured angles and velocities
    at ``t_k`` and the setpoint and disturbance in force; for ``k = 0..N-1`` the command
    answering state ``k`` and the controller's diagnostics. The scenario's parameter
    changes for this controller are applied before the step of their sample.
    ``prepared`` (from :func:`prepare_run`, unused) saves building the plant and
    controller again.

    Raises:
        ScenarioError: A scheduled change the controller refuses (a scenario from the
            validator has had its changes checked already).
    """
    if prepared is None:
        prepared = prepare_run(scenario, spec)
    plant, plant_desc = prepared.plant, prepared.plant_desc
    controller, config = prepared.controller, prepared.config
    _, r, tau = scenario_signals(scenario)
    n = scenario.n_steps
    position = np.empty((n + 1, 2))
    velocity = np.empty((n + 1, 2))
    command = np.empty((n, 2))
    diagnostics: list[dict[str, Any]] = []
    full_state = controller.measurement == "state"
    step = controller.step
    r_rows = [tuple(row) for row in r.tolist()]
    tau_rows = [tuple(row) for row in tau.tolist()]
    changes = scheduled_changes(scenario, spec.name)
    clock = time.perf_counter
    diag_s = 0.0
    start = clock()
    for k in range(n):
        if changes and k in changes:
            apply_parameter_change(controller, changes[k], scenario, k)
        y = plant.measure()
        x = plant.state
        position[k] = y
        velocity[k] = x[2:]
        if full_state:
            v = step(np.array([y[0], y[1], x[2], x[3]]), r_rows[k])
        else:
            v = step(y, r_rows[k])
        t_diag = clock()
        diag = controller.diagnostics.as_dict()
        diagnostics.append(diag)
        diag_s += clock() - t_diag
        command[k] = v
        plant.step(v, tau_rows[k])
    position[n] = plant.measure()
    velocity[n] = plant.state[2:]
    wall = clock() - start - diag_s
    t_diag = clock()
    requested, solve = diagnostic_columns(diagnostics)
    diag_s += clock() - t_diag
    stamps = np.arange(n + 1, dtype=np.int64) * round(scenario.Ts * 1e9)
    name = run_name(scenario, spec)
    data = RunData(stamps_ns=stamps, position=position, velocity=velocity, setpoint=r,
                   disturbance=tau, command_stamps_ns=stamps[:-1].copy(), command=command,
                   requested=requested, solve_time_s=solve, name=name)
    resolved_spec = ControllerSpec(name=spec.name, type=spec.type, params=config,
                                   label=spec.label)
    resolved_plant = dataclasses.replace(
        scenario.plant, overrides=dict(plant_desc["params"]))
    resolved = dataclasses.replace(scenario, controllers=(resolved_spec,), plant=resolved_plant,
                                   events=_events_of(scenario, spec.name))
    return RunResult(name=name, scenario=resolved, controller=resolved_spec, data=data,
                     diagnostics=diagnostics, plant=plant_desc, wall_s=wall,
                     diagnostics_s=diag_s)


def apply_parameter_change(controller: Controller, values: Mapping[str, Any],
                           scenario: Scenario, k: int) -> None:
    """Set the parameters ``values`` (a scheduled change of ``scenario``) on ``controller``
    before it computes sample ``k``.

    Raises:
        ScenarioError: The controller refuses a value (naming the change's time).
    """
    try:
        controller.reconfigure(**changed_fields(controller.config, values))
    except (FieldError, TypeError, ValueError) as err:
        raise ScenarioError(scenario.source, "events", f"the parameter change at"
                            f" t = {k * scenario.Ts:g} s is refused: {err}") from None


def _events_of(scenario: Scenario, controller: str) -> tuple[Event | ParameterEvent, ...]:
    """The events of one controller's run: the signals, and the parameter changes meant
    for it (no longer restricted by name: its run has one controller)."""
    return tuple(dataclasses.replace(ev, controllers=None) if isinstance(ev, ParameterEvent)
                 else ev for ev in scenario.events
                 if not isinstance(ev, ParameterEvent) or ev.applies_to(controller))
