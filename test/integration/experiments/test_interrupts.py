"""Interrupted pipelines, as real processes: SIGTERM (``kill``, ``timeout``) cleans up as
Ctrl-C does, neither prints anything from the worker processes, and a later run removes
the partial output of a run that died without cleaning up. Every wait is bounded."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import pytest

from experiments.reproduce import shipped_scenarios

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def long_scenario(tmp_path_factory) -> Path:
    """The smoke scenario lasting 600 s (seconds of stepping), with two controllers, so
    that two forked workers are busy when the signal comes."""
    text = shipped_scenarios()["smoke"].read_text()
    text = text.replace("name: smoke", "name: long").replace("duration: 2.0", "duration: 600.0")
    start = text.index("  - name: selfish-constrained")
    end = text.index("windows:")
    path = tmp_path_factory.mktemp("long") / "long.yaml"
    path.write_text(text[:start] + text[end:])
    return path


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _interrupt(argv: list[str], out: Path, send, workers: int, wait_until,
               start_session) -> tuple[int, list[str]]:
    """Start ``argv`` (writing ``out``), wait until its partial directory and ``workers``
    worker processes exist, ``send(proc)`` a signal; its exit code and stderr lines, after
    checking that no partial directory and no worker is left."""
    proc = start_session(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_until(lambda: any(out.parent.glob(f".{out.name}.partial-*/.owner"))
               or proc.poll() is not None, 120, "the partial directory")
    wait_until(lambda: len(_children(proc.pid)) >= workers or proc.poll() is not None,
               120, f"{workers} workers")
    assert proc.poll() is None, proc.stderr.read()
    kids = _children(proc.pid)
    send(proc)
    err = proc.stderr.read()
    code = proc.wait(timeout=120)
    wait_until(lambda: not any(_alive(k) for k in kids), 30, "the workers ending")
    assert list(out.parent.glob(f".{out.name}.partial-*")) == []
    assert not out.exists()
    return code, err.splitlines()


@pytest.mark.parametrize(("name", "send", "code"), [
    ("SIGTERM", lambda p: p.send_signal(signal.SIGTERM), 143),       # kill, timeout
    ("SIGINT", lambda p: os.killpg(p.pid, signal.SIGINT), 130),     # Ctrl-C: the group
])
def test_an_interrupted_run_cleans_up_and_says_so_in_one_line(cli, long_scenario, tmp_path,
                                                               name, send, code, wait_until,
                                                               start_session):
    out = tmp_path / "out"
    got, lines = _interrupt([str(cli), "run", str(long_scenario), "--out", str(out),
                             "--jobs", "2", "--no-figures"], out, send, 2, wait_until,
                            start_session)
    assert got == code
    assert lines == [f"heli-experiments: interrupted ({name})"]


def test_sigterm_during_the_reproduce_script(repo_root, tmp_path, wait_until, start_session):
    """``./reproduce`` execs the pipeline: SIGTERM to the script's pid reaches it."""
    out = tmp_path / "repro"
    got, lines = _interrupt([str(repo_root / "reproduce"), "--in-process", "--out", str(out),
                             "--jobs", "2"],
                            out, lambda p: p.send_signal(signal.SIGTERM), 1, wait_until,
                            start_session)
    assert got == 143
    assert lines[-1] == "heli-experiments: interrupted (SIGTERM)"
    assert not [line for line in lines if "Traceback" in line or "Process" in line]


def test_a_later_run_removes_the_partial_output_of_a_dead_run(cli, long_scenario, tmp_path,
                                                               wait_until, start_session):
    """SIGKILL leaves no chance to clean up: the next run writing the same directory
    removes what the dead one left, and leaves a live run's partial directory alone."""
    out = tmp_path / "out"
    proc = start_session([str(cli), "run", str(long_scenario), "--out", str(out), "--jobs", "1",
                          "--no-figures"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_until(lambda: any(out.parent.glob(".out.partial-*/.owner")), 120,
               "the partial directory")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    (stale,) = out.parent.glob(".out.partial-*")
    assert stale.name == f".out.partial-{proc.pid}"
    live = subprocess.Popen(["sleep", "60"])
    try:
        busy = tmp_path / f".out.partial-{live.pid}"
        busy.mkdir()
        done = subprocess.run([str(cli), "run", "smoke", "--controller", "lqr", "--out",
                               str(out), "--no-figures", "--quiet"], capture_output=True,
                              text=True, timeout=120, check=False)
        assert done.returncode == 0, done.stderr
        assert not stale.exists()
        assert busy.is_dir()  # its owner is alive
    finally:
        live.kill()
        live.wait(timeout=30)
    assert (out / "report.md").is_file()
