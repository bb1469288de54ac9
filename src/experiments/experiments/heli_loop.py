"""``heli_loop``: the whole control loop in one process (ROS 2 composition), ``docs/graph.md``.

The simulator (:class:`heli_sim.node.HeliSimNode`), one controller node
(:class:`epsac_controller.node.EpsacNode` or :class:`lqr_controller.node.LqrNode`, by the
type of the scenario's controller) and the scenario node
(:class:`experiments.scenario_node.ScenarioNode`) run on one executor
(:func:`node_runtime.run_nodes`)::

    heli_loop --scenario exp2_constrained --controller selfish-constrained
    heli_loop --scenario smoke --controller lqr --mode realtime \\
        --ros-args -p heli_sim:watchdog_timeout:=0.2 -p lqr:q_diag:="[...]"

Its own arguments choose the run: ``--scenario`` (a shipped name or a file),
``--controller`` (one of its controllers; default the first) and ``--mode`` (``lockstep`` or
``realtime``). From them :func:`experiments.graph_parameters.loop_parameters` derives every
node's parameters, so that a lockstep run equals the in-process run of that controller;
they go to the nodes as a parameter file with one section per node, placed before the
command line's ``--ros-args``, so ``-p NODE:NAME:=VALUE`` and ``--params-file`` given there
override them (later ones win, as in rcl). ``--print-parameters`` prints that file and
exits, for running the same loop with a process per node.

The process ends when the scenario node does: when the scenario is over it leaves the
executor's ``spin`` with ``SystemExit(0)`` (after a short linger), a refused parameter
change or a missing node with ``SystemExit("scenario_node: REASON")`` (status 1); the
executor stops, every node is destroyed, and the status is the process's. SIGINT/SIGTERM
stop it cleanly (status 0, as :func:`node_runtime.run_nodes`).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import node_runtime as rt
from epsac_controller.node import EpsacNode
from experiments.graph_parameters import (
    MODES,
    SCENARIO_NODE_NAME,
    loop_parameters,
    parameter_file_text,
)
from experiments.scenario import ScenarioError
from experiments.scenario_node import ScenarioNode
from experiments.scenario_node_parameters import SCENARIO_NODE_PARAMETERS
from heli_sim.node import HeliSimNode
from lqr_controller.node import LqrNode
from node_runtime.usage import node_arguments

__all__ = ["CONTROLLER_NODES", "PROG", "main"]

PROG = "heli_loop"

#: The controller node classes, by node name (the controller node of a run is the one
#: :func:`loop_parameters` gives parameters to).
CONTROLLER_NODES = {cls.NODE_NAME: cls for cls in (EpsacNode, LqrNode)}

_DEFAULT_SCENARIO = next(row.default for row in SCENARIO_NODE_PARAMETERS
                         if row.name == "scenario")

_OWN_OPTIONS = f"""\
The loop's nodes in one process: heli_sim_node, the scenario's controller (epsac_node or
lqr_node, by its type) and scenario_node, on one executor; exits when the scenario is
over (0) or fails (1, with the scenario node's reason).

{PROG}'s own arguments (outside --ros-args) choose the run; every node's parameters are
derived from them so that a lockstep run equals the in-process run, and -p NODE:NAME:=VALUE
after --ros-args overrides any of them:
  --scenario SCENARIO   shipped scenario name or scenario file (default {_DEFAULT_SCENARIO})
  --controller NAME     which of the scenario's controllers runs (default: its first)
  --mode MODE           {' or '.join(MODES)} (default lockstep)
  --print-parameters    print the nodes' parameter file for this run and exit (for a
                        process per node: each with --ros-args --params-file FILE)"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, add_help=False)
    parser.add_argument("-h", "--help", action="store_true")
    parser.add_argument("--scenario", default=_DEFAULT_SCENARIO)
    parser.add_argument("--controller", default="")
    parser.add_argument("--mode", choices=MODES, default="lockstep")
    parser.add_argument("--print-parameters", action="store_true")
    return parser


def main(args: Sequence[str] | None = None) -> int:
    """The ``heli_loop`` executable: the exit status (0: the scenario is over)."""
    argv = list(sys.argv if args is None else args)
    opts = _parser().parse_args(node_arguments(argv))  # outside --ros-args ... --
    if opts.help:
        return rt.run_nodes([HeliSimNode, EpsacNode, LqrNode, ScenarioNode], [PROG, "--help"],
                            name=PROG, description=_OWN_OPTIONS)
    try:
        nodes = loop_parameters(opts.scenario, opts.controller, opts.mode)
    except ScenarioError as err:
        flag = "--controller" if err.field == "controller" else "--scenario"
        print(f"{PROG}: cannot start: {flag}: {err}", file=sys.stderr)
        return 1
    text = parameter_file_text(nodes, f"{PROG} --scenario {opts.scenario} --controller "
                               f"{nodes[SCENARIO_NODE_NAME]['controller']} --mode {opts.mode}")
    if opts.print_parameters:
        print(text, end="")
        return 0
    (controller,) = (CONTROLLER_NODES[name] for name in nodes if name in CONTROLLER_NODES)
    with tempfile.TemporaryDirectory(prefix=f"{PROG}-") as tmp:
        path = Path(tmp) / "loop.yaml"
        path.write_text(text, encoding="utf-8")
        node_argv = [argv[0] if argv else PROG, "--ros-args", "--params-file", str(path), "--",
                     *argv[1:]]
        return rt.run_nodes([HeliSimNode, controller, ScenarioNode], node_argv, name=PROG)
