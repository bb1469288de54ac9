"""The simulator's own diagnostics (heli_sim.sim_status): keys, counters, WARN rule."""

from __future__ import annotations

from heli_contract.diagnostics import HARDWARE_ID, LEVEL_OK, LEVEL_WARN, status_numbers
from heli_sim import HeliPlant, PlantConfig, parameter_set
from heli_sim.sim_loop import LoopSettings, SimLoop
from heli_sim.sim_status import StatusReporter, status_values

TS_NS = 10_000_000


def started(**settings: object) -> SimLoop:
    sim = SimLoop(HeliPlant(parameter_set("identified"), PlantConfig()),
                  LoopSettings(**settings), 0.0)  # type: ignore[arg-type]
    sim.start(0.0)
    return sim


def test_status_values_report_the_loop() -> None:
    sim = started(lockstep_timeout=0.5)
    sim.offer_command(0, (12.0, -3.0), 0.002)
    sim.offer_command(None, (12.0, -3.0), 0.002)
    sim.offer_disturbance(0, (0.0, 0.05))
    sim.step(0.002)
    values = status_values(sim)
    assert values["mode"] == "lockstep" and values["started"] is True
    assert values["sample"] == 1 and values["sim_time_s"] == 0.01
    assert values["waiting_for"] == "motor_voltages disturbance"
    assert values["steps"] == 1 and values["commands"] == 2 and values["disturbances"] == 1
    assert values["dropped"] == 1 and values["dropped.motor_voltages.unstamped"] == 1
    assert (values["applied_v_mp"], values["applied_v_my"]) == (12.0, -3.0)
    assert (values["tau_pitch"], values["tau_yaw"]) == (0.0, 0.05)
    assert values["applied_source"] == "command" and values["watchdog_active"] is False
    assert values["latency_count"] == 1 and values["latency_max_s"] == 0.002


def test_reporter_warns_on_what_happened_since_the_previous_report() -> None:
    sim = started(lockstep_timeout=0.2, watchdog_timeout=0.1)
    reporter = StatusReporter("heli_sim")
    first = reporter.report(sim)
    assert first.level == LEVEL_OK and first.message == "ok"
    assert first.name == "heli_sim" and first.hardware_id == HARDWARE_ID
    sim.drop_malformed("disturbance")
    sim.poll(0.2)  # watchdog expired, then the timeout
    warn = reporter.report(sim)
    assert warn.level == LEVEL_WARN
    assert warn.message == ("1 timeouts; 1 dropped; 1 watchdog activations; "
                            "watchdog: safe voltages applied")
    numbers = status_numbers(warn.values, ("timeouts", "dropped", "applied_v_mp"))
    assert numbers == {"timeouts": 1.0, "dropped": 1.0, "applied_v_mp": 0.0}
    sim.offer_command(TS_NS, (10.0, 0.0), 0.25)  # commands again: the watchdog ends
    again = reporter.report(sim)
    assert again.level == LEVEL_OK and again.message == "ok"
    assert dict(again.values)["timeouts"] == "1"  # counters are cumulative
