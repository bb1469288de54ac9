"""The node graph's runs of a scenario: one ROS 2 parameter file per run, and the
results directory's ``metrics.json`` once the runs are recorded (``scripts/``).

A graph run runs one of a scenario's controllers (``docs/graph.md``). Its parameter file
(``NODE: {ros__parameters: {...}}``, as ``--params-file`` reads it) gives each node of
the run exactly what the in-process runner would build: the loop's nodes what
:func:`experiments.graph_parameters.loop_parameters` gives them (the simulator the
scenario's plant, the controller node its resolved configuration, the scenario node the
scenario and controller, ``mode`` and ``use_sim_time``: what ``heli_loop`` and the graph
tests run), and the recorder the scenario and controller names. The shell scripts call::

    python -m experiments.graph_plan plan SCENARIO PARAMS_DIR [--controller NAME]...
        [--mode lockstep|realtime]
    python -m experiments.graph_plan table-i SCENARIO FILE
    python -m experiments.graph_plan replay BAG SPEC FILE
    python -m experiments.graph_plan compare RECORDED_BAG REPLAYED_BAG
    python -m experiments.graph_plan metrics OUT [--table2 SCENARIO]

``plan`` prints one line per run: ``RUN<TAB>CONTROLLER<TAB>NODE<TAB>PARAMS_FILE`` (``NODE``
is the controller node's name, ``CONTROLLER`` the executable's package). A bad scenario
or controller name prints one line ``graph_plan: error: ...`` and exits 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from experiments.analysis import analyse_bag, metrics_document
from experiments.graph_parameters import loop_parameters, parameter_file_text
from experiments.runner import build_controller, plain, run_name
from experiments.scenario_file import is_name, resolve_scenario
from experiments.variants import table_i_variant
from heli_contract.atomic_files import write_text_atomically

__all__ = ["CONTROLLER_PACKAGES", "run_parameters", "write_metrics", "write_plan",
           "write_table_i"]

#: The package and executable of each controller type's node, and its default node name.
CONTROLLER_PACKAGES: dict[str, tuple[str, str, str]] = {
    "epsac": ("epsac_controller", "epsac_node", "epsac"),
    "lqr": ("lqr_controller", "lqr_node", "lqr"),
}


class PlanError(ValueError):
    """A scenario, controller or mode a graph run cannot use (the message says why)."""


#: The recorder node's name (``recorder_node``'s default).
RECORDER_NODE_NAME = "recorder"


def run_parameters(scenario_arg: str, controller: str, mode: str) -> dict[str, dict[str, Any]]:
    """Every node's parameters of one graph run, ``{node: {parameter: value}}``: the loop's
    (:func:`experiments.graph_parameters.loop_parameters`: ``heli_sim``, the controller's
    node, ``scenario_node``, as ``heli_loop`` and the graph tests run them) and the
    recorder's (the scenario and the controller's name, for ``run.yaml``).

    ``scenario_arg`` is what the scenario node and recorder are given (a shipped name or
    an absolute file path).

    Raises:
        ScenarioError: A mode, plant or controller value the graph cannot use.
    """
    nodes = loop_parameters(scenario_arg, controller, mode)
    nodes[RECORDER_NODE_NAME] = {"scenario": scenario_arg, "controller_name": controller}
    return nodes


def write_plan(scenario_text: str, params_dir: Path, *, controllers: Sequence[str] = (),
               mode: str = "lockstep") -> list[tuple[str, str, str, Path]]:
    """Write each run's parameter file into ``params_dir``: ``(run, package, node, file)``
    per run, in the scenario's order (only the ``controllers`` named, if any).

    Raises:
        PlanError / ScenarioError: see :func:`run_parameters`; a name not among the
            scenario's controllers.
    """
    scenario = resolve_scenario(scenario_text)
    arg = scenario_text if is_name(scenario_text) else str(Path(scenario_text).resolve())
    known = [c.name for c in scenario.controllers]
    missing = [c for c in controllers if c not in known]
    if missing:
        raise PlanError(f"--controller: {missing[0]!r} is not a controller of"
                        f" {scenario.name} (has: {', '.join(known)})")
    params_dir.mkdir(parents=True, exist_ok=True)
    plan = []
    for spec in scenario.controllers:
        if controllers and spec.name not in controllers:
            continue
        if spec.type not in CONTROLLER_PACKAGES:
            raise PlanError(f"controller {spec.name!r}: type {spec.type!r} has no node")
        run = run_name(scenario, spec)
        path = params_dir / f"{run}.yaml"
        text = parameter_file_text(run_parameters(arg, spec.name, mode),
                                   comment=f"graph run {run} ({mode}): graph_plan plan")
        write_text_atomically(path, text)
        package, _, node = CONTROLLER_PACKAGES[spec.type]
        plan.append((run, package, node, path))
    return plan


def write_table_i(scenario_text: str, path: Path) -> Path:
    """Write the scenario's Table I variant (:func:`experiments.variants.table_i_variant`)
    as a scenario file at ``path``."""
    variant = table_i_variant(resolve_scenario(scenario_text))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(path, yaml.safe_dump(plain(variant.as_dict()), sort_keys=False))
    return path


def write_replay(bag: Path, text: str, path: Path) -> tuple[str, str, str]:
    """Write the parameter file of a counterfactual through nodes: ``bag_player`` playing
    ``bag`` in lockstep into the controller ``text`` (``--controller SPEC``,
    :func:`experiments.controller_spec.choose_controller`, at the bag's ``Ts``), recorded
    by ``recorder``. Returns ``(run name, package, node)``."""
    from experiments.bag_reader import read_run_bag
    from experiments.controller_spec import choose_controller
    from experiments.counterfactual import counterfactual_name
    from experiments.scenario_file import scenario_from_mapping

    info = read_run_bag(bag).info or {}
    if info.get("scenario") is None:
        raise PlanError(f"{bag}: no run.yaml with the scenario (its Ts and controller)")
    scenario = scenario_from_mapping(info["scenario"], source=f"{bag / 'run.yaml'}#scenario")
    spec = choose_controller(text, Ts=scenario.Ts, recorded=scenario.controllers[0])
    if spec.type not in CONTROLLER_PACKAGES:
        raise PlanError(f"--controller: type {spec.type!r} has no node")
    controller, _ = build_controller(spec, scenario)
    package, _, node = CONTROLLER_PACKAGES[spec.type]
    doc = {
        node: {"ros__parameters": {**{k: plain(v) for k, v in
                                      controller.config.as_parameters().items()},
                                   "mode": "lockstep"}},
        "bag_player": {"ros__parameters": {
            "bag": str(bag.resolve()), "mode": "lockstep", "wait_for_subscribers": 1,
            "topics": ["clock", "joint_states", "setpoint", "disturbance"]}},
        "recorder": {"ros__parameters": {"controller_name": spec.name}},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(path, yaml.safe_dump(doc, sort_keys=False))
    return counterfactual_name(bag, spec.name), package, node


def command_difference(recorded: Path, replayed: Path) -> float:
    """The largest ``|motor_voltages|`` difference (V) between two bags, sample by sample
    over the samples both hold."""
    import numpy as np

    from experiments.bag_reader import read_run_bag

    a, b = read_run_bag(recorded), read_run_bag(replayed)
    common, ia, ib = np.intersect1d(a.command_stamps_ns, b.command_stamps_ns,
                                    return_indices=True)
    if common.size == 0:
        raise PlanError(f"{replayed}: no motor_voltages at the stamps of {recorded}")
    return float(np.max(np.abs(a.command[ia] - b.command[ib])))


def write_metrics(out: Path, *, table2_scenario: str | None = None) -> Path:
    """``OUT/metrics.json`` of every bag under ``OUT/bags/`` (as ``heli-experiments
    reproduce`` writes it), for ``heli-experiments report OUT``."""
    bags = sorted(p for p in (out / "bags").iterdir() if (p / "metadata.yaml").exists())
    if not bags:
        raise PlanError(f"{out}/bags: no bag directory")
    entries = [(bag.name, analyse_bag(bag, base=out)[1]) for bag in bags]
    doc = metrics_document(entries, table2_scenario=table2_scenario)
    path = out / "metrics.json"
    write_text_atomically(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="graph_plan", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan")
    p.add_argument("scenario")
    p.add_argument("params_dir", type=Path)
    p.add_argument("--controller", action="append", default=[])
    p.add_argument("--mode", default="lockstep")
    v = sub.add_parser("table-i")
    v.add_argument("scenario")
    v.add_argument("file", type=Path)
    r = sub.add_parser("replay")
    r.add_argument("bag", type=Path)
    r.add_argument("spec")
    r.add_argument("file", type=Path)
    d = sub.add_parser("compare")
    d.add_argument("recorded", type=Path)
    d.add_argument("replayed", type=Path)
    m = sub.add_parser("metrics")
    m.add_argument("out", type=Path)
    m.add_argument("--table2", default=None)
    args = parser.parse_args(argv)
    try:
        if args.command == "plan":
            for run, package, node, path in write_plan(args.scenario, args.params_dir,
                                                       controllers=args.controller,
                                                       mode=args.mode):
                print(f"{run}\t{package}\t{node}\t{path}")
        elif args.command == "replay":
            print("\t".join(write_replay(args.bag, args.spec, args.file)))
        elif args.command == "compare":
            print(f"{command_difference(args.recorded, args.replayed):.3g}")
        elif args.command == "table-i":
            print(write_table_i(args.scenario, args.file))
        else:
            print(write_metrics(args.out, table2_scenario=args.table2))
    except (ValueError, OSError) as err:
        print(f"graph_plan: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
