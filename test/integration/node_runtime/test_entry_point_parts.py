"""The pieces behind the executables, in process: parameter tables and what ``--help``
makes of them, which command-line argument set a parameter, one-line error texts, Zenoh
endpoints and taken ports, and ``ros2z run``'s package lookup."""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path

import pytest
import yaml

import node_runtime as rt
from node_runtime.error_lines import one_line, zenoh_error_text
from node_runtime.executables import (
    PackageNotFound,
    executables,
    package_names,
    package_prefix,
    prefixes,
)
from node_runtime.execution import override_source, startup_failure
from node_runtime.parameter_table import ParameterSpec, format_value, type_name
from node_runtime.router import endpoint_in_use, parse_endpoint
from node_runtime.usage import node_arguments, usage_text, wants_help

# -- parameter tables ------------------------------------------------------------------


@pytest.mark.parametrize(("value", "name", "text"), [
    (1.0, "double", "1.0"), (3, "integer", "3"), (True, "bool", "true"),
    ("fixed", "string", "fixed"), ("two words", "string", "'two words'"), ("", "string", "''"),
    ([1, 2], "integer_array", "[1, 2]"), ([0.5], "double_array", "[0.5]"),
    ([True, False], "bool_array", "[true, false]"), (["a", "b"], "string_array", "[a, b]"),
    (rt.Parameter.Type.DOUBLE, "double", "(none)"),
])
def test_type_names_and_values_are_written_as_on_the_command_line(value, name, text) -> None:
    assert type_name(value) == name
    assert format_value(value) == text


def test_a_spec_refuses_what_cannot_be_a_declaration() -> None:
    with pytest.raises(ValueError, match="name"):
        ParameterSpec("", 1.0)
    with pytest.raises(ValueError, match=r"'mode'.*integer or double"):
        ParameterSpec("mode", "solidary", range=(0, 1))
    with pytest.raises(ValueError, match=r"'gain'.*from, to"):
        ParameterSpec("gain", 1.0, range=(0.0,))  # type: ignore[arg-type]


def test_a_spec_builds_the_descriptor_with_its_range() -> None:
    gain = ParameterSpec("gain", 1.0, "loop gain", range=(0.0, 10.0)).descriptor()
    assert gain.description == "loop gain" and not gain.read_only
    assert (gain.floating_point_range[0].from_value, gain.floating_point_range[0].to_value,
            gain.floating_point_range[0].step) == (0.0, 10.0, 0.0)
    assert len(gain.integer_range) == 0
    horizon = ParameterSpec("horizon", 10, range=(1, 100, 1), read_only=True).descriptor()
    assert horizon.read_only
    assert (horizon.integer_range[0].from_value, horizon.integer_range[0].to_value,
            horizon.integer_range[0].step) == (1, 100, 1)


def test_a_table_is_declared_with_overrides_and_its_constraints(context) -> None:
    table = (ParameterSpec("gain", 1.0, range=(0.0, 10.0)), ParameterSpec("name", "x"))
    node = rt.Node("tabled", context=context, start_parameter_services=False,
                   parameter_overrides=[rt.Parameter("gain", value=2.5)])
    assert rt.declare_parameter_table(node, table) == {"gain": 2.5, "name": "x"}
    assert node.describe_parameter("gain").floating_point_range[0].to_value == 10.0
    refused = node.set_parameters([rt.Parameter("gain", value=11.0)])[0]
    assert not refused.successful and "out of range" in refused.reason
    assert node.get_parameter("gain").value == 2.5                  # the old value stays
    node.destroy_node()


# -- --help and the program's own arguments ----------------------------------------------

def test_program_arguments_are_those_outside_ros_sections() -> None:
    argv = ["talker", "-v", "--ros-args", "-p", "a:=1", "--", "--help", "--ros-args", "-h"]
    assert node_arguments(argv) == ["-v", "--help"]
    assert wants_help(argv)
    assert not wants_help(["talker", "--ros-args", "--help"])
    assert not wants_help(["--help"])                               # argv[0] is the program


def test_usage_of_a_class_without_a_table_says_so() -> None:
    class Bare(rt.Node):
        """A node that declares its parameters as it goes."""

    text = usage_text("bare", [Bare])
    assert "A node that declares its parameters as it goes." in text
    assert "Parameters of node 'Bare': not listed here" in text
    assert "ros2z param list /Bare" in text


# -- which argument set a parameter ------------------------------------------------------

def test_the_source_of_an_override_is_the_last_argument_that_sets_it(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump({"robots": {"talker": {"ros__parameters": {
        "limits": {"gain": 2.0}}}}}))
    argv = ["talker", "--ros-args", "-p", "gain:=1.0", "-p", "talker:period:=3", "--",
            "-p", "period:=9", "--ros-args", "--params-file", str(f)]
    assert override_source(argv, "gain") == "-p gain:=1.0"
    assert override_source(argv, "period") == "-p talker:period:=3"   # not the user's -p
    assert override_source(argv, "limits.gain") == f"--params-file {f}"
    assert override_source(argv, "other") is None
    assert override_source(["talker", "--ros-args", "--params-file", "/missing.yaml"],
                           "gain") is None


def test_startup_failures_read_as_one_line() -> None:
    argv = ["talker", "--ros-args", "-p", "period:=20.0"]
    refused = rt.InvalidParameterValueException("period", 20.0, "out of range:\n[0, 10]")
    assert startup_failure(refused, argv) == "-p period:=20.0: out of range: [0, 10]"
    assert startup_failure(ValueError("bad\nthing"), argv) == "bad thing"
    try:
        {}["key"]
    except KeyError as exc:
        assert startup_failure(exc, argv, constructing=False) == "'key'"
    try:
        None.attribute  # type: ignore[attr-defined]  # noqa: B018
    except AttributeError as exc:
        text = startup_failure(exc, argv)
    assert text.startswith("AttributeError: ") and "in test_startup_failures" in text


def test_zenoh_errors_lose_their_rust_source_locations() -> None:
    raw = ("Can not create a new TCP listener bound to tcp/127.0.0.1:7447: [127.0.0.1:7447: "
           "Address already in use (os error 98) at /root/.cargo/git/x/tcp.rs:61.] at "
           "/root/.cargo/git/y/unicast.rs:338.")
    assert zenoh_error_text(RuntimeError(raw)) == (
        "Can not create a new TCP listener bound to tcp/127.0.0.1:7447: [127.0.0.1:7447: "
        "Address already in use (os error 98)]")
    assert one_line("a\n  b\n\nc ") == "a b c"


# -- router endpoints ------------------------------------------------------------------

@pytest.mark.parametrize(("text", "parsed"), [
    ("tcp/127.0.0.1:7447", ("tcp", "127.0.0.1", 7447)),
    ("tcp/[::1]:0", ("tcp", "::1", 0)),
    ("udp/localhost:7447#iface=lo", ("udp", "localhost", 7447)),
    ("unixsock-stream//tmp/zenoh.sock", ("unixsock-stream", "/tmp/zenoh.sock", None)),
])
def test_endpoints_parse(text: str, parsed: tuple) -> None:
    assert parse_endpoint(text) == parsed


@pytest.mark.parametrize(("text", "why"), [
    ("7447", "PROTOCOL/ADDRESS"), ("tcp/127.0.0.1", "HOST:PORT"),
    ("tcp/127.0.0.1:port", "'port'"), ("tcp/127.0.0.1:70000", "0-65535"),
])
def test_malformed_endpoints_are_refused_with_why(text: str, why: str) -> None:
    with pytest.raises(ValueError, match=why):
        parse_endpoint(text)


def test_a_port_someone_listens_on_is_seen_as_in_use() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert endpoint_in_use(f"tcp/127.0.0.1:{port}")
    assert not endpoint_in_use(f"tcp/127.0.0.1:{port}")       # closed: free again
    assert not endpoint_in_use("nonsense")


# -- ros2z run's lookup ------------------------------------------------------------------

def _install(root: Path, package: str, scripts: dict[str, bool]) -> Path:
    prefix = root / package
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / package).touch()
    lib = prefix / "lib" / package
    lib.mkdir(parents=True)
    for name, executable in scripts.items():
        (lib / name).write_text("#!/bin/sh\n")
        (lib / name).chmod(0o755 if executable else 0o644)
    return prefix


def test_packages_are_found_through_the_ament_index_first(tmp_path: Path) -> None:
    first = _install(tmp_path / "a", "pkg", {"one": True, "readme": False})
    second = _install(tmp_path / "b", "pkg", {"two": True})
    other = _install(tmp_path / "b", "other", {})
    env = {"AMENT_PREFIX_PATH": os.pathsep.join([str(first), str(second), str(other)])}
    assert prefixes(env) == [first, second, other, Path(sys.prefix)]
    assert package_prefix("pkg", env) == first                  # the first prefix wins
    assert [p.name for p in executables("pkg", env)] == ["one"]  # executable files only
    assert {"pkg", "other", "node_runtime"} <= package_names(env)
    assert executables("other", env) == []
    with pytest.raises(PackageNotFound):
        package_prefix("missing", env)


def test_this_environment_is_the_last_prefix() -> None:
    assert package_prefix("node_runtime", {}) == Path(sys.prefix)
    names = [p.name for p in executables("node_runtime", {})]
    assert {"talker", "listener", "ros2z", "zenoh_router"} <= set(names)
    assert names == sorted(names)
