"""Parameters (descriptors, callbacks, events), the ROS command line, names and remaps."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from node_runtime.embedded import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    Node,
    Parameter,
    ParameterAlreadyDeclaredException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
    SingleThreadedExecutor,
)
from node_runtime.embedded.args import RosArgsError, parse_ros_args, remove_ros_args
from node_runtime.embedded.exceptions import InvalidNodeNameException, InvalidTopicNameException
from node_runtime.embedded.messages import get_message
from node_runtime.embedded.names import expand_topic_name
from node_runtime.embedded.parameters import (
    ParameterFileError,
    check_descriptor,
    load_parameter_file,
    match_node_key,
    value_from_yaml,
)

Descriptor = get_message("rcl_interfaces/msg/ParameterDescriptor")
FloatRange = get_message("rcl_interfaces/msg/FloatingPointRange")
IntRange = get_message("rcl_interfaces/msg/IntegerRange")
Result = get_message("rcl_interfaces/msg/SetParametersResult")


# -- pure checks ----------------------------------------------------------------------------

def test_type_inference_like_rclpy() -> None:
    T = Parameter.Type
    assert [Parameter("p", value=v).type_ for v in (True, 1, 1.0, "s", [1], [1.0], ["a"],
                                                   [True], None)] == \
        [T.BOOL, T.INTEGER, T.DOUBLE, T.STRING, T.INTEGER_ARRAY, T.DOUBLE_ARRAY,
         T.STRING_ARRAY, T.BOOL_ARRAY, T.NOT_SET]
    with pytest.raises(TypeError):
        Parameter("p", value=[1, "a"])
    with pytest.raises(ValueError, match="'p'"):
        Parameter("p", T.DOUBLE, 1)
    msg = Parameter("p", value=[1.0, 2.0]).to_parameter_msg()
    assert Parameter.from_parameter_msg(msg) == Parameter("p", value=[1.0, 2.0])


@pytest.mark.parametrize(("value", "ok"), [(0.0, True), (10.0, True), (5.5, True),
                                           (10.0 + 1e-12, True), (-0.1, False), (10.5, False),
                                           (float("nan"), False)])
def test_floating_point_range(value: float, ok: bool) -> None:
    desc = Descriptor(type=3, floating_point_range=[FloatRange(from_value=0.0, to_value=10.0)])
    reason = check_descriptor(Parameter("gain", value=value), desc)
    assert (reason is None) == ok
    if not ok:
        assert "gain" in reason


def test_integer_range_with_step_and_read_only_and_type() -> None:
    desc = Descriptor(type=2, integer_range=[IntRange(from_value=1, to_value=10, step=3)])
    assert check_descriptor(Parameter("h", value=4), desc) is None
    assert check_descriptor(Parameter("h", value=10), desc) is None   # the upper bound
    assert "step" in check_descriptor(Parameter("h", value=5), desc)
    assert "range" in check_descriptor(Parameter("h", value=11), desc)
    assert "type" in check_descriptor(Parameter("h", value=4.0), desc)
    ro = Descriptor(type=4, read_only=True)
    assert "read-only" in check_descriptor(Parameter("s", value="x"), ro)
    assert check_descriptor(Parameter("s", value="x"), ro, declaring=True) is None
    dyn = Descriptor(type=2, dynamic_typing=True)
    assert check_descriptor(Parameter("d", value="x"), dyn) is None


def test_yaml_values_are_typed_like_rcl() -> None:
    assert value_from_yaml("1") == 1 and isinstance(value_from_yaml("1"), int)
    assert value_from_yaml("1.0") == 1.0 and isinstance(value_from_yaml("1.0"), float)
    assert value_from_yaml("true") is True
    assert value_from_yaml("[1, 2]") == [1, 2]
    assert value_from_yaml("[1, 2.5]") == [1.0, 2.5]
    assert value_from_yaml("hello") == "hello"
    assert value_from_yaml("'3'") == "3"
    assert value_from_yaml("2024-01-01") == "2024-01-01"


@pytest.mark.parametrize(("key", "fqn", "hit"), [
    ("/**", "/a/b/talker", True), ("talker", "/talker", True), ("talker", "/ns/talker", False),
    ("/ns/talker", "/ns/talker", True), ("/**/talker", "/talker", True),
    ("/**/talker", "/a/b/talker", True), ("/ns/*", "/ns/talker", True),
    ("/ns/*", "/ns/a/talker", False), ("/ns/tal*", "/ns/talker", True),
])
def test_parameter_file_node_keys(key: str, fqn: str, hit: bool) -> None:
    assert match_node_key(key, fqn) is hit


def test_parameter_file_parsing(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(textwrap.dedent("""
        /**:
          ros__parameters:
            gain: 2.0
            limits: {low: -1.0, high: 1.0}
        robots:
          talker:
            ros__parameters:
              period: 0.25
    """))
    entries = load_parameter_file(path)
    assert entries == [("/**", {"gain": 2.0, "limits.low": -1.0, "limits.high": 1.0}),
                       ("robots/talker", {"period": 0.25})]
    assert match_node_key(entries[1][0], "/robots/talker")
    for text, problem in [("[1, 2]", "mapping"), ("n: 3", "ros__parameters"),
                          ("n: {ros__parameters: 3}", "mapping"), ("a: [", "YAML")]:
        path.write_text(text)
        with pytest.raises(ParameterFileError, match=problem):
            load_parameter_file(path)
    with pytest.raises(ParameterFileError, match="cannot read"):
        load_parameter_file(tmp_path / "missing.yaml")


@pytest.mark.parametrize("value", ["", "~", "[[1, 2]]", "[1, ~]", "[{a: 1}]", "[1, a]"])
def test_a_parameter_file_value_that_is_no_parameter_value_is_refused(
        tmp_path: Path, value: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(f"/talker:\n  ros__parameters:\n    ok: 1\n    gain: {value}\n")
    with pytest.raises(ParameterFileError, match=r"p\.yaml.*'gain'"):
        load_parameter_file(path)


# -- command line -----------------------------------------------------------------------------

def test_ros_args_parsing(tmp_path: Path) -> None:
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    a: 1\n    b: x\n")
    args = parse_ros_args(["prog", "--user", "--ros-args", "-p", "a:=2", "--params-file",
                           str(params), "-p", "talker:c:=[1.0, 2.0]", "-r", "__node:=renamed",
                           "-r", "__ns:=/robots", "-r", "chatter:=chat", "--log-level",
                           "debug", "--log-level", "talker:=error", "--", "--after"])
    assert args.unparsed == ["prog", "--user", "--after"]
    assert args.node_name("talker") == "renamed"
    assert args.namespace("talker", "/") == "/robots"
    # order of appearance: the file (a: 1) comes after -p a:=2, so it wins
    assert args.parameter_overrides("/robots/talker") == {"a": 1, "b": "x", "c": [1.0, 2.0]}
    assert args.parameter_overrides("/robots/other") == {"a": 1, "b": "x"}
    assert args.log_level("talker") == 40 and args.log_level("x") == 10
    assert remove_ros_args(["prog", "--ros-args", "-p", "a:=1"]) == ["prog"]


@pytest.mark.parametrize(("argv", "problem"), [
    (["--ros-args", "-p"], "needs a value"),
    (["--ros-args", "-p", "novalue"], "name:=value"),
    (["--ros-args", "--bogus"], "unknown ROS argument"),
    (["--ros-args", "--log-level", "loud"], "unknown level"),
    (["--ros-args", "-r", "chatter"], "from:=to"),
    (["--ros-args", "-p", "gain:=[[1, 2]]"], "gain:="),
    (["--ros-args", "-p", "gain:=[1, a]"], "gain:="),
])
def test_bad_ros_args_are_refused_with_the_reason(argv: list[str], problem: str) -> None:
    with pytest.raises(RosArgsError, match=problem):
        parse_ros_args(["prog", *argv])
    with pytest.raises(InvalidNodeNameException):
        parse_ros_args(["prog", "--ros-args", "-r", "__node:=9bad"])


@pytest.mark.parametrize(("name", "expanded"), [
    ("chatter", "/ns/chatter"), ("/chatter", "/chatter"), ("~/status", "/ns/node/status"),
    ("~", "/ns/node"), ("{node}/x", "/ns/node/x"),
])
def test_topic_name_expansion(name: str, expanded: str) -> None:
    assert expand_topic_name(name, "node", "/ns") == expanded


@pytest.mark.parametrize("bad", ["", "a//b", "a/", "1abc", "a b", "a/~b", "{x}"])
def test_invalid_topic_names(bad: str) -> None:
    with pytest.raises(InvalidTopicNameException):
        expand_topic_name(bad, "node", "/ns")


# -- a node's parameters -----------------------------------------------------------------------

def test_declare_set_refuse_and_events(context, spin) -> None:
    events = []
    watcher = Node("watcher", context=context, start_parameter_services=False)
    watcher.create_subscription(get_message("rcl_interfaces/msg/ParameterEvent"),
                                "/parameter_events", events.append, 100)
    node = Node("tuned", context=context, parameter_overrides=[Parameter("gain", value=3.0)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher)
    executor.add_node(node)

    gain = node.declare_parameter("gain", 1.0, Descriptor(
        floating_point_range=[FloatRange(from_value=0.0, to_value=10.0)]))
    assert gain.value == 3.0  # the override wins over the default
    calls = []

    def refuse_big(params):
        calls.append([p.name for p in params])
        if any(p.name == "gain" and p.value > 5.0 for p in params):
            return Result(successful=False, reason="gain above 5 is not allowed here")
        return Result(successful=True)

    node.add_on_set_parameters_callback(refuse_big)
    assert node.set_parameters([Parameter("gain", value=4.0)])[0].successful
    res = node.set_parameters([Parameter("gain", value=6.0)])[0]
    assert not res.successful and res.reason == "gain above 5 is not allowed here"
    res = node.set_parameters([Parameter("gain", value=11.0)])[0]
    assert not res.successful and "range" in res.reason   # descriptor before callbacks
    assert node.get_parameter("gain").value == 4.0
    assert calls == [["gain"], ["gain"]]

    node.declare_parameter("mode", "solidary")
    res = node.set_parameters_atomically([Parameter("gain", value=2.0),
                                          Parameter("mode", value=7)])
    assert not res.successful and "mode" in res.reason
    assert node.get_parameter("gain").value == 4.0  # nothing half-applied

    with pytest.raises(ParameterNotDeclaredException):
        node.get_parameter("nope")
    with pytest.raises(ParameterNotDeclaredException):
        node.set_parameters([Parameter("nope", value=1)])
    with pytest.raises(ParameterAlreadyDeclaredException):
        node.declare_parameter("gain", 1.0)
    with pytest.raises(InvalidParameterValueException, match="range"):
        node.declare_parameter("other", 20.0, Descriptor(
            floating_point_range=[FloatRange(from_value=0.0, to_value=10.0)]))
    assert not node.has_parameter("other")
    typed = node.declare_parameter("later", Parameter.Type.INTEGER)
    assert typed.type_ is Parameter.Type.NOT_SET
    with pytest.raises(ParameterUninitializedException):
        node.get_parameter("later")

    assert spin(executor, lambda: any(
        e.node == "/tuned" and [p.name for p in e.changed_parameters] == ["gain"]
        and e.changed_parameters[0].value.double_value == 4.0 for e in events), 3.0)
    assert any(e.node == "/tuned" and "use_sim_time" in [p.name for p in e.new_parameters]
               for e in events)


@pytest.mark.parametrize(("other", "refused"), [
    ("gain", "gain_max"),  # the refused name contains the other one
    ("range", "k"),        # the reason ("... out of range ...") contains the other name
])
def test_a_refused_declaration_names_the_refused_parameter(context, other: str,
                                                           refused: str) -> None:
    node = Node(f"declaring_{refused}", context=context, start_parameter_services=False)
    with pytest.raises(InvalidParameterValueException) as info:
        node.declare_parameters("", [
            (other, 1.0),
            (refused, 20.0, Descriptor(
                floating_point_range=[FloatRange(from_value=0.0, to_value=10.0)]))])
    assert other in info.value.reason   # so the reason's wording cannot tell them apart
    assert info.value.parameter == refused and info.value.value == 20.0
    assert not node.has_parameter(other) and not node.has_parameter(refused)


def test_a_declaration_refused_by_a_callback_names_the_declared_parameter(context) -> None:
    node = Node("declaring_by_callback", context=context, start_parameter_services=False)
    node.add_on_set_parameters_callback(
        lambda params: Result(successful=all(p.name != "mode" for p in params),
                              reason="mode is fixed"))
    with pytest.raises(InvalidParameterValueException) as info:
        node.declare_parameter("mode", "selfish")
    assert info.value.parameter == "mode" and info.value.value == "selfish"
    assert info.value.reason == "mode is fixed"
    with pytest.raises(InvalidParameterValueException) as info:
        node.declare_parameters("", [("gain", 1.0), ("mode", "selfish")])
    assert info.value.parameter == "gain"   # the callbacks judged the batch as a whole
    assert not node.has_parameter("gain") and not node.has_parameter("mode")


def test_override_of_the_wrong_type_is_refused(context) -> None:
    node = Node("typed", context=context, parameter_overrides=[Parameter("gain", value=1)])
    with pytest.raises(InvalidParameterTypeException, match="gain"):
        node.declare_parameter("gain", 0.5)
    assert not node.has_parameter("gain")


def test_parameter_services_list_describe_types(context, spin) -> None:
    from node_runtime.embedded.messages import get_service

    node = Node("served", context=context)
    node.declare_parameter("ctrl.gain", 1.0, Descriptor(description="loop gain"))
    node.declare_parameter("ctrl.inner.k", 2)
    client_node = Node("asker", context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(client_node)

    def call(srv_name, type_name, **fields):
        srv = get_service(f"rcl_interfaces/srv/{type_name}")
        cli = client_node.create_client(srv, f"/served/{srv_name}")
        assert cli.wait_for_service(3.0)
        future = cli.call_async(srv.Request(**fields))
        assert spin(executor, future.done, 3.0)
        return future.result()

    listing = call("list_parameters", "ListParameters")
    assert sorted(listing.result.names) == ["ctrl.gain", "ctrl.inner.k", "use_sim_time"]
    assert sorted(listing.result.prefixes) == ["ctrl", "ctrl.inner"]
    shallow = call("list_parameters", "ListParameters", prefixes=["ctrl"], depth=1)
    assert list(shallow.result.names) == ["ctrl.gain"]
    described = call("describe_parameters", "DescribeParameters", names=["ctrl.gain"])
    assert described.descriptors[0].description == "loop gain"
    types = call("get_parameter_types", "GetParameterTypes", names=["ctrl.gain",
                                                                    "ctrl.inner.k"])
    assert list(types.types) == [3, 2]
    missing = call("get_parameters", "GetParameters", names=["ctrl.gain", "nope"])
    assert list(missing.values) == []
    P = get_message("rcl_interfaces/msg/Parameter")
    V = get_message("rcl_interfaces/msg/ParameterValue")
    result = call("set_parameters", "SetParameters", parameters=[
        P(name="ctrl.gain", value=V(type=3, double_value=0.5)),
        P(name="nope", value=V(type=2, integer_value=1))]).results
    assert result[0].successful and not result[1].successful
    assert "not declared" in result[1].reason
    assert node.get_parameter("ctrl.gain").value == 0.5


def test_list_parameters_follows_rclpys_prefix_rule(context) -> None:
    node = Node("listed", context=context, start_parameter_services=False)
    for name in ("ctrl.gain", "ctrl.inner.k", "ctrl_extra"):
        node.declare_parameter(name, 1)

    def names(prefixes, depth):
        return list(node.list_parameters(prefixes, depth).names)

    # a prefix selects itself and the names below it ('ctrl.'), not 'ctrl_extra'
    assert names(["ctrl"], 0) == ["ctrl.gain", "ctrl.inner.k"]
    # each prefix with its own depth: 'ctrl.inner.k' is 1 level below 'ctrl.inner'
    assert names(["ctrl", "ctrl.inner"], 1) == ["ctrl.gain", "ctrl.inner.k"]
    assert names([], 1) == ["ctrl_extra", "use_sim_time"]


def test_parameter_types_and_listing_check_their_arguments(context) -> None:
    node = Node("typed_listing", context=context, start_parameter_services=False)
    node.declare_parameter("gain", 1.0)
    assert node.get_parameter_types(["gain", "use_sim_time"]) == [Parameter.Type.DOUBLE,
                                                                  Parameter.Type.BOOL]
    with pytest.raises(ParameterNotDeclaredException):
        node.get_parameter_types(["nope"])
    with pytest.raises(TypeError, match="prefixes"):
        node.list_parameters("gain", 0)
    with pytest.raises(TypeError, match="depth"):
        node.list_parameters([], 1.0)
    with pytest.raises(ValueError, match="depth"):
        node.list_parameters([], -1)


def test_the_shipped_demo_parameter_file_matches_the_demo_nodes(repo_root: Path) -> None:
    entries = dict(load_parameter_file(repo_root / "src/node_runtime/config/demo.yaml"))
    assert entries["/talker"] == {"period": 0.5}
    assert entries["/param_demo"] == {"gain": 1.0, "horizon": 10, "mode": "solidary"}
    assert set(entries["/sim_clock"]) == {"step", "period", "count", "start",
                                          "wait_for_subscribers"}
