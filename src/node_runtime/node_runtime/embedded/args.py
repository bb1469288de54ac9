"""The ROS 2 command line, as ``ros2 run`` passes it (rcl's ``rcl_parse_arguments``).

Everything between ``--ros-args`` and ``--`` (or the end) is ROS's::

    --ros-args -p name:=value -p node:name:=value --params-file FILE
               -r from:=to -r node:from:=to -r __node:=NAME -r __ns:=/NS
               --log-level debug --log-level node:=debug -e ENCLAVE

Anything else is left to the program (:func:`remove_ros_args`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .exceptions import InvalidNamespaceException, InvalidNodeNameException
from .names import RemapRule, normalize_namespace, validate_namespace, validate_node_name
from .parameters import (
    Parameter,
    ParameterFileError,
    load_parameter_file,
    match_node_key,
    value_from_yaml,
)

__all__ = ["LOG_LEVELS", "RosArgs", "RosArgsError", "parse_ros_args", "remove_ros_args"]

LOG_LEVELS = {"unset": 0, "debug": 10, "info": 20, "warn": 30, "warning": 30, "error": 40,
              "fatal": 50}
_FLAGS_WITHOUT_VALUE = {
    "--enable-rosout-logs", "--disable-rosout-logs", "--enable-stdout-logs",
    "--disable-stdout-logs", "--enable-external-lib-logs", "--disable-external-lib-logs",
}
_FLAGS_WITH_IGNORED_VALUE = {"--log-config-file", "--log-file-name"}


class RosArgsError(ValueError):
    """A ROS argument that cannot be parsed; the message names it and says why."""


@dataclass
class RosArgs:
    """The parsed ROS part of a command line, in order of appearance."""

    remaps: list[RemapRule] = field(default_factory=list)
    # ("param", node or None, name, value) or ("file", path, entries)
    overrides: list[tuple[Any, ...]] = field(default_factory=list)
    log_levels: dict[str | None, int] = field(default_factory=dict)
    enclave: str | None = None
    unparsed: list[str] = field(default_factory=list)

    def node_name(self, default: str) -> str:
        """The node name after ``-r __node:=`` rules (node-specific ones first match)."""
        for rule in self.remaps:
            if rule.match == "__node" and rule.applies_to(default):
                return rule.replacement
        return default

    def namespace(self, node_name: str, default: str) -> str:
        for rule in self.remaps:
            if rule.match == "__ns" and rule.applies_to(node_name):
                return normalize_namespace(rule.replacement)
        return default

    def parameter_overrides(self, node_fqn: str) -> dict[str, Any]:
        """name -> value of every override selecting this node; later ones win."""
        node_base = node_fqn.rsplit("/", 1)[-1]
        out: dict[str, Any] = {}
        for item in self.overrides:
            if item[0] == "param":
                _, node, name, value = item
                if node is None or node == node_base or match_node_key(node, node_fqn):
                    out[name] = value
            else:
                _, _path, entries = item
                for key, params in entries:
                    if match_node_key(key, node_fqn):
                        out.update(params)
        return out

    def log_level(self, logger_name: str) -> int | None:
        if logger_name in self.log_levels:
            return self.log_levels[logger_name]
        return self.log_levels.get(None)


def _parse_level(text: str) -> tuple[str | None, int]:
    original = text
    name: str | None = None
    if ":=" in text:
        name, text = text.split(":=", 1)
    level = LOG_LEVELS.get(text.strip().lower())
    if level is None:
        raise RosArgsError(f"--log-level {original}: unknown level {text!r} (expected one of "
                           "debug, info, warn, error, fatal, unset)")
    return name or None, level


def parse_ros_args(argv: list[str] | None) -> RosArgs:
    """Parse the ROS arguments of ``argv`` (``sys.argv``-like, program name included)."""
    out = RosArgs()
    if not argv:
        return out
    i, ros = 0, False
    args = list(argv)
    while i < len(args):
        arg = args[i]
        if arg == "--ros-args":
            ros = True
            i += 1
            continue
        if not ros:
            out.unparsed.append(arg)
            i += 1
            continue
        if arg == "--":
            ros = False
            i += 1
            continue

        def value(flag: str, index: int = i) -> str:
            if index + 1 >= len(args) or args[index + 1] in ("--", "--ros-args"):
                raise RosArgsError(f"ROS argument {flag} needs a value")
            return args[index + 1]

        if arg in ("-r", "--remap"):
            text = value(arg)
            try:
                rule = RemapRule.parse(text)
            except ValueError as exc:
                raise RosArgsError(f"{arg} {text}: {exc}") from None
            try:
                if rule.match == "__node":
                    validate_node_name(rule.replacement)
                elif rule.match == "__ns":
                    validate_namespace(normalize_namespace(rule.replacement))
            except (InvalidNodeNameException, InvalidNamespaceException) as exc:
                raise type(exc)(exc.name, f"{exc.reason} (in {arg} {text})") from None
            out.remaps.append(rule)
            i += 2
        elif arg in ("-p", "--param"):
            text = value(arg)
            if ":=" not in text:
                raise RosArgsError(f"{arg} {text}: expected [node:]name:=value")
            lhs, rhs = text.split(":=", 1)
            node = None
            if ":" in lhs:
                node, lhs = lhs.split(":", 1)
            if not lhs:
                raise RosArgsError(f"{arg} {text}: empty parameter name")
            parsed = value_from_yaml(rhs)
            try:
                Parameter.Type.from_parameter_value(parsed)  # e.g. [[1, 2]], [1, a]
            except TypeError as exc:
                raise RosArgsError(f"{arg} {text}: {exc}") from None
            out.overrides.append(("param", node or None, lhs, parsed))
            i += 2
        elif arg == "--params-file":
            path = Path(value(arg))
            try:
                entries = load_parameter_file(path)
            except ParameterFileError as exc:
                cause = exc.__cause__
                why = cause.strerror if isinstance(cause, OSError) and cause.strerror else exc
                raise RosArgsError(f"{arg} {path}: {why}") from exc
            out.overrides.append(("file", path, entries))
            i += 2
        elif arg == "--log-level":
            name, level = _parse_level(value(arg))
            out.log_levels[name] = level
            i += 2
        elif arg in ("-e", "--enclave"):
            out.enclave = value(arg)
            i += 2
        elif arg in _FLAGS_WITH_IGNORED_VALUE:
            value(arg)
            i += 2
        elif arg in _FLAGS_WITHOUT_VALUE:
            i += 1
        else:
            raise RosArgsError(
                f"unknown ROS argument {arg!r} after --ros-args (expected -p, --params-file, "
                "-r, --log-level, -e or an rcl logging flag; the program's own arguments go "
                "before --ros-args or after --)")
    return out


def remove_ros_args(args: list[str] | None) -> list[str]:
    """``args`` without its ROS part (``rclpy.utilities.remove_ros_args``)."""
    return parse_ros_args(args).unparsed if args else []
