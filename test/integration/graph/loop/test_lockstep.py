"""The whole loop in lockstep equals the in-process runs (``docs/graph.md``, "Lockstep").

Every controller of both experiments runs through the graph and its ``joint_states``,
collected in the test process by stamp, equal the in-process run's
(:func:`experiments.runner.run_controller`, what ``heli-experiments run`` records) within
1e-9 rad: ``exp2_constrained``'s solidary constrained EPSAC with one process per node
(``ros2z run`` of each node), the other four through the composition executable
``heli_loop``; ``switch_strategy`` (a scheduled strategy switch at 5 s, through the
controller's parameter service) with one process per node. Real router and node
processes on loopback; every wait bounded; no timing asserted (the run's wall time and
real-time factor are printed).
"""

from __future__ import annotations

import time

import pytest

from heli_contract.topics import DISTURBANCE, LOOKAHEAD_QOS, SETPOINT

pytestmark = pytest.mark.slow

TOLERANCE = 1e-9  # rad (and rad/s for the rates)
#: Every controller of both experiments but the one run with a process per node.
COMPOSED = [("exp1_lqr_vs_clipping", "lqr"), ("exp1_lqr_vs_clipping", "solidary-clipping"),
            ("exp2_constrained", "solidary-clipping"),
            ("exp2_constrained", "selfish-constrained")]
PER_NODE = ("exp2_constrained", "solidary-constrained")
#: The simulator's lockstep_timeout here: equality needs no timeout, and a loaded machine
#: gets time.
LOCKSTEP_TIMEOUT = "5.0"


def _check_run(graph, scenario: str, controller: str, node: str, started: float) -> None:
    """The collected ``joint_states`` equal the in-process run; the controller answered
    every sample, with no lockstep timeout on the way."""
    probe = graph.probe
    reference = graph.reference(scenario, controller)
    n = reference.scenario.n_steps
    last_ns = int(reference.data.stamps_ns[-1])
    probe.wait(lambda: probe.last_stamp() >= last_ns, 10, f"joint_states of sample {n}")
    wall = time.monotonic() - started
    position, velocity = graph.difference(reference)
    answered = {s.stamp_ns for s in probe.statuses(node)}
    sim = probe.sim_status()
    print(f"{scenario}/{controller}: {n + 1} samples, max |dq| {position:.3g} rad, "
          f"|dq_dot| {velocity:.3g} rad/s; {wall:.1f} s wall from start-up "
          f"({reference.scenario.duration / wall:.1f}x real time with it); simulator: "
          f"{sim.values if sim else None}")
    assert position <= TOLERANCE and velocity <= TOLERANCE
    assert {int(ns) for ns in reference.data.command_stamps_ns} <= answered
    assert sim is not None and sim.values["timeouts"] == "0"
    # A state the simulator resent (its answer looked late on a loaded machine) may be
    # answered twice; the second answer is stale and dropped. Nothing else may be dropped.
    stale = int(sim.values.get("dropped.motor_voltages.stale", "0"))
    assert int(sim.values["dropped"]) == stale <= int(sim.values["resends"])


@pytest.mark.parametrize(("scenario", "controller"), COMPOSED,
                         ids=[f"{s}-{c}" for s, c in COMPOSED])
def test_a_composed_lockstep_run_equals_the_in_process_run(graph, scenario, controller):
    started = time.monotonic()
    loop = graph.composition(scenario, controller, "lockstep",
                             "-p", f"heli_sim:lockstep_timeout:={LOCKSTEP_TIMEOUT}")
    assert graph.exit_status(loop, 120) == 0, "\n".join(loop.lines[-20:])
    assert loop.matching(r"\[scenario_node\]: run .* over: samples 0\.\.\d+ published")
    node = "lqr" if controller == "lqr" else "epsac"
    _check_run(graph, scenario, controller, node, started)
    if node == "epsac":
        spec = graph.reference(scenario, controller).controller.params
        assert {(s.values["strategy"], s.values["constraints"]) for s in
                graph.probe.statuses(node)} == {(spec["strategy"], spec["constraints"])}


def test_a_lockstep_run_with_a_process_per_node_equals_the_in_process_run(graph):
    scenario, controller = PER_NODE
    params, node = graph.write_parameters(scenario, controller)
    started = time.monotonic()
    nodes = graph.node_processes(params, node, sim_args=(
        "-p", f"lockstep_timeout:={LOCKSTEP_TIMEOUT}"))
    assert graph.exit_status(nodes["scenario"], 120) == 0, \
        "\n".join(nodes["scenario"].lines[-20:])
    _check_run(graph, scenario, controller, node, started)
    probe = graph.probe
    # every subscriber of setpoint and disturbance keeps what the scenario sends ahead
    for topic in (SETPOINT.name, DISTURBANCE.name):
        subscribers = probe.subscriptions(f"/{topic}")
        assert subscribers, topic
        assert {n: q.depth for n, q in subscribers.items()} == \
            dict.fromkeys(subscribers, LOOKAHEAD_QOS.depth), topic
    for name in ("controller", "sim"):
        assert nodes[name].popen.poll() is None  # they wait on for a next scenario


def test_the_scheduled_strategy_switch_through_the_graph_equals_the_in_process_run(graph):
    params, node = graph.write_parameters("switch_strategy")
    started = time.monotonic()
    nodes = graph.node_processes(params, node, sim_args=(
        "-p", f"lockstep_timeout:={LOCKSTEP_TIMEOUT}"))
    assert graph.exit_status(nodes["scenario"], 120) == 0, \
        "\n".join(nodes["scenario"].lines[-20:])
    _check_run(graph, "switch_strategy", "solidary-to-selfish", node, started)
    probe = graph.probe
    change_ns = 500 * 10_000_000  # the event at 5 s
    strategies = {s.stamp_ns: s.values["strategy"] for s in probe.statuses(node)}
    assert {v for ns, v in strategies.items() if ns < change_ns} == {"solidary"}
    assert {v for ns, v in strategies.items() if ns >= change_ns} == {"selfish"}
    probe.wait(lambda: probe.parameter_changes("/epsac"), 5, "a parameter event of /epsac")
    changes = [(c.name, c.value) for c in probe.parameter_changes("/epsac")]
    assert changes == [("strategy", "selfish")]
    assert nodes["controller"].matching(r"set strategy := 'selfish' \(from the next sample")
