"""A controller fed a recorded run's measurements and setpoints, open loop.

The counterfactual of a recorded run (``heli-experiments counterfactual``): at each sample
``t_k`` but the last, the controller gets the recorded measurement (what it declares:
``joint_states`` angles, or angles and rates) and the recorded setpoint in force, and
answers as it would have; nothing of its answer reaches the plant, so the measurements
that follow stay the recorded ones. The controller's own memory (EPSAC's past inputs and
noise filters, the LQR's integrator) follows its own commands, as it would on the graph.
The recorded run's scheduled parameter changes are applied before the step of their
sample, as :func:`experiments.runner.run_controller` applies them.

Fed its own recorded run, a controller answers with the recorded commands exactly: the
one-step semantics of the runner are those of this loop with the plant's state in place
of the record.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from experiments.parameter_changes import scheduled_changes
from experiments.rundata import RunData
from experiments.runner import apply_parameter_change, diagnostic_columns
from experiments.scenario import Scenario
from heli_contract.controller import Controller

__all__ = ["open_loop", "sample_indices"]


def sample_indices(run: RunData, Ts: float) -> np.ndarray:
    """The sample number ``k = t_k / Ts`` of each ``joint_states`` stamp of ``run``.

    Raises:
        ValueError: A stamp further than 1 µs from a multiple of ``Ts``, or two stamps on
            one sample (the run is not sampled at ``Ts``).
    """
    steps = run.rel_stamps_ns * 1e-9 / Ts
    k = np.rint(steps).astype(np.int64)
    worst = float(np.max(np.abs(steps - k))) * Ts
    if worst > 1e-6:
        raise ValueError(f"joint_states: stamps up to {worst:.3g} s off the samples of"
                         f" Ts={Ts!r} s")
    if np.any(np.diff(k) < 1):
        raise ValueError(f"joint_states: two stamps on one sample of Ts={Ts!r} s")
    return k


def open_loop(recorded: RunData, controller: Controller, Ts: float,
              scenario: Scenario | None = None) -> tuple[RunData, list[dict[str, Any]]]:
    """``controller`` fed ``recorded``'s measurements and setpoints (module docstring).

    Args:
        recorded: The recorded run (read from its bag).
        controller: A freshly built controller, at the recorded ``Ts``.
        Ts: The sampling time, s.
        scenario: The recorded scenario with this controller as its one controller; its
            scheduled parameter changes are applied (``None``: none).

    Returns:
        ``recorded`` with the commands, requested voltages and solve times replaced by the
        controller's answers (one per ``joint_states`` sample but the last, stamped with
        it), and the controller's ``diagnostics.as_dict()`` of each answer.

    Raises:
        ValueError: ``recorded`` is not sampled at ``Ts`` (:func:`sample_indices`).
        ScenarioError: A scheduled change the controller refuses.
    """
    samples = sample_indices(recorded, Ts)
    changes: Mapping[int, Mapping[str, Any]] = {}
    if scenario is not None:
        changes = scheduled_changes(scenario, scenario.controllers[0].name)
    n = recorded.stamps_ns.size - 1
    if controller.measurement == "state":
        measured = np.hstack([recorded.position, recorded.velocity])
    else:
        measured = recorded.position
    command = np.empty((n, 2))
    diagnostics: list[dict[str, Any]] = []
    for i in range(n):
        k = int(samples[i])
        if k in changes and scenario is not None:
            apply_parameter_change(controller, changes[k], scenario, k)
        command[i] = controller.step(measured[i], recorded.setpoint[i])
        diagnostics.append(controller.diagnostics.as_dict())
    requested, solve = diagnostic_columns(diagnostics)
    data = dataclasses.replace(recorded, command_stamps_ns=recorded.stamps_ns[:-1].copy(),
                               command=command, requested=requested, solve_time_s=solve,
                               info={})
    return data, diagnostics
