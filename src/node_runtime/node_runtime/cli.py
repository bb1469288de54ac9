"""``ros2z``: the ros2cli verbs this project needs, for machines without ROS 2.

It speaks rmw_zenoh's protocol directly (so it sees rclpy nodes on ``rmw_zenoh_cpp`` and
embedded-runtime nodes alike)::

    ros2z node list [-a]
    ros2z topic list [-t]
    ros2z topic echo TOPIC [TYPE] [--once] [--count N]
    ros2z topic hz TOPIC [--window N] [--duration SEC]
    ros2z param list [NODE]
    ros2z param get NODE NAME
    ros2z param set NODE NAME VALUE      # prints the reason and exits 1 when refused
    ros2z param dump NODE
    ros2z service list [-t]
    ros2z run [--prefix CMD] PACKAGE EXECUTABLE [ARGS...]   # as `ros2 run`

The graph comes from liveliness tokens (``@ros2_lv/<domain>/**``), parameters from the
nodes' ``~/get_parameters``-style services. ``ROS_DOMAIN_ID`` and
``ZENOH_SESSION_CONFIG_URI`` apply as for nodes. Output follows ros2cli's wording. Every
error is one line on stderr naming the argument, what was expected and the fix where there
is one; the exit status is 1 (2 for a malformed command line). ``run`` needs no Zenoh
session (:mod:`node_runtime.executables`).
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import statistics
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import yaml

from .error_lines import OneLineArgumentParser, one_line, zenoh_error_text

__all__ = ["main", "message_to_ordereddict"]

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


def _fail(text: str) -> int:
    print(one_line(text), file=sys.stderr)
    return EXIT_FAIL


# -- argument types: a bad value is refused by argparse, naming the argument --------------

def _positive(convert: Callable[[str], Any], what: str) -> Callable[[str], Any]:
    """An argparse type: ``convert(text)``, refused unless a finite number > 0."""
    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not value > 0 or math.isinf(value):
            raise argparse.ArgumentTypeError(f"expected a positive {what}, got {text!r}")
        return value

    return parse


_positive_float = _positive(float, "number of seconds")
_positive_int = _positive(int, "whole number")


def _topic_name(text: str) -> str:
    """A topic or service name as given on the command line, made absolute and checked."""
    from .embedded.names import expand_topic_name

    if "~" in text or "{" in text:
        raise argparse.ArgumentTypeError(f"{text!r}: give the full name (no '~' or "
                                         "substitutions), e.g. /chatter")
    try:
        return expand_topic_name(text, "ros2z", "/")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _node_name(text: str) -> str:
    """A node's fully qualified name (a leading '/' is added), checked."""
    from .embedded.names import validate_namespace, validate_node_name

    fqn = _node_fqn(text)
    namespace, _, name = fqn.rpartition("/")
    try:
        validate_node_name(name)
        validate_namespace(namespace or "/")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc}; e.g. /talker or /robots/talker") from None
    return fqn


def _node_fqn(text: str) -> str:
    return text if text.startswith("/") else "/" + text


def _hidden(name: str) -> bool:
    return any(part.startswith("_") for part in name.split("/") if part)


# ---------------------------------------------------------------------------------------
# session and graph
# ---------------------------------------------------------------------------------------

class _Cli:
    """A hidden node in its own context: the CLI's presence on the graph."""

    def __init__(self) -> None:
        from .embedded import Context, Node

        self.context = Context()
        self.context.init(["ros2z"], install_signal_handlers=False)
        self.node = Node(f"_ros2z_{os.getpid()}", context=self.context,
                         start_parameter_services=False, use_global_arguments=False,
                         enable_rosout=False)

    def close(self) -> None:
        self.context.try_shutdown()

    def snapshot(self, wait: float) -> list[Any]:
        """Tokens now in the graph: a liveliness query, then what the cache saw."""
        import zenoh

        from .embedded.liveliness import Token, subscription_keyexpr

        done = threading.Event()
        found: dict[str, Any] = {}

        def on_reply(reply: Any) -> None:
            if reply.ok is not None:
                key = str(reply.ok.key_expr)
                try:
                    found[key] = Token.parse(key)
                except ValueError:
                    pass

        self.context.session.liveliness().get(
            subscription_keyexpr(self.context.domain_id),
            zenoh.handlers.Callback(on_reply, done.set, indirect=False), timeout=wait)
        done.wait(wait + 0.5)
        for token in self.context.graph.tokens():
            found.setdefault(token.keyexpr, token)
        own = self.node.get_fully_qualified_name()
        return [t for t in found.values() if t.node_fqn != own]

    def call(self, node: str, service: str, type_name: str, request: Any,
             timeout: float) -> Any:
        from .embedded.messages import get_service

        srv = get_service(type_name)
        client = self.node.create_client(srv, f"{node}/{service}")
        try:
            if not client.wait_for_service(timeout):
                raise LookupError(f"Node not found or not offering {service}: {node} (no "
                                  f"reply within {timeout:g} s; `ros2z node list` shows the "
                                  "nodes, --timeout SEC waits longer)")
            return client.call(request, timeout_sec=timeout)
        finally:
            client.destroy()


# ---------------------------------------------------------------------------------------
# node / service / topic list
# ---------------------------------------------------------------------------------------

def cmd_node_list(cli: _Cli, args: argparse.Namespace) -> int:
    from .embedded.liveliness import EntityKind

    names = sorted({t.node_fqn for t in cli.snapshot(args.timeout) if t.kind is EntityKind.NODE})
    if not args.all:
        names = [n for n in names if not _hidden(n)]
    if args.count_nodes:
        print(len(names))
        return EXIT_OK
    for name in names:
        print(name)
    return EXIT_OK


def cmd_topic_list(cli: _Cli, args: argparse.Namespace) -> int:
    from .embedded.liveliness import EntityKind, names_and_types

    topics = names_and_types(cli.snapshot(args.timeout),
                              (EntityKind.PUBLISHER, EntityKind.SUBSCRIPTION))
    for name in sorted(topics):
        if _hidden(name) and not args.include_hidden_topics:
            continue
        print(f"{name} [{', '.join(sorted(topics[name]))}]" if args.show_types else name)
    return EXIT_OK


def cmd_service_list(cli: _Cli, args: argparse.Namespace) -> int:
    from .embedded.liveliness import EntityKind, names_and_types

    services = names_and_types(cli.snapshot(args.timeout), (EntityKind.SERVICE,))
    for name in sorted(services):
        if _hidden(name) and not args.include_hidden_services:
            continue
        print(f"{name} [{', '.join(sorted(services[name]))}]" if args.show_types else name)
    return EXIT_OK


# ---------------------------------------------------------------------------------------
# topic echo / hz
# ---------------------------------------------------------------------------------------

def message_to_ordereddict(msg: Any) -> Any:
    """Plain Python (dicts in field order, lists, scalars) of a message, for YAML."""
    import array

    import numpy as np

    from .embedded.messages import Message

    if isinstance(msg, Message):
        return {f.name: message_to_ordereddict(getattr(msg, "_" + f.name))
                for f in msg.__msgfields__}
    if isinstance(msg, (list, tuple)):
        return [message_to_ordereddict(v) for v in msg]
    if isinstance(msg, array.array):
        return msg.tolist()
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, bytes):
        return list(msg) if len(msg) != 1 else msg[0]
    return msg


def _resolve_topic(cli: _Cli, topic: str, timeout: float) -> list[Any]:
    from .embedded.liveliness import EntityKind

    deadline = time.monotonic() + timeout
    while True:
        pubs = [t for t in cli.snapshot(min(0.5, timeout))
                if t.kind is EntityKind.PUBLISHER and t.topic == topic]
        if pubs or time.monotonic() >= deadline:
            return pubs
        time.sleep(0.1)


def cmd_topic_echo(cli: _Cli, args: argparse.Namespace) -> int:
    from .embedded.liveliness import EntityKind, names_and_types
    from .embedded.messages import get_message
    from .embedded.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    topic = args.topic_name
    pubs = _resolve_topic(cli, topic, args.timeout)
    type_name = args.message_type
    if type_name is None:
        types = names_and_types(pubs, (EntityKind.PUBLISHER,)).get(topic, set())
        if len(types) != 1:
            why = f"publishers disagree: {sorted(types)}" if types else \
                f"no publisher seen within {args.timeout:g} s"
            return _fail(f"Could not determine the type for the passed topic {topic} ({why}); "
                         f"pass it explicitly, e.g. ros2z topic echo {topic} "
                         "std_msgs/msg/String")
        type_name = types.pop()
    try:
        msg_type = get_message(type_name)
    except (LookupError, ValueError) as exc:
        return _fail(f"The message type '{type_name}' is invalid: {exc}")
    profiles = [t.qos_profile for t in pubs]
    durability = DurabilityPolicy.TRANSIENT_LOCAL if profiles and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles) \
        else DurabilityPolicy.VOLATILE
    reliability = ReliabilityPolicy.BEST_EFFORT if any(
        p.reliability == ReliabilityPolicy.BEST_EFFORT for p in profiles) \
        else ReliabilityPolicy.RELIABLE
    if args.qos_durability:
        durability = DurabilityPolicy[args.qos_durability.upper()]
    if args.qos_reliability:
        reliability = ReliabilityPolicy[args.qos_reliability.upper()]
    qos = QoSProfile(depth=args.qos_depth, durability=durability, reliability=reliability)
    wanted = 1 if args.once else args.count
    printed = [0]

    closed = [False]

    def on_msg(msg: Any) -> None:
        try:
            if args.raw:
                print(msg.hex() if isinstance(msg, bytes) else msg)
            else:
                sys.stdout.write(yaml.safe_dump(message_to_ordereddict(msg),
                                                default_flow_style=False, sort_keys=False))
            print("---", flush=True)
        except BrokenPipeError:  # the reader went away (`ros2z topic echo ... | head`)
            _detach_stdout()
            closed[0] = True
            return
        printed[0] += 1

    from .embedded import SingleThreadedExecutor

    cli.node.create_subscription(msg_type, topic, on_msg, qos, raw=args.raw)
    executor = SingleThreadedExecutor(context=cli.context)
    executor.add_node(cli.node)
    try:
        while not closed[0] and (wanted is None or printed[0] < wanted):
            executor.spin_once(timeout_sec=0.2)
    except KeyboardInterrupt:
        pass
    return EXIT_OK


def cmd_topic_hz(cli: _Cli, args: argparse.Namespace) -> int:
    import zenoh

    from .embedded.keyexpr import strip_slashes

    topic = args.topic_name
    key = f"{cli.context.domain_id}/{strip_slashes(topic)}/*/*"
    stamps: deque[float] = deque(maxlen=args.window + 1)
    lock = threading.Lock()
    total = [0]

    def on_sample(_sample: Any) -> None:
        with lock:
            stamps.append(time.monotonic())
            total[0] += 1

    sub = cli.context.session.declare_subscriber(
        key, zenoh.handlers.Callback(on_sample, indirect=False))
    start = time.monotonic()
    last_report = start
    try:
        while args.duration is None or time.monotonic() - start < args.duration:
            time.sleep(0.05)
            if time.monotonic() - last_report < 1.0:
                continue
            last_report = time.monotonic()
            _report_rate(stamps, lock)
    except KeyboardInterrupt:
        pass
    finally:
        sub.undeclare()
    if args.duration is not None and time.monotonic() - last_report > 0.5:
        _report_rate(stamps, lock)
    if not total[0]:
        return _fail(f"No message on {topic} within {time.monotonic() - start:.1f} s "
                     "(`ros2z topic list` shows the topics)")
    return EXIT_OK


def _report_rate(stamps: deque[float], lock: threading.Lock) -> None:
    with lock:
        times = list(stamps)
    if len(times) < 2:
        print("no new messages", flush=True)
        return
    deltas = [b - a for a, b in itertools.pairwise(times)]
    mean = sum(deltas) / len(deltas)
    std = statistics.pstdev(deltas) if len(deltas) > 1 else 0.0
    rate = 1.0 / mean if mean > 0 else math.inf
    print(f"average rate: {rate:.3f}\n\tmin: {min(deltas):.3f}s max: {max(deltas):.3f}s "
          f"std dev: {std:.5f}s window: {len(deltas)}", flush=True)


# ---------------------------------------------------------------------------------------
# param
# ---------------------------------------------------------------------------------------

_TYPE_WORDS = {1: ("Boolean value is", "bool_value"), 2: ("Integer value is", "integer_value"),
               3: ("Double value is", "double_value"), 4: ("String value is", "string_value"),
               5: ("Byte values are", "byte_array_value"),
               6: ("Boolean values are", "bool_array_value"),
               7: ("Integer values are", "integer_array_value"),
               8: ("Double values are", "double_array_value"),
               9: ("String values are", "string_array_value")}


def _node_services(cli: _Cli, timeout: float) -> list[str]:
    from .embedded.liveliness import EntityKind

    return sorted({t.topic[: -len("/list_parameters")] for t in cli.snapshot(timeout)
                   if t.kind is EntityKind.SERVICE and t.topic.endswith("/list_parameters")})


def _list_names(cli: _Cli, node: str, prefixes: list[str], timeout: float) -> list[str]:
    from .embedded.messages import get_service

    srv = get_service("rcl_interfaces/srv/ListParameters")
    response = cli.call(node, "list_parameters", "rcl_interfaces/srv/ListParameters",
                        srv.Request(prefixes=prefixes, depth=0), timeout)
    return sorted(response.result.names)


def cmd_param_list(cli: _Cli, args: argparse.Namespace) -> int:
    nodes = [args.node_name] if args.node_name else \
        [n for n in _node_services(cli, args.timeout) if not _hidden(n)]
    status = EXIT_OK
    for node in nodes:
        try:
            names = _list_names(cli, node, args.param_prefixes or [], args.timeout)
        except (LookupError, TimeoutError, RuntimeError) as exc:
            status = _fail(str(exc))
            continue
        if not args.node_name:
            print(f"{node}:")
        for name in names:
            print(f"  {name}")
    return status


def _get_values(cli: _Cli, node: str, names: list[str], timeout: float) -> list[Any]:
    from .embedded.messages import get_service

    srv = get_service("rcl_interfaces/srv/GetParameters")
    return list(cli.call(node, "get_parameters", "rcl_interfaces/srv/GetParameters",
                         srv.Request(names=names), timeout).values)


def cmd_param_get(cli: _Cli, args: argparse.Namespace) -> int:
    from .embedded.parameters import parameter_value_to_python
    from .embedded_binding import ParameterType

    node = args.node_name
    try:
        values = _get_values(cli, node, [args.parameter_name], args.timeout)
    except (LookupError, TimeoutError, RuntimeError) as exc:
        return _fail(str(exc))
    if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
        return _fail("Parameter not set.")
    value = values[0]
    python = parameter_value_to_python(value)
    if value.type == ParameterType.PARAMETER_BYTE_ARRAY:
        python = [b[0] for b in python]
    if args.hide_type:
        print(python)
    else:
        print(f"{_TYPE_WORDS[value.type][0]}: {python}")
    return EXIT_OK


def cmd_param_set(cli: _Cli, args: argparse.Namespace) -> int:
    from .embedded.messages import get_service
    from .embedded.parameters import Parameter, value_from_yaml

    node = args.node_name
    value = value_from_yaml(args.value)
    try:
        parameter = Parameter(args.parameter_name, value=value)
    except (TypeError, ValueError) as exc:
        return _fail(f"Set parameter failed: {exc}")
    srv = get_service("rcl_interfaces/srv/SetParameters")
    try:
        response = cli.call(node, "set_parameters", "rcl_interfaces/srv/SetParameters",
                            srv.Request(parameters=[parameter.to_parameter_msg()]),
                            args.timeout)
    except (LookupError, TimeoutError, RuntimeError) as exc:
        return _fail(str(exc))
    result = response.results[0]
    if result.successful:
        print("Set parameter successful" + (f": {result.reason}" if result.reason else ""))
        return EXIT_OK
    return _fail("Set parameter failed" + (f": {result.reason}" if result.reason else ""))


def cmd_param_dump(cli: _Cli, args: argparse.Namespace) -> int:
    from .embedded.parameters import parameter_value_to_python
    from .embedded_binding import ParameterType

    node = args.node_name
    if args.output_dir and not os.path.isdir(args.output_dir):
        return _fail(f"--output-dir {args.output_dir}: no such directory (create it first)")
    try:
        names = _list_names(cli, node, [], args.timeout)
        values = _get_values(cli, node, names, args.timeout) if names else []
    except (LookupError, TimeoutError, RuntimeError) as exc:
        return _fail(str(exc))
    params: dict[str, Any] = {}
    for name, value in zip(names, values, strict=False):
        python = parameter_value_to_python(value)
        if value.type == ParameterType.PARAMETER_BYTE_ARRAY:
            python = [b[0] for b in python]
        level = params
        *parents, leaf = name.split(".")
        for p in parents:
            level = level.setdefault(p, {})
        level[leaf] = python
    text = yaml.safe_dump({node: {"ros__parameters": params}}, default_flow_style=False,
                          sort_keys=True)
    if args.output_dir:
        path = os.path.join(args.output_dir, node.strip("/").replace("/", "__") + ".yaml")
        from heli_contract.atomic_files import write_text_atomically

        try:
            write_text_atomically(path, text)
        except OSError as exc:
            return _fail(f"--output-dir {args.output_dir}: cannot write {path}: "
                         f"{exc.strerror or exc}")
        print(f"Saving to:  {path}")
    else:
        sys.stdout.write(text)
    return EXIT_OK


# ---------------------------------------------------------------------------------------
# argument parsing
# ---------------------------------------------------------------------------------------

def _parser() -> argparse.ArgumentParser:
    parser = OneLineArgumentParser(
        prog="ros2z", description="ros2cli's node/topic/param/service/run verbs over "
        "rmw_zenoh, without ROS 2")
    parser.add_argument("--timeout", type=_positive_float, default=3.0, metavar="SEC",
                        help="seconds to wait for discovery and service replies (default 3)")
    groups = parser.add_subparsers(dest="command", required=True)

    node = groups.add_parser("node", help="nodes").add_subparsers(dest="verb", required=True)
    p = node.add_parser("list", help="list nodes")
    p.add_argument("-a", "--all", action="store_true", help="include hidden nodes")
    p.add_argument("-c", "--count-nodes", action="store_true", help="only print the count")
    p.set_defaults(func=cmd_node_list)

    topic = groups.add_parser("topic", help="topics").add_subparsers(dest="verb",
                                                                      required=True)
    p = topic.add_parser("list", help="list topics")
    p.add_argument("-t", "--show-types", action="store_true")
    p.add_argument("--include-hidden-topics", action="store_true")
    p.set_defaults(func=cmd_topic_list)
    p = topic.add_parser("echo", help="print messages of a topic")
    p.add_argument("topic_name", type=_topic_name)
    p.add_argument("message_type", nargs="?", help="e.g. std_msgs/msg/String")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--count", type=_positive_int, default=None, metavar="N",
                   help="print N messages and exit")
    p.add_argument("--raw", action="store_true", help="print the CDR bytes as hex")
    p.add_argument("--qos-depth", type=_positive_int, default=10, metavar="N")
    p.add_argument("--qos-reliability", choices=["reliable", "best_effort"])
    p.add_argument("--qos-durability", choices=["volatile", "transient_local"])
    p.set_defaults(func=cmd_topic_echo)
    p = topic.add_parser("hz", help="print the rate of a topic")
    p.add_argument("topic_name", type=_topic_name)
    p.add_argument("--window", "-w", type=_positive_int, default=10000, metavar="N")
    p.add_argument("--duration", type=_positive_float, default=None, metavar="SEC",
                   help="stop after this many seconds (default: until Ctrl-C)")
    p.set_defaults(func=cmd_topic_hz)

    param = groups.add_parser("param", help="parameters").add_subparsers(dest="verb",
                                                                          required=True)
    p = param.add_parser("list", help="list parameter names")
    p.add_argument("node_name", nargs="?", type=_node_name)
    p.add_argument("--param-prefixes", nargs="*")
    p.set_defaults(func=cmd_param_list)
    p = param.add_parser("get", help="get a parameter")
    p.add_argument("node_name", type=_node_name)
    p.add_argument("parameter_name")
    p.add_argument("--hide-type", action="store_true")
    p.set_defaults(func=cmd_param_get)
    p = param.add_parser("set", help="set a parameter")
    p.add_argument("node_name", type=_node_name)
    p.add_argument("parameter_name")
    p.add_argument("value", help="YAML value: 1, 0.5, true, hello, [1, 2]")
    p.set_defaults(func=cmd_param_set)
    p = param.add_parser("dump", help="print a node's parameters as a parameter file")
    p.add_argument("node_name", type=_node_name)
    p.add_argument("--output-dir")
    p.set_defaults(func=cmd_param_dump)

    service = groups.add_parser("service", help="services").add_subparsers(dest="verb",
                                                                            required=True)
    p = service.add_parser("list", help="list services")
    p.add_argument("-t", "--show-types", action="store_true")
    p.add_argument("--include-hidden-services", action="store_true")
    p.set_defaults(func=cmd_service_list)

    # Parsed by node_runtime.executables (main() hands it over before argparse sees it);
    # listed here for `ros2z --help`.
    groups.add_parser("run", help="run an executable of a package, as `ros2 run` "
                      "(see ros2z run --help)", add_help=False)
    return parser


def _run_verb(argv: list[str]) -> list[str] | None:
    """What follows ``run`` when ``argv`` is a ``run`` command (global options before it
    allowed), else None."""
    i = 0
    while i < len(argv) and argv[i].startswith("--timeout"):
        i += 1 if "=" in argv[i] else 2
    return argv[i + 1:] if i < len(argv) and argv[i] == "run" else None


def _detach_stdout() -> None:
    """Point stdout at /dev/null once its reader has gone, so that the interpreter's
    final flush does not raise again (Python docs, "Note on SIGPIPE")."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    run_args = _run_verb(argv)
    if run_args is not None:
        from .executables import main as run_main

        return run_main(run_args)
    args = _parser().parse_args(argv)
    os.environ.setdefault("ZENOH_ROUTER_CHECK_ATTEMPTS", "1")
    try:
        cli = _Cli()
    except Exception as exc:
        return _fail(f"ros2z: cannot open a Zenoh session: {zenoh_error_text(exc)}")
    try:
        return int(args.func(cli, args))
    except KeyboardInterrupt:
        return EXIT_OK
    except BrokenPipeError:  # e.g. `ros2z topic list | head`
        _detach_stdout()
        return EXIT_OK
    except (LookupError, ValueError, OSError, TimeoutError, RuntimeError) as exc:
        command = " ".join(str(getattr(args, k)) for k in ("command", "verb")
                           if getattr(args, k, None))
        return _fail(f"ros2z {command}: {type(exc).__name__}: {zenoh_error_text(exc)}")
    finally:
        cli.close()


if __name__ == "__main__":
    sys.exit(main())
