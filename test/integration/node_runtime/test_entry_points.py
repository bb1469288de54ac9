"""The executables as users start them, each a real process on loopback: a node's
``--help``, its one-line start-up errors and exit status (``run_node``), composition
(``run_nodes``), ``zenoh_router`` on a taken port, ``ros2z`` error paths and ``ros2z run``."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

PY = sys.executable


def _run(procs, *args: str, env: dict[str, str] | None = None,
         timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([PY, *args], env=env or procs.env, capture_output=True, text=True,
                          timeout=timeout)


def _node(procs, name: str, *args: str) -> subprocess.CompletedProcess:
    return _run(procs, "-m", "node_runtime.demo", name, *args)


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    return lines[0]


# -- a node's --help --------------------------------------------------------------------

def test_help_lists_usage_ros_args_and_the_declared_parameters(procs) -> None:
    out = _node(procs, "param_demo", "--help")
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""                       # nothing started: no runtime line, no log
    text = out.stdout
    assert text.startswith("usage: param_demo [-h] [--ros-args")
    assert "refuses a `mode` other than solidary or selfish" in text      # the description
    for form in ("-p [NODE:]NAME:=VALUE", "--params-file FILE", "-r __node:=NAME",
                 "--log-level"):
        assert form in text
    rows = {line.split()[0]: line.split() for line in text.splitlines()
            if line.startswith("  ") and line.split()[0] in
            ("gain", "horizon", "mode", "frozen", "use_sim_time")}
    assert rows["gain"][:4] == ["gain", "double", "1.0", "[0.0,"]
    assert rows["horizon"][:6] == ["horizon", "integer", "10", "[1,", "100]", "step"]
    assert rows["frozen"][:4] == ["frozen", "string", "fixed", "read-only"]
    assert rows["mode"][:3] == ["mode", "string", "solidary"]
    assert rows["use_sim_time"][:3] == ["use_sim_time", "bool", "false"]


def test_help_is_a_program_argument_not_a_ros_argument(procs) -> None:
    after = _node(procs, "talker", "--ros-args", "-p", "period:=0.2", "--", "-h")
    assert after.returncode == 0 and "period" in after.stdout and after.stderr == ""
    inside = _node(procs, "talker", "--ros-args", "--help")     # rcl: an unknown ROS argument
    assert inside.returncode == 1
    assert "'--help'" in _one_line(inside.stderr)


def test_help_of_a_composition_lists_every_node(procs) -> None:
    out = _node(procs, "talker_listener", "-h")
    assert out.returncode == 0, out.stderr
    assert "Parameters of node 'talker'" in out.stdout
    assert "Parameters of node 'listener'" in out.stdout
    assert "composed in one process" in out.stdout


# -- start-up errors: one line naming the argument, exit status 1 -------------------------

@pytest.mark.parametrize(("ros_args", "expected"), [
    (["-p", "period:=abc"], ["talker: cannot start: -p period:=abc:", "Type.DOUBLE"]),
    (["-p", "period:=2"], ["-p period:=2:", "expected Type.DOUBLE", "write 2.0"]),
    (["-p", "period:=20.0"], ["-p period:=20.0:", "out of range", "[0.001, 10.0]"]),
    (["--params-file", "MISSING"], ["--params-file", "missing.yaml", "No such file"]),
    (["--log-level", "loud"], ["--log-level loud:", "unknown level 'loud'", "debug"]),
    (["--bogus"], ["unknown ROS argument '--bogus'", "before --ros-args"]),
    (["-r", "__node:=9bad"], ["Invalid node name '9bad'", "-r __node:=9bad"]),
    (["-p"], ["-p needs a value"]),
])
def test_a_bad_ros_argument_is_one_line_naming_it(procs, tmp_path: Path, ros_args: list[str],
                                                   expected: list[str]) -> None:
    ros_args = [str(tmp_path / "missing.yaml") if a == "MISSING" else a for a in ros_args]
    out = _node(procs, "talker", "--ros-args", *ros_args)
    assert out.returncode == 1, out.stderr
    line = _one_line(out.stderr)
    assert line.startswith("talker: cannot start: ")
    for fragment in expected:
        assert fragment in line, line
    assert "Traceback" not in out.stderr and out.stdout == ""


def test_a_refused_value_in_a_parameter_file_names_the_file(procs, tmp_path: Path) -> None:
    params = tmp_path / "talker.yaml"
    params.write_text(yaml.safe_dump({"/talker": {"ros__parameters": {"period": 20.0}}}))
    ok = tmp_path / "ok.yaml"
    ok.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"other": 1}}}))
    out = _node(procs, "talker", "--ros-args", "-p", "period:=0.1", "--params-file",
                str(params), "--params-file", str(ok))
    assert out.returncode == 1
    line = _one_line(out.stderr)
    assert f"--params-file {params}:" in line and "out of range" in line   # it won over -p


def test_an_exception_in_a_constructor_is_one_line_with_where(procs) -> None:
    script = textwrap.dedent("""\
        import node_runtime as rt
        class Broken(rt.Node):
            def __init__(self):
                super().__init__("broken")
                self.ratio = 1 / 0
        raise SystemExit(rt.run_node(Broken, ["broken"]))
        """)
    out = _run(procs, "-c", script)
    assert out.returncode == 1
    line = _one_line(out.stderr)
    assert line.startswith("broken: cannot start: ZeroDivisionError: division by zero (at ")
    assert "in __init__" in line


def test_a_callback_that_raises_is_logged_and_the_exit_status_says_so(procs) -> None:
    script = textwrap.dedent("""\
        import node_runtime as rt
        class Faulty(rt.Node):
            def __init__(self):
                super().__init__("faulty")
                self.timer = self.create_timer(0.05, self.tick)
            def tick(self):
                raise RuntimeError("sensor unplugged")
        raise SystemExit(rt.run_node(Faulty, ["faulty"]))
        """)
    proc = procs.spawn("-c", script)
    proc.wait_for("sensor unplugged", timeout=15)
    assert proc.stop(signal.SIGINT) == 1
    assert proc.matching(r"^faulty: \d+ callback\(s\) raised while spinning")


def test_an_override_no_node_declares_is_warned_about(procs) -> None:
    talker = procs.node("talker", "-p", "perod:=0.1", "-p", "period:=0.05")
    talker.wait_for("Publishing", timeout=15)
    warning = talker.wait_for("warning: -p perod:=0.1")
    assert "did you mean 'period'?" in warning[0]
    assert talker.stop(signal.SIGINT) == 0


def test_composition_runs_both_nodes_in_one_process(procs) -> None:
    both = procs.node("talker_listener", "-p", "period:=0.05")
    both.wait_for(r"I heard: \[Hello World: \d+\]", timeout=15, count=3)
    procs.wait_graph(lambda names: {"/talker", "/listener"} <= set(names))
    assert len(both.matching(r"\[node_runtime\] using")) == 1
    assert both.stop(signal.SIGTERM) == 0
    assert not both.matching("Traceback")
    procs.wait_graph(lambda names: not {"/talker", "/listener"} & set(names))


# -- zenoh_router ----------------------------------------------------------------------

def test_a_second_router_on_a_taken_port_says_which_and_what_to_do(procs) -> None:
    out = _run(procs, "-m", "node_runtime.router", "--listen", procs.router.endpoint)
    assert out.returncode == 1
    line = _one_line(out.stderr)
    assert line.startswith(f"zenoh_router: port {procs.port} is in use")
    assert "another router running?" in line and "--listen tcp/127.0.0.1:PORT" in line


@pytest.mark.parametrize(("endpoint", "why"), [
    ("nonsense", "expected PROTOCOL/ADDRESS"),
    ("tcp/127.0.0.1:99999", "port '99999'"),
    ("tcp/localhost", "expected tcp/HOST:PORT"),
])
def test_a_malformed_listen_endpoint_is_refused_in_one_line(procs, endpoint: str,
                                                             why: str) -> None:
    out = _run(procs, "-m", "node_runtime.router", "--listen", endpoint)
    assert out.returncode == 2
    line = _one_line(out.stderr)
    assert line.startswith(f"zenoh_router: --listen {endpoint}: ") and why in line


# -- ros2z error paths -----------------------------------------------------------------

@pytest.mark.parametrize(("args", "status", "expected"), [
    ([], 2, ["ros2z: error:", "required: command", "usage: ros2z"]),
    (["frobnicate"], 2, ["invalid choice: 'frobnicate'", "run"]),
    (["param", "set", "/param_demo", "gain"], 2, ["ros2z param set: error:", "value"]),
    (["--timeout", "-1", "node", "list"], 2, ["--timeout", "positive number", "'-1'"]),
    (["topic", "echo", "bad name"], 2, ["topic_name", "'bad name'"]),
    (["topic", "echo", "/x", "--count", "0"], 2, ["--count", "positive whole number", "'0'"]),
    (["param", "get", "9node", "x"], 2, ["node_name", "'9node'", "e.g. /talker"]),
    (["--timeout", "0.5", "param", "get", "/no_node", "x"], 1,
     ["Node not found", "/no_node", "ros2z node list"]),
    (["--timeout", "0.5", "topic", "echo", "/nothing_here"], 1,
     ["/nothing_here", "no publisher seen within 0.5 s", "std_msgs/msg/String"]),
    (["--timeout", "0.5", "topic", "echo", "/x", "no_such/msg/Type"], 1,
     ["'no_such/msg/Type' is invalid"]),
    (["param", "dump", "/x", "--output-dir", "MISSING"], 1, ["--output-dir", "no such dir"]),
    (["topic", "hz", "/nothing_here", "--duration", "0.5"], 1,
     ["No message on /nothing_here", "ros2z topic list"]),
])
def test_ros2z_errors_are_one_line_naming_the_argument(procs, tmp_path: Path, args: list[str],
                                                       status: int,
                                                       expected: list[str]) -> None:
    args = [str(tmp_path / "missing") if a == "MISSING" else a for a in args]
    out = procs.ros2z(*args)
    assert out.returncode == status, out.stderr
    line = _one_line(out.stderr)
    for fragment in expected:
        assert fragment in line, line


# -- ros2z run -------------------------------------------------------------------------

def test_ros2z_run_starts_the_installed_talker_and_passes_signals(procs) -> None:
    listener = procs.node("listener")
    talker = procs.spawn("-m", "node_runtime.cli", "run", "node_runtime", "talker",
                         "--ros-args", "-p", "period:=0.05")
    listener.wait_for(r"I heard: \[Hello World: \d+\]", timeout=20, count=3)
    procs.wait_graph(lambda names: "/talker" in names)
    assert talker.stop(signal.SIGINT) == 0           # the talker itself got the signal
    assert not talker.matching("Traceback")
    procs.wait_graph(lambda names: "/talker" not in names)


@pytest.mark.parametrize(("args", "status", "expected"), [
    (["nod_runtime", "talker"], 1, ["Package 'nod_runtime' not found", "node_runtime?"]),
    (["node_runtime", "talkr"], 1, ["No executable found: 'talkr'", "did you mean talker"]),
    (["node_runtime"], 2, ["EXECUTABLE is required", "talker", "param_demo"]),
    ([], 2, ["PACKAGE and EXECUTABLE are required", "ros2z run --help"]),
    (["--frob", "node_runtime", "talker"], 2, ["unknown option '--frob'"]),
])
def test_ros2z_run_errors_are_one_line(procs, args: list[str], status: int,
                                       expected: list[str]) -> None:
    out = procs.ros2z("run", *args)
    assert out.returncode == status, out.stderr
    line = _one_line(out.stderr)
    assert line.startswith("ros2z run: ")
    for fragment in expected:
        assert fragment in line, line
    assert out.stdout == ""


def test_ros2z_run_help_lists_the_packages_executables(procs) -> None:
    out = procs.ros2z("run", "--help")
    assert out.returncode == 0 and out.stderr == ""
    assert out.stdout.startswith("usage: ros2z run")
    listed = {line.split(":")[0].strip(): line.split(":", 1)[1].split()
              for line in out.stdout.splitlines() if re.match(r"  \w+: ", line)}
    assert {"talker", "listener", "param_demo", "talker_listener"} <= set(listed["node_runtime"])
    assert "heli-experiments" in listed["experiments"]          # every package of the prefix
    one = procs.ros2z("run", "node_runtime", "--help")
    assert one.returncode == 0 and "Executables of package 'node_runtime'" in one.stdout
    assert "experiments:" not in one.stdout


def _prefix(tmp_path: Path, package: str) -> Path:
    """An install prefix as colcon makes one: ament index marker and lib/<package>/."""
    prefix = tmp_path / "install" / package
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).touch()
    lib = prefix / "lib" / package
    (lib / ".hidden").mkdir(parents=True)
    script = lib / "hello"
    script.write_text('#!/bin/sh\necho "hello $FOO:$*"\nexit 3\n')
    script.chmod(0o755)
    (lib / ".hidden" / "secret").write_text("#!/bin/sh\nexit 0\n")
    (lib / ".hidden" / "secret").chmod(0o755)
    (lib / "notes.txt").write_text("not executable\n")
    return prefix


def test_ros2z_run_finds_a_package_through_ament_prefix_path(procs, tmp_path: Path) -> None:
    prefix = _prefix(tmp_path, "fakepkg")
    env = dict(procs.env, AMENT_PREFIX_PATH=os.pathsep.join([str(prefix), "/nonexistent"]))
    out = _run(procs, "-m", "node_runtime.cli", "run", "fakepkg", "hello", "a",
               "--ros-args", "-p", "x:=1", env=env)
    assert out.returncode == 3, out.stderr                   # the executable's own status
    assert out.stdout == "hello :a --ros-args -p x:=1\n"     # arguments passed unchanged
    listed = _run(procs, "-m", "node_runtime.cli", "run", "fakepkg", env=env)
    assert listed.returncode == 2
    assert _one_line(listed.stderr).endswith("executables of package 'fakepkg': hello")
    prefixed = _run(procs, "-m", "node_runtime.cli", "run", "--prefix", "env FOO=bar",
                    "fakepkg", "hello", env=env)
    assert prefixed.returncode == 3 and prefixed.stdout == "hello bar:\n"
    hidden = _run(procs, "-m", "node_runtime.cli", "run", "fakepkg", "secret", env=env)
    assert hidden.returncode == 1 and "No executable found" in hidden.stderr


def test_ros2z_run_finds_a_colcon_install_space_first(procs, tmp_path: Path) -> None:
    """After `. install/setup.sh` of a real colcon build, `ros2z run` picks the install
    space's executable over this environment's (shown by `--prefix echo`, which prints the
    command instead of running it)."""
    repo = Path(__file__).resolve().parents[3]
    env = {k: v for k, v in procs.env.items() if k != "AMENT_PREFIX_PATH"}
    build = subprocess.run(
        [str(Path(PY).with_name("colcon")), "--log-base", str(tmp_path / "log"), "build",
         "--base-paths", str(repo / "src"), "--packages-up-to", "node_runtime",
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
         "--event-handlers", "console_direct-"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    sourced = subprocess.run(["bash", "-c", f". '{tmp_path}/install/setup.sh' && env -0"],
                             env=env, capture_output=True, text=True, check=True, timeout=60)
    env = dict(item.split("=", 1) for item in sourced.stdout.split("\0") if "=" in item)
    out = _run(procs, "-m", "node_runtime.cli", "run", "--prefix", "echo", "node_runtime",
               "talker", "--ros-args", "-p", "period:=0.1", env=env)
    assert out.returncode == 0, out.stderr
    installed = tmp_path / "install" / "node_runtime" / "lib" / "node_runtime" / "talker"
    assert out.stdout.split() == [str(installed), "--ros-args", "-p", "period:=0.1"]
