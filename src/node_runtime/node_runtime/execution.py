"""Running nodes as a process: what a node executable's ``main`` calls.

:func:`run_node` (one node) and :func:`run_nodes` (several nodes on one
``SingleThreadedExecutor``, ROS 2 composition) do what every rclpy ``main`` does --
``init`` with the command line, build the nodes, spin, on SIGINT/SIGTERM destroy the
nodes and shut the context down -- and return the process exit status:

* 0 after a clean stop (Ctrl-C, SIGTERM, ``shutdown()`` from elsewhere);
* 1 with one line ``PROG: cannot start: ARGUMENT: why`` on stderr when the node cannot
  start: a bad ``--ros-args`` argument, a ``-p``/``--params-file`` value its declaration
  refuses, an exception in the constructor;
* 1 when a callback raised while spinning (rclpy ends ``spin`` with it, the embedded
  runtime logs it and goes on; either way it is logged and the status says so).

``-h``/``--help`` among the program's own arguments prints the usage (:mod:`.usage`) and
returns 0 without starting anything. ``SIGUSR1`` prints the stack of every Python thread
of the process to stderr (:func:`faulthandler.register`) and the process goes on: where a
node that seems stuck is, without a debugger. The code is written once against the seam's
names (``rt.init``, ``rt.SingleThreadedExecutor``, ``rt.ExternalShutdownException``,
``rt.try_shutdown``), so it runs unchanged on rclpy.
"""

from __future__ import annotations

import difflib
import faulthandler
import itertools
import os
import signal
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import node_runtime as rt

from .error_lines import EXIT_FAILURE, one_line, print_error, zenoh_error_text
from .selection import hold_choice_line, release_choice_line
from .usage import usage_text, wants_help

__all__ = ["dump_stacks_on_sigusr1", "override_source", "run_node", "run_nodes", "startup_failure"]

NodeFactory = Callable[[], Any]


def run_node(factory: NodeFactory, args: Sequence[str] | None = None, *,
             name: str | None = None, description: str | None = None) -> int:
    """Run the node ``factory()`` builds until shutdown; the process exit status.

    ``args`` is the command line (default ``sys.argv``), ``name`` the program name for
    messages and ``--help`` (default: the base name of ``args[0]``), ``description`` the
    ``--help`` description (default: the factory's docstring, first paragraph).
    """
    return run_nodes([factory], args, name=name, description=description)


def run_nodes(factories: Sequence[NodeFactory], args: Sequence[str] | None = None, *,
              name: str | None = None, description: str | None = None) -> int:
    """Run the nodes the ``factories`` build, in this order, on one executor (ROS 2
    composition); the process exit status. Arguments as for :func:`run_node`."""
    argv = list(sys.argv if args is None else args)
    prog = name or (os.path.basename(argv[0]) if argv and argv[0] else "node")
    if wants_help(argv):
        print(usage_text(prog, factories, description))
        return 0
    hold_choice_line()  # a process that cannot start prints its one error line only
    dump_stacks_on_sigusr1()
    try:
        rt.init(args=argv)
    except Exception as exc:
        release_choice_line(rt.RUNTIME, log=False)
        print_error(prog, f"cannot start: {startup_failure(exc, argv, constructing=False)}")
        return EXIT_FAILURE
    nodes: list[Any] = []
    executor: Any = None
    status = 0
    try:
        for factory in factories:
            nodes.append(factory())
        release_choice_line(rt.RUNTIME)
        _warn_unused_overrides(prog, argv, nodes, factories)
        executor = rt.SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, rt.ExternalShutdownException):
        pass
    except Exception as exc:
        status = EXIT_FAILURE
        if executor is None:
            release_choice_line(rt.RUNTIME, log=False)
            print_error(prog, f"cannot start: {startup_failure(exc, argv)}")
        else:  # rclpy ends spin with the exception of a callback
            rt.get_logger(prog).error(
                f"a callback raised {type(exc).__name__}: {exc}; stopping\n"
                + "".join(traceback.format_exception(exc)).rstrip())
    finally:
        release_choice_line(rt.RUNTIME, log=False)
        if executor is not None:
            executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rt.try_shutdown()
    failed = sum(int(getattr(node, "callback_errors", 0)) for node in nodes)
    if failed:
        print_error(prog, f"{failed} callback(s) raised while spinning (logged above)")
        status = EXIT_FAILURE
    return status


def dump_stacks_on_sigusr1() -> None:
    """On ``SIGUSR1``, print every Python thread's stack to stderr and go on (where the
    platform has the signal). The dump is written from the signal handler itself, so it
    shows a thread that holds the interpreter or waits forever, and wakes nothing."""
    if hasattr(signal, "SIGUSR1"):
        faulthandler.register(signal.SIGUSR1, file=sys.stderr, all_threads=True,
                              chain=False)


def startup_failure(exc: BaseException, argv: Sequence[str], *,
                    constructing: bool = True) -> str:
    """Why the process could not start, one line: the command-line argument responsible
    (for a refused parameter override) and the exception's message; for an unexpected
    exception in a constructor also its type and where it was raised."""
    text = zenoh_error_text(exc)
    if isinstance(exc, (rt.InvalidParameterValueException, rt.InvalidParameterTypeException)):
        parameter = _parameter_named(exc)
        source = override_source(argv, parameter) if parameter else None
        if source is None:
            return text
        reason = getattr(exc, "reason", None)  # the embedded runtime keeps it apart
        return f"{source}: {one_line(reason) if reason else text}{_type_hint(exc, source)}"
    if not constructing or isinstance(exc, (ValueError, OSError, LookupError)):
        return text
    where = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    at = f" (at {Path(where[0].filename).name}:{where[0].lineno} in {where[0].name})" \
        if where else ""
    return f"{type(exc).__name__}: {text}{at}"


def _type_hint(exc: BaseException, source: str) -> str:
    """How to write an integer override for a double parameter, the usual mistake."""
    expected = getattr(exc, "expected_type", None)
    value = source.split(":=", 1)[-1]
    if getattr(expected, "name", None) == "DOUBLE" and value.lstrip("+-").isdigit():
        return f" (write {value}.0 for a double)"
    return ""


def _parameter_named(exc: BaseException) -> str | None:
    """The parameter a parameter exception is about (embedded: an attribute; rclpy: the
    ``: NAME`` its message ends with)."""
    parameter = getattr(exc, "parameter", None)
    if parameter is not None:
        return str(getattr(parameter, "name", parameter))
    message = str(exc)
    if "'" in message:
        head = message.split("parameter '", 1)
        if len(head) == 2:
            return head[1].split("'", 1)[0]
    tail = message.rsplit(": ", 1)
    return tail[1].strip() if len(tail) == 2 and tail[1].strip() else None


def _ros_sections(argv: Sequence[str]) -> list[list[str]]:
    """The ``--ros-args ... [--]`` sections of ``argv``, each a list of tokens."""
    sections: list[list[str]] = []
    current: list[str] | None = None
    for arg in list(argv)[1:]:
        if arg == "--ros-args":
            current = []
            sections.append(current)
        elif current is not None and arg == "--":
            current = None
        elif current is not None:
            current.append(arg)
    return sections


def _parameter_overrides(argv: Sequence[str]) -> list[tuple[str, str]]:
    """(argument as written, its flag's value) of every ``-p`` and ``--params-file``."""
    found = []
    for tokens in _ros_sections(argv):
        for flag, value in itertools.pairwise(tokens):
            if flag in ("-p", "--param", "--params-file"):
                found.append((f"{flag} {value}", value))
    return found


def _override_name(text: str) -> str:
    """The parameter name of ``-p [node:]name:=value``."""
    return text.split(":=", 1)[0].split(":", 1)[-1]


def override_source(argv: Sequence[str], parameter: str) -> str | None:
    """The last ``-p`` or ``--params-file`` argument of ``argv`` that sets ``parameter``
    (later ones win, as rcl applies them), as written, e.g. ``-p gain:=20.0``."""
    source = None
    for written, value in _parameter_overrides(argv):
        if written.startswith("--params-file"):
            if parameter in _file_parameters(value):
                source = written
        elif _override_name(value) == parameter:
            source = written
    return source


def _file_parameters(path: str) -> set[str]:
    """Every parameter name a parameter file sets, for any node (empty if unreadable)."""
    import yaml

    from heli_contract.bounded_yaml import load_yaml, read_yaml_file

    try:
        doc = load_yaml(read_yaml_file(path))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return set()
    names: set[str] = set()

    def flatten(prefix: str, mapping: dict) -> None:
        for key, value in mapping.items():
            name = f"{prefix}.{key}" if prefix else str(key)
            if isinstance(value, dict):
                flatten(name, value)
            else:
                names.add(name)

    def walk(mapping: Any) -> None:
        if not isinstance(mapping, dict):
            return
        for key, body in mapping.items():
            if key == "ros__parameters" and isinstance(body, dict):
                flatten("", body)
            else:
                walk(body)

    walk(doc)
    return names


def _warn_unused_overrides(prog: str, argv: Sequence[str], nodes: Sequence[Any],
                           factories: Sequence[NodeFactory]) -> None:
    """One warning line per ``-p NAME:=...`` that no node of the process declared (rcl
    ignores those silently; a typo should not go unnoticed)."""
    known = {spec.name for f in factories for spec in getattr(f, "PARAMETERS", ())}
    for written, value in _parameter_overrides(argv):
        if written.startswith("--params-file"):
            continue
        name = _override_name(value)
        if any(node.has_parameter(name) for node in nodes):
            continue
        close = difflib.get_close_matches(name, sorted(known | {"use_sim_time"}), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        print_error(prog, one_line(f"warning: {written}: no node here declares a parameter "
                                   f"'{name}', so it is ignored{hint}"))
