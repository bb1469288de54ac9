"""The fault campaign's short mode (``benchmarks/fault_campaign.py --short``) as a real
subprocess: a real-time graph of real processes on loopback, one fault of every kind
injected (node kills and restarts, a stopped controller, a restarted router, malformed
messages on every subscribed topic, a parameter flood). From its JSON: every fault
recovered from, no process died unexpectedly, no sample lost beyond the recorder's
one-second promise, and every kind was injected. Recovery times are printed, not
asserted: the campaign waits up to :data:`LIVENESS_S` for each recovery (a bound on the
wait, on a machine shared with the rest of the suite); the 20 s recovery target and the
"targets met" verdict belong to the benchmark run (``docs/reliability.md``)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

#: s the campaign waits for the loop to recover from each fault (``--recovery-limit``).
LIVENESS_S = 120.0
#: s the whole campaign may take: eight faults, none of them quick to recover from.
CAMPAIGN_S = 600

pytestmark = [pytest.mark.slow, pytest.mark.timeout(CAMPAIGN_S + 120)]

#: Every fault kind the campaign injects.
KINDS = ("kill_controller", "kill_scenario", "kill_recorder", "kill_simulator",
         "stop_controller", "restart_router", "malformed", "parameter_flood")


def _run_campaign(repo_root: Path, start_session: Any, args: list[str],
                  timeout: float) -> tuple[int, str]:
    """``benchmarks/fault_campaign.py ARGS`` in a session of its own, with a private
    domain and router (no inherited Zenoh or ROS_DOMAIN_ID settings): its exit status
    and output (printed). Past ``timeout`` s it gets SIGTERM (it stops its graph) and the
    test fails with its output."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("ZENOH_", "ROS_DOMAIN_ID"))}
    proc = start_session([sys.executable, str(repo_root / "benchmarks" / "fault_campaign.py"),
                          *args],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        output, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        output, _ = proc.communicate(timeout=30)
        raise AssertionError(f"fault_campaign.py {' '.join(args)} did not end within "
                             f"{timeout:g} s:\n{output}") from None
    print(output)
    return proc.returncode, output


def test_the_short_campaign_survives_every_fault_kind(repo_root: Path, tmp_path: Path,
                                                     start_session: Any) -> None:
    results = tmp_path / "results.json"
    returncode, output = _run_campaign(
        repo_root, start_session,
        ["--short", "--mode", "realtime", "--seed", "7", "--out", str(tmp_path / "out"),
         "--json", str(results), "--recovery-limit", str(LIVENESS_S)], CAMPAIGN_S)
    assert results.exists(), output
    data = json.loads(results.read_text())
    (run,) = data["modes"]
    faults = run["faults"]
    injected = Counter(f["kind"] for f in faults)
    assert set(injected) == set(KINDS) and min(injected.values()) > 0, injected
    failed = [(f["kind"], f["note"]) for f in faults if not f["survived"]]
    assert not failed, output
    assert all(f["recovery_s"] is not None and f["recovery_s"] <= data["recovery_limit_s"]
               for f in faults)
    assert run["deaths"] == [], output
    for f in faults:
        if f["kind"] == "kill_recorder":  # the recorder's promise, in wall time
            assert f["details"].get("lost_before_kill_s", 0.0) <= data["recorder_promise_s"], f
        else:
            assert f["lost"] == 0, f
    flood = next(f for f in faults if f["kind"] == "parameter_flood")
    assert flood["details"]["wrong_count"] == 0 and flood["details"]["valid"] > 0, flood
    burst = next(f for f in faults if f["kind"] == "malformed")
    topics = set(burst["details"]["messages"])
    assert {"/joint_states", "/setpoint", "/motor_voltages", "/disturbance",
            "/clock"} <= topics, topics
    stopped = next(f for f in faults if f["kind"] == "stop_controller")
    assert stopped["details"]["watchdog_seen"], stopped  # stopped longer than the watchdog
    # exit status 1 is "a target not met" (a recovery slower than the benchmark's target:
    # load, printed above); anything else is a failure of the campaign itself
    assert returncode == (0 if data["targets_met"] else 1), output


def test_a_short_soak_reports_every_figure(repo_root: Path, tmp_path: Path,
                                           start_session: Any) -> None:
    """The soak mode for seconds (the published figure is 10 minutes): the real-time graph
    runs without a death or a lost sample, and every figure of the report is there; what
    the figures should be (late share, latency, memory growth) is the benchmark's."""
    results = tmp_path / "soak.json"
    returncode, output = _run_campaign(
        repo_root, start_session,
        ["--soak", "15", "--out", str(tmp_path / "out"), "--json", str(results)], 240)
    assert returncode in (0, 1), output  # 1: a target not met (printed above)
    soak = json.loads(results.read_text())["soak"]
    assert soak["deaths"] == [] and soak["lost"] == 0, output
    assert soak["steps"] > 0 and 0 <= soak["late"] <= soak["steps"], soak
    assert soak["latency_p50_ms"] <= soak["latency_p99_ms"] <= soak["latency_max_ms"], soak
    names = {"recorder", "controller", "scenario", "simulator", "router"}
    assert set(soak["rss_start_kb"]) == names and set(soak["rss_end_kb"]) == names, soak
    assert all(isinstance(v, int) and v > 0 for v in soak["rss_end_kb"].values()), soak


def test_the_stall_note_finds_the_spinning_threads_frame(repo_root: Path) -> None:
    sys.path.insert(0, str(repo_root / "benchmarks"))
    try:
        import fault_campaign
    finally:
        sys.path.remove(str(repo_root / "benchmarks"))
    dump = ("Thread 0x00007f01 (most recent call first):\n"
            '  File "/v/lib/threading.py", line 331 in wait\n\n'
            "Current thread 0x00007f02 (most recent call first):\n"
            '  File "/s/node_runtime/embedded/publisher.py", line 118 in publish\n'
            '  File "/s/heli_sim/node.py", line 133 in _send\n'
            '  File "/s/node_runtime/embedded/executor.py", line 140 in _spin_once\n')
    assert fault_campaign._spinning_frame(dump) == \
        'File "/s/node_runtime/embedded/publisher.py", line 118 in publish'
    assert fault_campaign._spinning_frame(dump.split("\n\n")[0]) == "-"
