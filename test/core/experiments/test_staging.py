"""Partial output directories: owned by a live process, or stale and removed."""

from __future__ import annotations

import os
import subprocess
import sys

from experiments.staging import (
    OWNER_FILE,
    create_partial,
    is_stale,
    remove_stale_partials,
    swap_into,
)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait(timeout=60)
    return proc.pid


def test_create_partial_records_this_process(tmp_path):
    out = tmp_path / "results"
    partial = create_partial(out)
    assert partial.name == f".results.partial-{os.getpid()}"
    pid, start = (partial / OWNER_FILE).read_text().split()
    assert int(pid) == os.getpid() and start.isdigit()
    assert not is_stale(partial)
    assert remove_stale_partials(out) == []
    assert partial.is_dir()


def test_stale_partials_are_removed_and_live_ones_kept(tmp_path):
    out = tmp_path / "results"
    dead = _dead_pid()
    gone = tmp_path / f".results.partial-{dead}"
    (gone / "bags").mkdir(parents=True)
    (gone / OWNER_FILE).write_text(f"{dead} 12345\n")
    unrecorded = tmp_path / f".results.partial-{_dead_pid()}"  # no owner file: name's pid
    unrecorded.mkdir()
    parent = os.getppid()  # alive: the process that started the tests
    live = tmp_path / f".results.partial-{parent}"
    live.mkdir()
    start = open(f"/proc/{parent}/stat").read().rsplit(")", 1)[1].split()[19]
    (live / OWNER_FILE).write_text(f"{parent} {start}\n")
    reused = tmp_path / ".results.partial-1"  # a live pid, but started at another time
    reused.mkdir()
    (reused / OWNER_FILE).write_text(f"{parent} {int(start) + 1}\n")
    other = tmp_path / f".other.partial-{dead}"  # another output directory's: not ours
    other.mkdir()
    removed = remove_stale_partials(out)
    assert sorted(removed) == sorted([gone, unrecorded, reused])
    assert not gone.exists() and not unrecorded.exists() and not reused.exists()
    assert live.is_dir() and other.is_dir()


def test_swap_replaces_only_the_named_outputs(tmp_path):
    out = tmp_path / "out"
    (out / "bags" / "old").mkdir(parents=True)
    (out / "figures").mkdir()
    (out / "notes.txt").write_text("mine")
    tmp = create_partial(out)
    (tmp / "bags" / "new").mkdir(parents=True)
    (tmp / "report.md").write_text("new")
    swap_into(tmp, out, ("bags", "figures", "report.md"))
    assert [p.name for p in (out / "bags").iterdir()] == ["new"]
    assert not (out / "figures").exists()  # not made this time: removed, not left stale
    assert (out / "report.md").read_text() == "new"
    assert (out / "notes.txt").read_text() == "mine"
    assert not tmp.exists()
