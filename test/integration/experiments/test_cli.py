"""The heli-experiments command line: outputs, help, one-line errors, re-runs."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from experiments.bag import read_run_bag
from experiments.cli import main


def _run(cli: Path, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli), *args], capture_output=True, text=True, cwd=cwd,
                          timeout=120, check=False)


def test_run_writes_bags_metrics_report_figures(smoke_out):
    bags = sorted(p.name for p in (smoke_out / "bags").iterdir())
    assert bags == ["smoke__lqr", "smoke__selfish-constrained", "smoke__solidary-clipping"]
    doc = json.loads((smoke_out / "metrics.json").read_text())
    assert set(doc["runs"]) == set(bags)
    run = doc["runs"]["smoke__lqr"]
    assert run["bag"] == "bags/smoke__lqr"
    assert set(run["windows"]) == {"full", "yaw_step"}
    assert set(run["windows"]["full"]["indices"]) == {"paper", "integral"}
    assert [r["controller"] for r in doc["table2"]] == ["solidary-clipping",
                                                        "selfish-constrained"]
    report = (smoke_out / "report.md").read_text()
    assert "Only solidary-clipping, selfish-constrained of the three Table II" in report
    pngs = sorted(p.name for p in (smoke_out / "figures").glob("*.png"))
    assert pngs == ["smoke_control.png", "smoke_outputs.png", "smoke_zoom_control.png",
                    "smoke_zoom_outputs.png"]
    assert all((smoke_out / "figures" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


@pytest.mark.parametrize("sub", [[], ["reproduce"], ["run"], ["metrics"], ["report"],
                                 ["counterfactual"], ["rerun"]])
def test_help(sub, capsys):
    with pytest.raises(SystemExit) as info:
        main([*sub, "--help"])
    assert info.value.code == 0
    assert "usage: heli-experiments" in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "needle"), [
    (["run", "no-such-scenario"], "no such scenario file"),
    (["metrics", "/nonexistent/bag"], "/nonexistent/bag: not a bag directory"),
    (["report", "/nonexistent"], "metrics.json: cannot read"),
    (["metrics", "x", "--window", "3:1"], "expected 0 <= T0 < T1"),
    (["metrics", "x", "--window", "0:inf"], "expected finite times"),
    (["metrics", "x", "--window", "0:1e300"], "expected finite times"),
    (["frobnicate"], "invalid choice"),
])
def test_errors_are_one_line(argv, needle, capsys):
    code = None
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse refusals
        code = exit_.code
    err = capsys.readouterr().err
    assert code != 0
    assert err.count("\n") == 1 and err.startswith("heli-experiments: error: "), err
    assert needle in err
    assert "Traceback" not in err


def test_invalid_scenario_error_names_file_field_and_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nduration: 1.0\nTs: 0.01\ncontrollers: []\nwindows: {a: [0, 1]}\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert f"{bad}:4: controllers: expected a non-empty list" in err
    assert not (tmp_path / "o").exists()  # nothing half-written


def test_console_script_metrics_with_window_and_json(cli, smoke_out, tmp_path):
    out = tmp_path / "m.json"
    bag = smoke_out / "bags" / "smoke__solidary-clipping"
    proc = _run(cli, "metrics", str(bag), "--window", "1.0:1.5", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "window `window` [1, 1.5)" in proc.stdout
    doc = json.loads(out.read_text())
    run = doc["runs"]["smoke__solidary-clipping"]
    assert run["windows"]["window"]["samples"] == 50
    # Same numbers as the scenario's own window over the same span.
    ref = json.loads((smoke_out / "metrics.json").read_text())
    assert run["windows"]["window"]["indices"] == \
        ref["runs"]["smoke__solidary-clipping"]["windows"]["yaw_step"]["indices"]


def test_console_script_error_exit_code(cli, tmp_path):
    proc = _run(cli, "run", str(tmp_path / "missing.yaml"))
    assert proc.returncode == 1
    assert proc.stderr.startswith("heli-experiments: error: ")
    assert proc.stderr.count("\n") == 1


def test_rerun_from_a_bag_directory(smoke_out, tmp_path, capsys):
    bag = smoke_out / "bags" / "smoke__selfish-constrained"
    assert main(["run", str(bag), "--out", str(tmp_path / "again"), "--no-figures"]) == 0
    assert "[1/1] smoke / selfish-constrained" in capsys.readouterr().err
    a = read_run_bag(bag)
    b = read_run_bag(tmp_path / "again" / "bags" / "smoke__selfish-constrained")
    for field in ("position", "velocity", "command", "requested", "setpoint", "disturbance"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_report_regenerates_from_metrics(smoke_out, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(smoke_out, copy)
    (copy / "report.md").unlink()
    shutil.rmtree(copy / "figures")
    assert main(["report", str(copy)]) == 0
    assert (copy / "report.md").read_text() == (smoke_out / "report.md").read_text()
    assert len(list((copy / "figures").glob("*.png"))) == 4


def test_report_of_a_metrics_document_written_elsewhere(cli, smoke_out, tmp_path):
    """`metrics BAG... --json DIR/metrics.json` from another working directory, with a
    relative bag path, then `report DIR`: the document's bag paths lead back to the bags."""
    work = tmp_path / "work"
    (work / "analysis").mkdir(parents=True)
    bag = smoke_out / "bags" / "smoke__lqr"
    rel = os.path.relpath(bag, work)
    assert not Path(rel).is_absolute()
    proc = _run(cli, "metrics", str(rel), "--json", "analysis/metrics.json", cwd=work)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((work / "analysis" / "metrics.json").read_text())
    recorded = Path(doc["runs"]["smoke__lqr"]["bag"])
    found = recorded if recorded.is_absolute() else work / "analysis" / recorded
    assert found.resolve() == bag.resolve()
    proc = _run(cli, "report", "analysis", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert (work / "analysis" / "report.md").is_file()
    assert list((work / "analysis" / "figures").glob("*.png"))


def test_controller_selection(tmp_path, capsys):
    assert main(["run", "smoke", "--controller", "lqr", "--out", str(tmp_path / "o"),
                 "--no-figures"]) == 0
    assert [p.name for p in (tmp_path / "o" / "bags").iterdir()] == ["smoke__lqr"]
    assert main(["run", "smoke", "--controller", "pid", "--out", str(tmp_path / "p")]) == 1
    assert "'pid' is not a controller" in capsys.readouterr().err


def test_a_refused_controller_parameter_stops_everything_before_running(tmp_path, capsys):
    from experiments.scenario_file import shipped_scenarios

    text = shipped_scenarios()["smoke"].read_text()
    text = text.replace("params: {strategy: selfish, constraints: constrained}",
                        "params: {strategy: selfish, constraints: constrained, N2: 0}")
    path = tmp_path / "bad_param.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "N2: 0" in t)
    assert err.startswith(f"heli-experiments: error: {path}:{line}: controllers[2].params.N2:")
    assert "[1/3]" not in err  # nothing ran
    assert not (tmp_path / "o").exists()


def test_a_failed_pipeline_leaves_previous_results(smoke_out, tmp_path, capsys):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(smoke_out, out)
    (out / "notes.txt").write_text("mine")
    before = (out / "metrics.json").read_bytes()
    bad = tmp_path / "bad.yaml"
    bad.write_text((smoke_out / "bags" / "smoke__lqr" / "run.yaml").read_text()
                   .replace("format: heli-experiments/run/1", "format: 2\nunexpected: 1"))
    assert main(["run", str(bad), "--out", str(out)]) == 1
    assert "unknown key" in capsys.readouterr().err
    assert (out / "metrics.json").read_bytes() == before
    assert (out / "notes.txt").read_text() == "mine"
    # A successful run replaces the pipeline's outputs and leaves other files alone.
    assert main(["run", "smoke", "--controller", "lqr", "--out", str(out), "--no-figures"]) == 0
    assert [p.name for p in (out / "bags").iterdir()] == ["smoke__lqr"]
    assert not (out / "figures").exists()  # no stale figures beside the new report
    assert (out / "notes.txt").read_text() == "mine"
    assert not list(tmp_path.glob(".out.partial-*"))


# -- errors name the user's argument, say what was expected and the fix --------------------


def _one_line_error(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("heli-experiments: error: "), err
    assert "Traceback" not in err
    return code, err[len("heli-experiments: error: "):].rstrip("\n")


def test_errors_name_the_argument_and_the_fix(smoke_out, tmp_path, capsys):
    """The cases of ``cli_errors.yaml``: each refusal, word for word, with the paths of
    this run put in (``{results}``, ``{bags}``, ``{bag}``, ``{plain}``: a directory with
    nothing in it, ``{tmp}``)."""
    import yaml

    (tmp_path / "plain").mkdir()
    paths = {"results": smoke_out, "bags": smoke_out / "bags",
             "bag": smoke_out / "bags" / "smoke__lqr", "plain": tmp_path / "plain",
             "tmp": tmp_path}
    cases = yaml.safe_load((Path(__file__).parent / "cli_errors.yaml").read_text())
    assert len(cases) >= 14
    for case in cases:
        argv = [arg.format(**paths) for arg in case["argv"]]
        code, reason = _one_line_error(argv, capsys)
        assert code != 0, argv
        assert reason == case["error"].format(**paths), argv


def test_report_names_a_bag_its_metrics_document_lost(smoke_out, tmp_path, capsys):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(smoke_out, copy)
    shutil.rmtree(copy / "bags" / "smoke__lqr")
    code, reason = _one_line_error(["report", str(copy)], capsys)
    assert code == 1
    assert reason == (f"{copy / 'metrics.json'}: run 'smoke__lqr' names the bag"
                      f" 'bags/smoke__lqr', which is not there ({copy / 'bags' / 'smoke__lqr'}):"
                      " were the bags moved or deleted? (--no-figures writes report.md"
                      " without them)")
    (copy / "metrics.json").write_text('{"format": "other/1", "runs": {}}')
    code, reason = _one_line_error(["report", str(copy)], capsys)
    assert reason.startswith(f"{copy / 'metrics.json'}: format 'other/1' is not a")


def test_unwritable_out_names_out(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root writes anywhere: a file in the way instead
            (tmp_path / "file").write_text("")
            target = tmp_path / "file" / "out"
        else:
            target = locked / "out"
        code, reason = _one_line_error(["run", "smoke", "--out", str(target)], capsys)
        assert code == 1
        assert reason.startswith(f"--out {target}: cannot write there: ")
    finally:
        locked.chmod(0o700)


def test_a_closed_stdout_ends_metrics_quietly(cli, smoke_out):
    """`heli-experiments metrics ... | head` that stopped reading: no traceback."""
    read, write = os.pipe()
    os.close(read)  # nobody will read: the first write fails with EPIPE
    try:
        proc = subprocess.run([str(cli), "metrics", str(smoke_out / "bags" / "smoke__lqr")],
                              stdout=write, stderr=subprocess.PIPE, text=True, timeout=120,
                              check=False)
    finally:
        os.close(write)
    assert proc.returncode == 141
    assert proc.stderr == ""


# -- progress ---------------------------------------------------------------------------


def _run_on_a_terminal(argv: list[str], timeout: float = 120.0) -> tuple[int, str]:
    """Run ``argv`` with stderr on a pseudo-terminal; its exit code and what it wrote there."""
    import pty
    import select
    import time

    master, slave = pty.openpty()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=slave,
                            stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.5)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:  # the other end closed
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
        os.close(master)
    return code, b"".join(chunks).decode("utf-8", errors="replace")


def test_progress_on_a_terminal_is_one_updating_line(cli, tmp_path):
    code, text = _run_on_a_terminal([str(cli), "run", "smoke", "--out", str(tmp_path / "o"),
                                     "--no-figures"])
    assert code == 0, text
    text = text.replace("\r\n", "\n")  # the terminal's line discipline
    assert re.search(r"\[0/3 runs\] sim [\d.]+ of 6 s \(\d+ %\)", text)
    assert "\r\x1b[K" in text  # the status line is redrawn in place
    assert re.search(r"\[\d/3 runs\] sim [\d.]+ of 6 s \(\d+ %\), \d+x real time, ETA ", text)
    for i in (1, 2, 3):
        assert re.search(rf"(^|\x1b\[K)\[{i}/3\] smoke / ", text, re.M), i
    assert text.endswith(f"\r\x1b[Kwrote {tmp_path / 'o'}/: 3 bags, metrics.json,"
                         " report.md in " + text.rsplit(" in ", 1)[1])


def test_progress_off_a_terminal_is_a_line_per_run_and_quiet_is_silent(cli, tmp_path):
    proc = _run(cli, "run", "smoke", "--out", str(tmp_path / "o"), "--no-figures")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert [line[:15] for line in lines[:3]] == ["[1/3] smoke / l", "[2/3] smoke / s",
                                                 "[3/3] smoke / s"]
    assert lines[3].startswith(f"wrote {tmp_path / 'o'}/") and len(lines) == 4
    assert "\r" not in proc.stderr
    proc = _run(cli, "run", "smoke", "--out", str(tmp_path / "q"), "--no-figures", "--quiet")
    assert (proc.returncode, proc.stderr) == (0, "")
    assert (tmp_path / "q" / "report.md").is_file()


def test_reproduce_script_quiet(repo_root, tmp_path):
    proc = subprocess.run([str(repo_root / "reproduce"), "--in-process", "--quiet", "--no-extra",
                           "--no-figures", "--out", str(tmp_path / "r")], capture_output=True,
                          text=True, timeout=600, check=False)
    assert (proc.returncode, proc.stderr) == (0, "")
    assert (tmp_path / "r" / "metrics.json").is_file()
