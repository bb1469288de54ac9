"""Files a later run trusts are written atomically: a crash halfway through writing (the
write made to fail after half the bytes) leaves the old file as it was, or no file,
never half a file, and no temporary file. One test per writer: run.yaml, metrics.json,
report.md, a figure, graph_plan's scenario and metrics files, `heli-experiments metrics
--json`, a session config file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import heli_contract.atomic_files as atomic_files
from heli_contract.atomic_files import write_text_atomically


class Crash(OSError):
    """The simulated crash: raised halfway through a write."""


@pytest.fixture
def crash_halfway(monkeypatch):
    """Make the ``n``-th atomic write (1-based) write half its bytes, then raise Crash."""
    def arm(n: int = 1) -> None:
        calls = {"n": 0}
        real = atomic_files._write

        def half(fh, data: bytes) -> None:
            calls["n"] += 1
            if calls["n"] == n:
                fh.write(data[:len(data) // 2])
                fh.flush()
                raise Crash("crash halfway (test)")
            real(fh, data)

        monkeypatch.setattr(atomic_files, "_write", half)
    return arm


def _no_temporaries(directory: Path) -> None:
    assert [p.name for p in directory.iterdir() if p.name.endswith(".tmp")] == []


def test_the_helper_leaves_the_old_file_or_none(tmp_path, crash_halfway):
    old = tmp_path / "old.txt"
    old.write_text("old contents\n", encoding="utf-8")
    crash_halfway()
    with pytest.raises(Crash):
        write_text_atomically(old, "new contents " * 1000)
    assert old.read_text(encoding="utf-8") == "old contents\n"
    crash_halfway()
    with pytest.raises(Crash):
        write_text_atomically(tmp_path / "new.txt", "new contents " * 1000)
    assert not (tmp_path / "new.txt").exists()
    _no_temporaries(tmp_path)


def test_run_yaml(tmp_path, crash_halfway):
    from experiments.recording import write_run_yaml

    write_run_yaml(tmp_path, {"scenario": {"name": "old"}}, "old")
    before = (tmp_path / "run.yaml").read_bytes()
    crash_halfway()
    with pytest.raises(Crash):
        write_run_yaml(tmp_path, {"scenario": {"name": "new", "pad": list(range(500))}}, "new")
    assert (tmp_path / "run.yaml").read_bytes() == before
    _no_temporaries(tmp_path)


def test_metrics_json_and_report_md(tmp_path, crash_halfway, monkeypatch):
    import experiments.report
    from experiments.reproduce import write_outputs

    (tmp_path / "metrics.json").write_text('{"old": true}\n', encoding="utf-8")
    (tmp_path / "report.md").write_text("# old report\n", encoding="utf-8")
    monkeypatch.setattr(experiments.report, "render_report",
                        lambda doc, figures, command: "# new report\n" * 500)
    doc = {"new": list(range(500))}
    crash_halfway(1)  # metrics.json
    with pytest.raises(Crash):
        write_outputs(tmp_path, doc, {}, command="test", figures=False)
    assert json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8")) == {"old": True}
    assert (tmp_path / "report.md").read_text(encoding="utf-8") == "# old report\n"
    monkeypatch.undo()
    monkeypatch.setattr(experiments.report, "render_report",
                        lambda doc, figures, command: "# new report\n" * 500)
    crash_halfway(2)  # report.md, after a whole metrics.json
    with pytest.raises(Crash):
        write_outputs(tmp_path, doc, {}, command="test", figures=False)
    assert json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8")) == doc
    assert (tmp_path / "report.md").read_text(encoding="utf-8") == "# old report\n"
    _no_temporaries(tmp_path)


def test_a_figure(tmp_path, monkeypatch):
    """matplotlib dying halfway through a PNG: the old PNG stays."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.figure
    import matplotlib.pyplot as plt

    from experiments.figures import save_figure

    path = tmp_path / "fig.png"
    fig = plt.figure(figsize=(1, 1))
    save_figure(fig, path)
    before = path.read_bytes()
    real = matplotlib.figure.Figure.savefig

    def dies_halfway(self, fname, *args, **kwargs):
        real(self, fname, *args, **kwargs)
        data = Path(fname).read_bytes()
        Path(fname).write_bytes(data[:len(data) // 2])
        raise Crash("crash halfway (test)")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", dies_halfway)
    fig = plt.figure(figsize=(1.5, 1.5))
    fig.add_subplot().plot([0, 1], [1, 0])
    with pytest.raises(Crash):
        save_figure(fig, path)
    assert path.read_bytes() == before
    _no_temporaries(tmp_path)


def test_graph_plan_scenario_and_metrics_files(tmp_path, crash_halfway):
    from experiments.graph_plan import write_table_i

    path = tmp_path / "table_i.yaml"
    write_table_i("smoke", path)
    before = path.read_bytes()
    path.write_bytes(before)
    crash_halfway()
    with pytest.raises(Crash):
        write_table_i("smoke", path)
    assert path.read_bytes() == before
    _no_temporaries(tmp_path)


def test_metrics_json_of_the_cli(tmp_path, crash_halfway, capsys):
    from experiments.bag_writer import write_run_bag
    from experiments.cli import main
    from experiments.rundata import RunData

    n = 30
    stamps = np.arange(n, dtype=np.int64) * 10_000_000
    z = np.zeros((n, 2))
    bag = tmp_path / "bag"
    write_run_bag(bag, RunData(stamps, z, z, z + 0.1, z, stamps[:-1].copy(), z[:-1], z[:-1],
                               np.zeros(n - 1)), [{}] * (n - 1))
    out = tmp_path / "m.json"
    out.write_text('{"old": true}\n', encoding="utf-8")
    crash_halfway()
    assert main(["metrics", str(bag), "--json", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "crash halfway" in err[0]
    assert json.loads(out.read_text(encoding="utf-8")) == {"old": True}
    _no_temporaries(tmp_path)


def test_a_session_config_file(tmp_path, crash_halfway):
    from node_runtime.embedded.session import write_session_config_file

    path = tmp_path / "session.json5"
    write_session_config_file(path, ["tcp/127.0.0.1:1"])
    before = path.read_bytes()
    crash_halfway()
    with pytest.raises(Crash):
        write_session_config_file(path, ["tcp/127.0.0.1:2"])
    assert path.read_bytes() == before
    _no_temporaries(tmp_path)
