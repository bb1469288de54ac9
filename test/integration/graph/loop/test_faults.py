"""Faults of the whole loop (``docs/graph.md``, "Faults and bad input"), one process per
node: a controller killed mid-run makes the simulator apply its safe voltages (watchdog),
and a restarted controller resumes the loop without restarting the simulator; a router
stopped and started again mid-run is survived by every node and the loop goes on. Real
router and node processes; every wait bounded; delays are printed, not asserted."""

from __future__ import annotations

import time

import pytest
import yaml

pytestmark = pytest.mark.slow

#: The run the faults interrupt: LQR, setpoint steps.
SHORT_RUN = {
    "name": "short_lqr", "duration": 10.0, "Ts": 0.01,
    "events": [{"at": 0.5, "kind": "setpoint", "axis": "pitch", "value": 0.2},
               {"at": 6.0, "kind": "setpoint", "axis": "yaw", "value": 0.3}],
    "controllers": [{"name": "lqr", "type": "lqr"}],
    "windows": {"full": [0.0, 10.0]},
}


def _values(status) -> dict[str, str]:
    assert status is not None, "no diagnostics from heli_sim"
    return status.values


def test_a_killed_controller_gets_safe_voltages_and_a_restarted_one_resumes_the_loop(graph):
    probe = graph.probe
    scenario_file = graph.dir / "short_lqr.yaml"
    scenario_file.write_text(yaml.safe_dump(SHORT_RUN), encoding="utf-8")
    params, node = graph.write_parameters(str(scenario_file))
    nodes = graph.node_processes(params, node)
    sim, scenario = nodes["sim"], nodes["scenario"]
    probe.wait(lambda: probe.last_stamp() >= 1_000_000_000, 60, "1 s of sim time")
    nodes["controller"].popen.kill()  # SIGKILL: no goodbye
    killed = time.monotonic()
    sim.wait_for(r"no command for 0.5 s: applying the safe voltages \[0.0, 0.0\] V", 15)
    noticed = time.monotonic() - killed
    probe.wait(lambda: _values(probe.sim_status())["applied_source"] == "safe", 15,
               "the simulator stepping with the safe voltages")
    before = _values(probe.sim_status())
    assert before["watchdog_active"] == "true"
    assert (before["applied_v_mp"], before["applied_v_my"]) == ("0.0", "0.0")
    stopped_at = int(before["sample"])

    restarted = graph.controller(params, node)
    restarted.wait_for(r"lqr controller in lockstep mode", 30)
    # Lockstep steps on a command or on a timeout: count the restarted controller's
    # answers, not the samples (a few of those may be timeouts while it comes up).
    probe.wait(lambda: int(_values(probe.sim_status())["commands"])
               > int(before["commands"]) + 100, 60,
               "the restarted controller answering 100 samples")
    after = _values(probe.sim_status())
    print(f"\nkilled at sample ~{stopped_at}: the watchdog said so {noticed:.2f} s later; "
          f"{after['timeouts']} samples stepped without an answer; resumed: {before} -> "
          f"{after}")
    assert after["watchdog_active"] == "false" and after["applied_source"] == "command"
    assert int(after["sample"]) > stopped_at + 100
    assert graph.exit_status(scenario, 120) == 0, "\n".join(scenario.lines[-20:])
    assert sim.popen.poll() is None  # the same simulator throughout
    assert not sim.matching("sample 0 published")[1:]
    stamps = {s.stamp_ns for s in probe.statuses(node)}
    assert max(stamps) >= 10 * 10**9 - 10**7  # the new controller answered to the end


def test_every_node_survives_a_restarted_router_and_the_loop_resumes(private_graph):
    graph = private_graph
    probe = graph.probe
    scenario_file = graph.dir / "short_lqr.yaml"
    scenario_file.write_text(yaml.safe_dump(SHORT_RUN), encoding="utf-8")
    params, node = graph.write_parameters(str(scenario_file), "", "realtime")
    controller = graph.controller(params, node)
    controller.wait_for(r"lqr controller in realtime mode", 30)
    nodes = {"controller": controller, "sim": graph.sim(params),
             "scenario": graph.scenario(params)}
    probe.wait(lambda: probe.last_stamp() >= 2_000_000_000, 30, "2 s of sim time")
    before = _values(probe.sim_status())
    graph.h.router.stop()
    time.sleep(1.0)
    graph.h.router.start()
    restarted_at = probe.last_stamp()
    probe.wait(lambda: probe.last_stamp() > restarted_at + 1_000_000_000, 30,
               "joint_states again after the router restart")
    probe.wait(lambda: int(_values(probe.sim_status())["commands"])
               > int(before["commands"]) + 150, 30, "commands flowing again")
    after = _values(probe.sim_status())
    print(f"\nrouter restarted at ~{restarted_at / 1e9:.2f} s of sim time: late "
          f"{before['late']} -> {after['late']}, commands {before['commands']} -> "
          f"{after['commands']}, watchdog activations {after['watchdog_activations']}")
    # The scenario node may have played its 10 s to the end by now on a loaded machine;
    # its exit status 0 below says it survived the restart.
    graph.h.wait_graph(lambda names: {"/heli_sim", "/lqr"} <= set(names) and (
        "/scenario_node" in names or nodes["scenario"].popen.poll() is not None), timeout=20)
    assert graph.exit_status(nodes["scenario"], 60) == 0, \
        "\n".join(nodes["scenario"].lines[-20:])
    assert all(nodes[name].popen.poll() is None for name in ("controller", "sim"))
