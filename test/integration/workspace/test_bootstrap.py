"""``tools/bootstrap.sh`` in a temporary copy of the repository, as real processes.

The jazzy set (the smaller one) is built once; then: an activated environment first on
``PATH``, or another ``python3`` first on it, does not rebuild; console scripts work after
the build directory is moved into place; a stale build directory of a dead bootstrap is
removed; Ctrl-C (SIGINT to the process group) and ``kill`` (SIGTERM to the script) during
a rebuild print one line and leave the previous environment as it was, with no build
directory and no process left behind. Every wait is bounded.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

BUILD_TIMEOUT = 400.0
IGNORE = shutil.ignore_patterns(".git", ".venv", ".venv-jazzy", ".venv*.tmp-*", "out",
                                "build", "install", "log", "__pycache__", "*.egg-info",
                                ".pytest_cache", ".ruff_cache", ".mypy_cache")


def _plain_env() -> dict[str, str]:
    """This environment without any virtual environment on PATH (a plain shell)."""
    env = dict(os.environ)
    env.pop("VIRTUAL_ENV", None)
    env.pop("PYTHON", None)
    parts = env.get("PATH", "").split(os.pathsep)
    env["PATH"] = os.pathsep.join(p for p in parts
                                  if not (Path(p) / "activate").is_file())
    return env


def _activated_env(venv: Path) -> dict[str, str]:
    """What ``. VENV/bin/activate`` gives: its bin/ first on PATH, VIRTUAL_ENV set."""
    env = _plain_env()
    env["VIRTUAL_ENV"] = str(venv)
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env['PATH']}"
    return env


def _bootstrap(copy: Path, env: dict[str, str] | None = None,
               timeout: float = BUILD_TIMEOUT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(copy / "tools" / "bootstrap.sh"), "jazzy"], cwd=copy,
                          env=env or _plain_env(), capture_output=True, text=True,
                          timeout=timeout, check=False)


def _processes_naming(path: Path) -> list[str]:
    """Command lines of the live processes that mention ``path``."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(path) in cmd:
            found.append(f"{proc.name}: {cmd}")
    return found


@pytest.fixture(scope="module")
def copy(repo_root: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the repository (no environments) with ``.venv-jazzy`` built in it."""
    dest = tmp_path_factory.mktemp("bootstrap") / "repo"
    shutil.copytree(repo_root, dest, symlinks=True, ignore=IGNORE)
    proc = _bootstrap(dest)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stderr.splitlines()
    assert lines[0].startswith("bootstrap: building .venv-jazzy with Python ")
    assert lines[0].endswith(": no complete environment yet")
    assert lines[-1] == "bootstrap: .venv-jazzy ready"
    return dest


def _identity(venv: Path) -> tuple[int, int, str]:
    """What a rebuild changes: the directory's inode, bin/python's mtime, the hash."""
    return (venv.stat().st_ino, (venv / "bin" / "python").lstat().st_mtime_ns,
            (venv / ".bootstrap-hash").read_text())


def test_an_activated_environment_on_path_does_not_rebuild(copy):
    venv = copy / ".venv-jazzy"
    before = _identity(venv)
    env = _activated_env(venv)
    which = subprocess.run(["bash", "-c", "command -v python3"], env=env, capture_output=True,
                           text=True, timeout=30, check=True).stdout.strip()
    assert which == str(venv / "bin" / "python3")  # the case of the issue
    for _ in range(2):
        proc = _bootstrap(copy, env, timeout=60)
        assert (proc.returncode, proc.stderr) == (0, "")
    proc = _bootstrap(copy, timeout=60)  # and again from a plain shell
    assert (proc.returncode, proc.stderr) == (0, "")
    assert _identity(venv) == before


def test_another_python3_first_on_path_does_not_rebuild(copy, tmp_path):
    """A python3 that is not the environment's (here a wrapper script) first on PATH."""
    venv = copy / ".venv-jazzy"
    before = _identity(venv)
    shim = tmp_path / "bin"
    shim.mkdir()
    real = subprocess.run(["bash", "-c", "command -v python3"], env=_plain_env(),
                          capture_output=True, text=True, timeout=30, check=True).stdout.strip()
    (shim / "python3").write_text(f'#!/bin/sh\nexec "{real}" "$@"\n')
    (shim / "python3").chmod(0o755)
    env = _plain_env()
    env["PATH"] = f"{shim}{os.pathsep}{env['PATH']}"
    proc = _bootstrap(copy, env, timeout=60)
    assert (proc.returncode, proc.stderr) == (0, "")
    assert _identity(venv) == before


def test_console_scripts_work_after_the_move(copy):
    venv = copy / ".venv-jazzy"
    for script, args in (("pytest", ["--version"]), ("heli_model", ["--set", "identified"])):
        path = venv / "bin" / script
        assert path.read_text().splitlines()[0] == f"#!{venv}/bin/python", script
        proc = subprocess.run([str(path), *args], capture_output=True, text=True,
                              timeout=60, check=False, env=_plain_env())
        assert proc.returncode == 0, (script, proc.stderr)
    assert f'VIRTUAL_ENV="{venv}"' in (venv / "bin" / "activate").read_text() or \
        f"VIRTUAL_ENV={venv}\n" in (venv / "bin" / "activate").read_text()
    leftovers = [p for p in venv.rglob("*") if p.is_file() and not p.is_symlink()
                 and "site-packages" not in p.parts and ".tmp-" in p.read_bytes().decode(
                     errors="replace")]
    assert leftovers == []
    assert not list(copy.glob(".venv-jazzy.tmp-*"))


def test_a_stale_build_directory_is_removed(copy):
    dead = subprocess.Popen(["true"])
    dead.wait(timeout=30)
    stale = copy / f".venv-jazzy.tmp-{dead.pid}"
    (stale / "bin").mkdir(parents=True)
    proc = _bootstrap(copy, timeout=60)
    assert (proc.returncode, proc.stderr) == (0, "")
    assert not stale.exists()


@pytest.mark.parametrize("how", ["SIGINT to the process group", "SIGTERM to the script"])
def test_an_interrupted_rebuild_leaves_the_environment_as_it_was(copy, how, wait_until,
                                                                start_session):
    venv = copy / ".venv-jazzy"
    before = _identity(venv)
    req = copy / "requirements" / "jazzy.txt"
    text = req.read_text()
    req.write_text(text + "# a change that asks for a rebuild\n")
    try:
        proc = start_session([str(copy / "tools" / "bootstrap.sh"), "jazzy"], cwd=copy,
                             env=_plain_env(), stderr=subprocess.PIPE, text=True)
        first = proc.stderr.readline()
        assert first.startswith("bootstrap: building .venv-jazzy with Python ")
        assert first.rstrip().endswith("requirements/jazzy.txt or tools/bootstrap.sh changed")
        building = copy / f".venv-jazzy.tmp-{proc.pid}"
        wait_until(lambda: (building / "bin" / "python").exists(), 120, "the build directory")
        if how.startswith("SIGINT"):
            os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal sends
        else:
            proc.send_signal(signal.SIGTERM)   # what kill and timeout send
        rest = proc.stderr.read()
        code = proc.wait(timeout=60)
        assert code == (130 if how.startswith("SIGINT") else 143)
        assert rest == "bootstrap: interrupted; .venv-jazzy left as it was\n"
        assert not building.exists()
        assert not list(copy.glob(".venv-jazzy.*-*"))
        wait_until(lambda: not _processes_naming(copy), 30, "every bootstrap child ending")
        assert _identity(venv) == before
        check = subprocess.run([str(venv / "bin" / "python"), "-c", "import numpy, scipy"],
                               capture_output=True, text=True, timeout=60, check=False)
        assert check.returncode == 0, check.stderr
    finally:
        req.write_text(text)
