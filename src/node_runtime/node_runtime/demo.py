"""Tiny nodes for users and tests, written the rclpy way against the seam (they run on
rclpy too). ``ros2 run node_runtime <name>`` or the console scripts of the same names:

* ``talker`` / ``listener``: std_msgs/String on ``chatter`` (``period`` parameter);
  ``talker_listener`` runs both in one process (composition, :func:`node_runtime.run_nodes`).
* ``latched_talker``: one transient-local message on ``latched`` (``data`` parameter).
* ``param_demo``: parameters with descriptors (ranges, read-only) and an on-set callback
  that refuses unknown ``mode`` values with a reason.
* ``sim_clock``: publishes ``clock`` (rosgraph_msgs/Clock) in steps of ``step`` s every
  ``period`` s of wall time, ``count`` times (-1: forever), starting once
  ``wait_for_subscribers`` subscribers are matched.
* ``sim_timer``: a timer of ``period`` s on the node clock; run with
  ``-p use_sim_time:=true`` it ticks on the ``clock`` topic's time.
* ``add_two_ints_server``: example_interfaces/srv/AddTwoInts on ``add_two_ints``.

Each ``main`` is :func:`node_runtime.run_node`; each class lists its parameters in
``PARAMETERS`` (:mod:`node_runtime.parameter_table`), which ``--help`` prints.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import node_runtime as rt
from node_runtime.msg import Clock, String

from .parameter_table import ParameterSpec, declare_parameter_table

__all__ = ["MAINS", "add_two_ints_main", "latched_talker_main", "listener_main",
           "param_demo_main", "sim_clock_main", "sim_timer_main", "talker_listener_main",
           "talker_main"]


class Talker(rt.Node):
    """Publishes 'Hello World: N' (std_msgs/String) on chatter every `period` seconds."""

    NODE_NAME = "talker"
    PARAMETERS = (ParameterSpec("period", 0.5, "publishing period, s", range=(0.001, 10.0)),)

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.count = 0
        period = declare_parameter_table(self, self.PARAMETERS)["period"]
        self.pub = self.create_publisher(String, "chatter", 10)
        self.timer = self.create_timer(period, self.tick)

    def tick(self) -> None:
        msg = String()
        msg.data = f"Hello World: {self.count}"
        self.pub.publish(msg)
        self.get_logger().info(f"Publishing: '{msg.data}'")
        self.count += 1


class Listener(rt.Node):
    """Logs every std_msgs/String it hears on chatter."""

    NODE_NAME = "listener"
    PARAMETERS: tuple[ParameterSpec, ...] = ()

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.sub = self.create_subscription(String, "chatter", self.on_msg, 10)

    def on_msg(self, msg: Any) -> None:
        self.get_logger().info(f"I heard: [{msg.data}]")


class LatchedTalker(rt.Node):
    """Publishes `data` once on latched (std_msgs/String, transient local, depth 1): late
    subscribers still get it."""

    NODE_NAME = "latched_talker"
    PARAMETERS = (ParameterSpec("data", "latched hello", "the one message's text"),)

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        data = declare_parameter_table(self, self.PARAMETERS)["data"]
        qos = rt.QoSProfile(depth=1, durability=rt.DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = self.create_publisher(String, "latched", qos)
        msg = String()
        msg.data = data
        self.pub.publish(msg)
        self.get_logger().info(f"Published once (transient local): '{data}'")


class ParamDemo(rt.Node):
    """Parameters with descriptors (ranges, read-only) and an on-set callback that refuses
    a `mode` other than solidary or selfish with a reason."""

    NODE_NAME = "param_demo"
    MODES = ("solidary", "selfish")
    PARAMETERS = (
        ParameterSpec("gain", 1.0, "loop gain", range=(0.0, 10.0)),
        ParameterSpec("horizon", 10, "prediction horizon, samples", range=(1, 100, 1)),
        ParameterSpec("mode", "solidary", "solidary or selfish"),
        ParameterSpec("frozen", "fixed", "read-only", read_only=True),
    )

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        declare_parameter_table(self, self.PARAMETERS)
        self.add_on_set_parameters_callback(self.on_set)

    def on_set(self, params: list[Any]) -> Any:
        for p in params:
            if p.name == "mode" and p.value not in self.MODES:
                return rt.SetParametersResult(
                    successful=False,
                    reason=f"mode must be one of {', '.join(self.MODES)}, got {p.value!r}")
        for p in params:
            self.get_logger().info(f"parameter {p.name} := {p.value!r}")
        return rt.SetParametersResult(successful=True, reason="")


class SimClock(rt.Node):
    """Publishes clock (rosgraph_msgs/Clock) in steps of `step` s every `period` s of wall
    time, `count` times (-1: forever), once `wait_for_subscribers` subscribers match."""

    NODE_NAME = "sim_clock"
    PARAMETERS = (
        ParameterSpec("step", 0.01, "s of sim time per clock message"),
        ParameterSpec("period", 0.01, "s of wall time between clock messages"),
        ParameterSpec("count", -1, "clock messages to send, -1 = forever"),
        ParameterSpec("start", 0.0, "s, sim time before the first step"),
        ParameterSpec("wait_for_subscribers", 0, "hold time still until this many "
                      "subscribers match"),
    )

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        values = declare_parameter_table(self, self.PARAMETERS)
        self.step_ns = round(values["step"] * 1e9)
        self.remaining = values["count"]
        self.now_ns = round(values["start"] * 1e9)
        self.wait_for = values["wait_for_subscribers"]
        self.pub = self.create_publisher(Clock, "clock", 10)
        self.timer = self.create_timer(values["period"], self.tick,
                                       clock=rt.Clock(clock_type=rt.ClockType.STEADY_TIME))

    def tick(self) -> None:
        if self.remaining == 0:
            self.timer.cancel()
            return
        if self.pub.get_subscription_count() < self.wait_for:
            return  # hold time still until the expected subscribers are there
        self.now_ns += self.step_ns
        msg = Clock()
        msg.clock = rt.Time(nanoseconds=self.now_ns).to_msg()
        self.pub.publish(msg)
        if self.remaining > 0:
            self.remaining -= 1


class SimTimer(rt.Node):
    """A timer of `period` s on the node clock: with -p use_sim_time:=true it ticks on the
    clock topic's time."""

    NODE_NAME = "sim_timer"
    PARAMETERS = (ParameterSpec("period", 0.1, "s of node-clock time between ticks"),)

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        period = declare_parameter_table(self, self.PARAMETERS)["period"]
        self.ticks = 0
        self.timer = self.create_timer(period, self.tick)

    def tick(self) -> None:
        self.ticks += 1
        now = self.get_clock().now().nanoseconds
        self.get_logger().info(f"tick {self.ticks} at t={now} ns")


class AddTwoIntsServer(rt.Node):
    """Serves example_interfaces/srv/AddTwoInts on add_two_ints."""

    NODE_NAME = "add_two_ints_server"
    PARAMETERS: tuple[ParameterSpec, ...] = ()

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        srv = rt.get_service("example_interfaces/srv/AddTwoInts")
        self.srv = self.create_service(srv, "add_two_ints", self.add)

    def add(self, request: Any, response: Any) -> Any:
        response.sum = request.a + request.b
        self.get_logger().info(f"Incoming request a: {request.a} b: {request.b}")
        return response


def talker_main(args: list[str] | None = None) -> int:
    return rt.run_node(Talker, args)


def listener_main(args: list[str] | None = None) -> int:
    return rt.run_node(Listener, args)


def talker_listener_main(args: list[str] | None = None) -> int:
    return rt.run_nodes([Talker, Listener], args, description=(
        "The talker and the listener composed in one process, on one executor."))


def latched_talker_main(args: list[str] | None = None) -> int:
    return rt.run_node(LatchedTalker, args)


def param_demo_main(args: list[str] | None = None) -> int:
    return rt.run_node(ParamDemo, args)


def sim_clock_main(args: list[str] | None = None) -> int:
    return rt.run_node(SimClock, args)


def sim_timer_main(args: list[str] | None = None) -> int:
    return rt.run_node(SimTimer, args)


def add_two_ints_main(args: list[str] | None = None) -> int:
    return rt.run_node(AddTwoIntsServer, args)


MAINS: dict[str, Callable[[list[str] | None], int]] = {
    "talker": talker_main, "listener": listener_main, "talker_listener": talker_listener_main,
    "latched_talker": latched_talker_main, "param_demo": param_demo_main,
    "sim_clock": sim_clock_main, "sim_timer": sim_timer_main,
    "add_two_ints_server": add_two_ints_main,
}

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in MAINS:
        print(f"python -m node_runtime.demo: error: expected a demo node name as the first "
              f"argument, one of {', '.join(MAINS)} (then [--ros-args ...])", file=sys.stderr)
        sys.exit(2)
    sys.argv[0] = sys.argv.pop(1)  # the node's executable name, as `ros2 run` gives it
    sys.exit(MAINS[sys.argv[0]](None))
