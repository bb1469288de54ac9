"""Fixtures shared by every test directory.

Layout: ``test/core/`` holds the pure-Python tests of the cores (numpy, scipy, osqp and
PyYAML only); ``run-tests`` runs them twice, in ``.venv`` and in ``.venv-jazzy`` (ROS 2
Jazzy's numpy 1.26 / scipy 1.11). ``test/integration/`` holds everything that needs the
rest (rosbags, mcap, zenoh, matplotlib, colcon, real processes).
"""

from __future__ import annotations

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root (the colcon workspace root)."""
    return REPO_ROOT
