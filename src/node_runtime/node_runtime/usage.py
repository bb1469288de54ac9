"""``--help`` of a node executable: usage, description, ``--ros-args`` forms and the
declared parameters, built without starting the node or any middleware.

The parameters come from the node class's ``PARAMETERS`` table
(:mod:`.parameter_table`); a class without one is said to declare its parameters only
when it runs (``ros2z param list NODE`` shows them then).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from typing import Any

from .parameter_table import ParameterSpec, format_value, type_name

__all__ = ["HELP_FLAGS", "describe", "node_arguments", "usage_text", "wants_help"]

HELP_FLAGS = ("-h", "--help")

_ROS_ARGS = """\
ROS arguments (after --ros-args, up to an optional --), as `ros2 run` passes them:
  -p [NODE:]NAME:=VALUE      set a parameter; the value is YAML: 1 integer, 1.0 double,
                             true bool, [1, 2] integer array, anything else a string
  --params-file FILE         parameters from a file: NODE: {ros__parameters: {NAME: VALUE}}
  -r [NODE:]FROM:=TO         remap a topic or service name
  -r __node:=NAME            rename the node;  -r __ns:=/NS  put it in a namespace
  --log-level [NAME:=]LEVEL  debug, info, warn, error or fatal
  -e ENCLAVE                 security enclave (accepted; nothing is enforced)
"""

# Every node declares it (rclpy and the embedded runtime alike).
_USE_SIM_TIME = ParameterSpec("use_sim_time", False,
                              "take the time from the /clock topic (every node has it)")


def node_arguments(argv: Sequence[str]) -> list[str]:
    """The arguments of ``argv`` (program name excluded) that are the program's own: those
    outside every ``--ros-args ... [--]`` section."""
    own: list[str] = []
    in_ros = False
    for arg in list(argv)[1:]:
        if arg == "--ros-args":
            in_ros = True
        elif in_ros and arg == "--":
            in_ros = False
        elif not in_ros:
            own.append(arg)
    return own


def wants_help(argv: Sequence[str]) -> bool:
    """Is ``-h`` or ``--help`` among the program's own arguments (not a ROS argument)?"""
    return any(arg in HELP_FLAGS for arg in node_arguments(argv))


def describe(factory: Callable[..., Any]) -> str:
    """The first paragraph of the factory's docstring (a node class or function)."""
    doc = inspect.getdoc(factory) or ""
    return " ".join(doc.split("\n\n", 1)[0].split())


def _node_name(factory: Callable[..., Any]) -> str:
    return str(getattr(factory, "NODE_NAME", getattr(factory, "__name__", repr(factory))))


def _constraints(spec: ParameterSpec) -> str:
    parts = []
    if spec.range is not None:
        lo, hi, *rest = spec.range
        parts.append(f"[{format_value(lo)}, {format_value(hi)}]"
                     + (f" step {format_value(rest[0])}" if rest and rest[0] else ""))
    if spec.read_only:
        parts.append("read-only")
    return ", ".join(parts)


def _parameter_rows(table: Sequence[ParameterSpec]) -> list[str]:
    rows = [("name", "type", "default", "constraints", "description")]
    rows += [(s.name, type_name(s.default), format_value(s.default), _constraints(s),
              s.description) for s in [*table, _USE_SIM_TIME]]
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    return [("  " + "  ".join(cell.ljust(w) for cell, w in zip(row[:4], widths, strict=True))
             + "  " + row[4]).rstrip() for row in rows]


def usage_text(prog: str, factories: Sequence[Callable[..., Any]],
               description: str | None = None) -> str:
    """The ``--help`` text of an executable running the nodes ``factories`` build."""
    lines = [f"usage: {prog} [-h] [--ros-args [ROS ARGUMENTS ...] [--]]", ""]
    text = description if description is not None else \
        " ".join(describe(f) for f in factories if describe(f))
    if text:
        lines += [text, ""]
    lines += ["options:", "  -h, --help                 show this help and exit (nothing is "
              "started)", "", *_ROS_ARGS.splitlines(), ""]
    for factory in factories:
        name = _node_name(factory)
        table = getattr(factory, "PARAMETERS", None)
        if table is None:
            lines += [f"Parameters of node '{name}': not listed here (the node declares them "
                      f"when it starts; run it and use `ros2z param list /{name}`)", ""]
            continue
        lines += [f"Parameters of node '{name}' (set with -p NAME:=VALUE):",
                  *_parameter_rows(table), ""]
    return "\n".join(lines)
