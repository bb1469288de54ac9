"""The whole loop in real time (``docs/graph.md``, "Real time"), through the composition
executable ``heli_loop``: a run completes and the simulator's diagnostics count late
samples and latencies consistently; a strategy switched from the command line while the
loop runs shows in the controller's diagnostics and on ``/parameter_events``. Real router
and processes; every wait bounded; the figures are printed, not asserted."""

from __future__ import annotations

import pytest
import yaml

#: A short run for the command-line switch: constrained solidary EPSAC, setpoint steps.
CLI_SWITCH = {
    "name": "cli_switch", "duration": 6.0, "Ts": 0.01,
    "events": [{"at": 0.5, "kind": "setpoint", "axis": "pitch", "value": 0.2},
               {"at": 3.5, "kind": "setpoint", "axis": "yaw", "value": 0.3}],
    "controllers": [{"name": "solidary-constrained", "type": "epsac",
                     "params": {"strategy": "solidary", "constraints": "constrained"}}],
    "windows": {"full": [0.0, 6.0]},
}


def _numbers(values: dict[str, str], *keys: str) -> list[float]:
    return [float(values[k]) for k in keys]


def test_a_real_time_run_of_smoke_completes_and_reports_late_samples_and_latencies(graph):
    loop = graph.composition("smoke", "solidary-clipping", "realtime")
    assert graph.exit_status(loop, 60) == 0, "\n".join(loop.lines[-20:])
    sim = graph.probe.sim_status()
    assert sim is not None and sim.values["mode"] == "realtime"
    d = sim.values
    steps, late, count = int(d["steps"]), int(d["late"]), int(d["latency_count"])
    late_answers = int(d.get("dropped.motor_voltages.late", "0"))
    p50, p99, worst = _numbers(d, "latency_p50_s", "latency_p99_s", "latency_max_s")
    run_p50, run_p99 = _numbers(d, "latency_run_p50_s", "latency_run_p99_s")
    print(f"\nsmoke in real time: {steps} steps, {late} late ({late_answers} answers after "
          f"their tick), state->command latency p50 {p50 * 1e3:.2f} ms, p99 {p99 * 1e3:.2f}"
          f" ms, max {worst * 1e3:.2f} ms over {count} samples (the run's p50 "
          f"{run_p50 * 1e3:.2f} ms, p99 {run_p99 * 1e3:.2f} ms)")
    assert steps >= 150  # the simulator's last report before the exit: most of 200
    # every tick applied its sample's answer (its latency counted) or was late; an answer
    # that came after its tick is counted too, and one may be on its way
    on_time = steps - late
    assert on_time + late_answers <= count <= on_time + late_answers + 1
    assert 0 < p50 <= p99 <= worst
    assert 0 < run_p50 <= run_p99 <= worst  # fewer than 1024 samples: the window is the run
    assert run_p50 == pytest.approx(p50, rel=0.02)
    answered = {s.stamp_ns for s in graph.probe.statuses("epsac")}
    assert len(answered) >= steps - late  # the controller answered every sample it got


def test_a_strategy_switch_from_the_command_line_shows_in_diagnostics_and_events(graph):
    scenario = graph.dir / "cli_switch.yaml"
    scenario.write_text(yaml.safe_dump(CLI_SWITCH), encoding="utf-8")
    probe = graph.probe
    loop = graph.composition(str(scenario), "", "realtime")
    probe.wait(lambda: probe.last_stamp() >= 1_500_000_000, 30, "1.5 s of sim time")
    out = graph.h.ros2z("param", "set", "/epsac", "strategy", "selfish")
    assert out.returncode == 0 and "Set parameter successful" in out.stdout, out
    set_at = probe.last_stamp()
    assert graph.exit_status(loop, 60) == 0, "\n".join(loop.lines[-20:])
    strategies = sorted((s.stamp_ns, s.values["strategy"]) for s in probe.statuses("epsac"))
    switched = next(ns for ns, strategy in strategies if strategy == "selfish")
    print(f"\nswitched at t = {switched / 1e9:.2f} s of sim time (the set returned at "
          f"{set_at / 1e9:.2f} s)")
    assert {v for ns, v in strategies if ns < switched} == {"solidary"}
    assert {v for ns, v in strategies if ns >= switched} == {"selfish"}
    probe.wait(lambda: probe.parameter_changes("/epsac"), 5, "a parameter event of /epsac")
    assert [(c.name, c.value) for c in probe.parameter_changes("/epsac")] == \
        [("strategy", "selfish")]
    assert loop.matching(r"\[epsac\]: set strategy := 'selfish' \(from the next sample")
