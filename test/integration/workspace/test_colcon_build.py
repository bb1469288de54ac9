"""``colcon build`` builds the workspace and installs entry points where ``ros2 run`` looks.

Builds into a temporary directory (never touching the checkout's build/install/log),
then resolves an executable the way ``ros2 run <package> <executable>`` does: find the
package's prefix through the ament resource index on ``AMENT_PREFIX_PATH`` (set by
sourcing the install space), then run ``<prefix>/lib/<package>/<executable>``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import pytest

REPO_ROOT = Path(__file__).resolve().parents[3]
PACKAGES = sorted(p.parent.name for p in (REPO_ROOT / "src").glob("*/package.xml"))
#: Packages without nodes (no parameter files): heli_contract (no middleware) and
#: heli_nodes (what the nodes share).
LIBRARIES = {"heli_contract", "heli_nodes"}


COLCON = Path(sys.executable).with_name("colcon")


def _colcon(base: Path, verb: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("AMENT_PREFIX_PATH", None)
    return subprocess.run(
        [str(COLCON), "--log-base", str(base / "log"), verb,
         "--base-paths", str(REPO_ROOT / "src"),
         "--build-base", str(base / "build"), "--install-base", str(base / "install"),
         "--event-handlers", "console_direct-", *args],
        cwd=base, env=env, capture_output=True, text=True, timeout=240,
    )


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A temporary build of the workspace: ``<base>/build``, ``<base>/install``."""
    base = tmp_path_factory.mktemp("colcon")
    proc = _colcon(base, "build")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return base


@pytest.fixture(scope="module")
def install_space(workspace: Path) -> Path:
    return workspace / "install"


def _sourced_env(install: Path) -> dict[str, str]:
    """The environment after ``. install/setup.sh``, as a ROS user would have it."""
    out = subprocess.run(
        ["bash", "-c", f". '{install}/setup.sh' && env -0"],
        capture_output=True, text=True, check=True, timeout=60,
    ).stdout
    return dict(item.split("=", 1) for item in out.split("\0") if "=" in item)


def _ros2_run_lookup(env: dict[str, str], package: str, executable: str) -> Path:
    """Resolve an executable like ros2run: ament index marker → prefix → lib/<package>/."""
    for prefix in env["AMENT_PREFIX_PATH"].split(os.pathsep):
        marker = Path(prefix) / "share/ament_index/resource_index/packages" / package
        if marker.is_file():
            exe = Path(prefix) / "lib" / package / executable
            assert exe.is_file() and os.access(exe, os.X_OK), exe
            return exe
    raise AssertionError(f"package {package} not in the ament index of {env['AMENT_PREFIX_PATH']}")


def test_every_package_is_installed_with_its_index_marker(install_space: Path) -> None:
    for name in PACKAGES:
        prefix = install_space / name
        assert (prefix / "share/ament_index/resource_index/packages" / name).is_file()
        assert (prefix / "share" / name / "package.xml").is_file()
        if name not in LIBRARIES:  # node packages install their parameter files
            assert list((prefix / "share" / name / "config").glob("*.yaml")), name


def test_installed_entry_point_runs_like_ros2_run(install_space: Path) -> None:
    env = _sourced_env(install_space)
    exe = _ros2_run_lookup(env, "heli_sim", "heli_model")
    proc = subprocess.run(
        [str(exe), "--set", "identified", "--json"],
        env=env, capture_output=True, text=True, timeout=60, cwd=install_space,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["trim"] == pytest.approx([18.04, -7.49], abs=0.01)  # docs/paper-errata.md §3


def test_sourced_install_space_shadows_the_checkout(install_space: Path) -> None:
    env = _sourced_env(install_space)
    for name in PACKAGES:
        proc = subprocess.run(
            [sys.executable, "-c", f"import {name}; print({name}.__file__)"],
            env=env, capture_output=True, text=True, timeout=60, cwd=install_space,
        )
        assert proc.returncode == 0, proc.stderr
        assert Path(proc.stdout.strip()).is_relative_to(install_space), proc.stdout


def test_colcon_test_runs_a_package_tests(workspace: Path) -> None:
    """``colcon test`` finds a package's tests (``src/<pkg>/test`` links ``test/core/<pkg>``)."""
    proc = _colcon(workspace, "test", "--packages-select", "lqr_controller")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    junit = ElementTree.parse(workspace / "build/lqr_controller/pytest.xml").getroot()
    suite = junit if junit.tag == "testsuite" else junit.find("testsuite")
    expected = len(list((REPO_ROOT / "test/core/lqr_controller").glob("test_*.py")))
    assert expected > 0
    assert int(suite.get("tests")) >= expected
    assert int(suite.get("failures")) == 0 and int(suite.get("errors")) == 0
