"""Shared fixtures: one smoke pipeline and one full reproduction per test session."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from experiments.reproduce import run_pipeline
from experiments.scenario_file import resolve_scenario

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def smoke_out(tmp_path_factory) -> Path:
    """``heli-experiments run smoke`` in process: bags, metrics.json, report.md, figures."""
    out = tmp_path_factory.mktemp("smoke") / "out"
    run_pipeline([resolve_scenario("smoke")], out, command="test smoke", progress=None)
    return out


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory) -> tuple[Path, dict, list[str]]:
    """The README's fast path, ``./reproduce --in-process --out DIR`` (about 10 s): the directory,
    its ``metrics.json`` and the progress lines on stderr."""
    out = tmp_path_factory.mktemp("repro") / "reproduction"
    proc = subprocess.run([str(REPO / "reproduce"), "--in-process", "--out", str(out)],
                          capture_output=True,
                          text=True, timeout=600, check=False, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    return out, doc, proc.stderr.splitlines()


@pytest.fixture(scope="session")
def cli() -> Path:
    """The installed console script."""
    path = REPO / ".venv" / "bin" / "heli-experiments"
    assert path.exists(), "run tools/bootstrap.sh main first"
    return path
