"""Helpers shared by the experiments core tests (scenario text, synthetic runs)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from experiments.rundata import RunData

SCENARIO_DIR = Path(__file__).resolve().parents[3] / "src" / "experiments" / "config" / "scenarios"

#: A small valid scenario; tests edit one line of it at a time.
MINIMAL = """\
name: tiny
duration: 1.0
Ts: 0.01
plant:
  parameter_set: identified
events:
  - {at: 0.1, kind: setpoint, axis: pitch, value: 0.1}
  - {at: 0.5, kind: disturbance, axis: yaw, value: 0.02, duration: 0.1}
controllers:
  - {name: a, type: epsac, params: {strategy: solidary}}
windows:
  all: [0.0, 1.0]
table2_window: all
"""


@pytest.fixture
def scenario_dir() -> Path:
    """The shipped scenario files."""
    return SCENARIO_DIR


@pytest.fixture
def minimal_text() -> str:
    return MINIMAL


@pytest.fixture
def write_scenario(tmp_path: Path) -> Callable[[str], Path]:
    """Write scenario text to a file and return its path."""

    def write(text: str, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture
def make_run() -> Callable[..., RunData]:
    """Build a :class:`RunData` from sampled signals (commands at every state but the last)."""

    def make(t: np.ndarray, y: np.ndarray, r: np.ndarray, *, command: np.ndarray | None = None,
             requested: np.ndarray | None = None) -> RunData:
        n = t.size
        stamps = np.round(t * 1e9).astype(np.int64)
        cmd = np.zeros((n - 1, 2)) if command is None else command
        req = np.full((n - 1, 2), np.nan) if requested is None else requested
        return RunData(stamps_ns=stamps, position=y, velocity=np.zeros((n, 2)), setpoint=r,
                       disturbance=np.zeros((n, 2)), command_stamps_ns=stamps[:-1].copy(),
                       command=cmd, requested=req, solve_time_s=np.full(n - 1, np.nan))

    return make
