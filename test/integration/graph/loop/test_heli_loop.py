"""The composition executable ``heli_loop`` as a program: its help, its refusals, the exit
status of a scenario that fails, the parameter file it gives its nodes (read by the
runtime as the values ``loop_parameters`` derives), node names that match the node
classes'. Real processes on loopback; every wait bounded."""

from __future__ import annotations

import pytest
import yaml

from epsac_controller.node import EpsacNode
from experiments.graph_parameters import (
    SCENARIO_NODE_NAME,
    SIM_NODE_NAME,
    loop_parameters,
    parameter_file_text,
)
from experiments.heli_loop import CONTROLLER_NODES
from experiments.scenario_node import ScenarioNode
from experiments.scenario_node_parameters import CONTROLLER_NODE_NAMES
from heli_sim.node import HeliSimNode
from lqr_controller.node import LqrNode
from node_runtime.embedded.parameters import load_parameter_file


def test_the_node_names_are_the_node_classes():
    assert (SIM_NODE_NAME, SCENARIO_NODE_NAME) == (HeliSimNode.NODE_NAME, ScenarioNode.NODE_NAME)
    assert CONTROLLER_NODES == {"epsac": EpsacNode, "lqr": LqrNode}
    assert {cls.CONTROLLER_TYPE: name for name, cls in CONTROLLER_NODES.items()} == \
        dict(CONTROLLER_NODE_NAMES)


def test_the_runtime_reads_the_parameter_file_as_the_derived_values(tmp_path):
    nodes = loop_parameters("switch_strategy", "", "realtime")
    path = tmp_path / "loop.yaml"
    path.write_text(parameter_file_text(nodes), encoding="utf-8")
    assert dict(load_parameter_file(path)) == nodes


def test_help_lists_its_own_arguments_and_every_node_s_parameters(procs):
    proc = procs.run("experiments", "heli_loop", "--help")
    assert proc.popen.wait(30) == 0
    proc.stop()
    text = "\n".join(proc.lines)
    for option in ("--scenario SCENARIO", "--controller NAME", "--mode MODE"):
        assert option in text
    for node in ("heli_sim", "epsac", "lqr", "scenario_node"):
        assert f"Parameters of node '{node}'" in text
    assert not procs.ros2z("--timeout", "1", "node", "list").stdout.split()  # nothing ran


def test_print_parameters_gives_the_file_for_a_process_per_node(procs):
    proc = procs.run("experiments", "heli_loop", "--scenario", "exp1_lqr_vs_clipping",
                     "--controller", "lqr", "--mode", "realtime", "--print-parameters")
    assert proc.popen.wait(30) == 0
    proc.stop()
    text = "\n".join(line for line in proc.lines if not line.startswith("[node_runtime]"))
    assert text.startswith("# heli_loop --scenario exp1_lqr_vs_clipping --controller lqr "
                           "--mode realtime")
    expected = loop_parameters("exp1_lqr_vs_clipping", "lqr", "realtime")
    assert yaml.safe_load(text) == {node: {"ros__parameters": params}
                                    for node, params in expected.items()}


@pytest.mark.parametrize(("args", "status", "line"), [
    (("--scenario", "no_such"), 1, r"^heli_loop: cannot start: --scenario: no_such: no such "
                                   r"scenario file"),
    (("--scenario", "smoke", "--controller", "pid"), 1,
     r"^heli_loop: cannot start: --controller: .*smoke\.yaml: controller: 'pid' is not a "
     r"controller of scenario 'smoke'"),
    (("--mode", "fast"), 2, r"^heli_loop: error: argument --mode: invalid choice: 'fast'"),
    (("--scenrio", "smoke"), 2, r"^heli_loop: error: unrecognized arguments: --scenrio smoke"),
    (("--ros-args", "-p", "heli_sim:Ts:=0.01", "--", "--mode", "fast"), 2,
     r"^heli_loop: error: argument --mode: invalid choice: 'fast'"),  # own after the --
])
def test_a_run_it_cannot_make_is_refused_in_one_line(procs, args, status, line):
    proc = procs.run("experiments", "heli_loop", *args)
    assert proc.popen.wait(30) == status
    proc.stop()
    proc.wait_for(line, timeout=1)
    assert not proc.matching("Traceback")


def test_it_exits_with_the_scenario_node_s_status_and_reason(procs):
    # the scheduled change goes to a node that is not there: the scenario gives up
    proc = procs.run("experiments", "heli_loop", "--scenario", "switch_strategy",
                     "--ros-args", "-p", "scenario_node:controller_node:=/nobody",
                     "-p", "scenario_node:wait_timeout:=1.0")
    assert proc.popen.wait(60) == 1
    proc.stop()
    proc.wait_for(r"^scenario_node: no service /nobody/set_parameters_atomically within 1 s",
                  timeout=1)
    assert not proc.matching("Traceback")
