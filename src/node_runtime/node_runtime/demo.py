"""Tiny nodes for users and tests, written the rclpy way against the seam (they run on
rclpy too). ``ros2 run node_runtime <name>`` or the console scripts of the same names:

* ``talker`` / ``listener``: std_msgs/String on ``chatter`` (``period`` parameter).
* ``latched_talker``: one transient-local message on ``latched`` (``data`` parameter).
* ``param_demo``: parameters with descriptors (ranges, read-only) and an on-set callback
  that refuses unknown ``mode`` values with a reason.
* ``sim_clock``: publishes ``clock`` (rosgraph_msgs/Clock) in steps of ``step`` s every
  ``period`` s of wall time, ``count`` times (-1: forever), starting once
  ``wait_for_subscribers`` subscribers are matched.
* ``sim_timer``: a timer of ``period`` s on the node clock; run with
  ``-p use_sim_time:=true`` it ticks on the ``clock`` topic's time.
* ``add_two_ints_server``: example_interfaces/srv/AddTwoInts on ``add_two_ints``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import node_runtime as rt
from node_runtime.msg import Clock, String

__all__ = ["add_two_ints_main", "latched_talker_main", "listener_main", "param_demo_main",
           "sim_clock_main", "sim_timer_main", "talker_main"]


def _double_range(lo: float, hi: float, description: str) -> Any:
    return rt.ParameterDescriptor(
        description=description,
        floating_point_range=[rt.FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


class Talker(rt.Node):
    def __init__(self) -> None:
        super().__init__("talker")
        self.count = 0
        period = self.declare_parameter(
            "period", 0.5, _double_range(0.001, 10.0, "publishing period, s")).value
        self.pub = self.create_publisher(String, "chatter", 10)
        self.timer = self.create_timer(period, self.tick)

    def tick(self) -> None:
        msg = String()
        msg.data = f"Hello World: {self.count}"
        self.pub.publish(msg)
        self.get_logger().info(f"Publishing: '{msg.data}'")
        self.count += 1


class Listener(rt.Node):
    def __init__(self) -> None:
        super().__init__("listener")
        self.sub = self.create_subscription(String, "chatter", self.on_msg, 10)

    def on_msg(self, msg: Any) -> None:
        self.get_logger().info(f"I heard: [{msg.data}]")


class LatchedTalker(rt.Node):
    def __init__(self) -> None:
        super().__init__("latched_talker")
        data = self.declare_parameter("data", "latched hello").value
        qos = rt.QoSProfile(depth=1, durability=rt.DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = self.create_publisher(String, "latched", qos)
        msg = String()
        msg.data = data
        self.pub.publish(msg)
        self.get_logger().info(f"Published once (transient local): '{data}'")


class ParamDemo(rt.Node):
    MODES = ("solidary", "selfish")

    def __init__(self) -> None:
        super().__init__("param_demo")
        self.declare_parameter("gain", 1.0, _double_range(0.0, 10.0, "loop gain"))
        self.declare_parameter("horizon", 10, rt.ParameterDescriptor(
            description="prediction horizon, samples",
            integer_range=[rt.IntegerRange(from_value=1, to_value=100, step=1)]))
        self.declare_parameter("mode", "solidary", rt.ParameterDescriptor(
            description="solidary or selfish"))
        self.declare_parameter("frozen", "fixed", rt.ParameterDescriptor(
            description="read-only", read_only=True))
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
    def __init__(self) -> None:
        super().__init__("sim_clock")
        self.step_ns = round(self.declare_parameter("step", 0.01).value * 1e9)
        period = self.declare_parameter("period", 0.01).value
        self.remaining = self.declare_parameter("count", -1).value
        self.now_ns = round(self.declare_parameter("start", 0.0).value * 1e9)
        self.wait_for = self.declare_parameter("wait_for_subscribers", 0).value
        self.pub = self.create_publisher(Clock, "clock", 10)
        self.timer = self.create_timer(period, self.tick,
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
    def __init__(self) -> None:
        super().__init__("sim_timer")
        period = self.declare_parameter("period", 0.1).value
        self.ticks = 0
        self.timer = self.create_timer(period, self.tick)

    def tick(self) -> None:
        self.ticks += 1
        now = self.get_clock().now().nanoseconds
        self.get_logger().info(f"tick {self.ticks} at t={now} ns")


class AddTwoIntsServer(rt.Node):
    def __init__(self) -> None:
        super().__init__("add_two_ints_server")
        srv = rt.get_service("example_interfaces/srv/AddTwoInts")
        self.srv = self.create_service(srv, "add_two_ints", self.add)

    def add(self, request: Any, response: Any) -> Any:
        response.sum = request.a + request.b
        self.get_logger().info(f"Incoming request a: {request.a} b: {request.b}")
        return response


def _run(factory: Callable[[], Any], args: list[str] | None = None) -> int:
    rt.init(args=sys.argv if args is None else args)
    node = None
    try:
        node = factory()
        rt.spin(node)
    except (KeyboardInterrupt, rt.ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rt.try_shutdown()
    return 0


def talker_main(args: list[str] | None = None) -> int:
    return _run(Talker, args)


def listener_main(args: list[str] | None = None) -> int:
    return _run(Listener, args)


def latched_talker_main(args: list[str] | None = None) -> int:
    return _run(LatchedTalker, args)


def param_demo_main(args: list[str] | None = None) -> int:
    return _run(ParamDemo, args)


def sim_clock_main(args: list[str] | None = None) -> int:
    return _run(SimClock, args)


def sim_timer_main(args: list[str] | None = None) -> int:
    return _run(SimTimer, args)


def add_two_ints_main(args: list[str] | None = None) -> int:
    return _run(AddTwoIntsServer, args)


if __name__ == "__main__":
    mains = {"talker": talker_main, "listener": listener_main,
             "latched_talker": latched_talker_main, "param_demo": param_demo_main,
             "sim_clock": sim_clock_main, "sim_timer": sim_timer_main,
             "add_two_ints_server": add_two_ints_main}
    if len(sys.argv) < 2 or sys.argv[1] not in mains:
        print(f"usage: python -m node_runtime.demo {{{','.join(mains)}}} [--ros-args ...]",
              file=sys.stderr)
        sys.exit(2)
    name = sys.argv.pop(1)
    sys.exit(mains[name]())
