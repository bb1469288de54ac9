"""The embedded runtime inside one process (real Zenoh sessions through a router):
executor semantics, robustness counters, QoS queues, transient local, services, timers on
wall and sim time, graph queries."""

from __future__ import annotations

import threading
import time

import pytest

from node_runtime.embedded import (
    Clock,
    ClockType,
    DurabilityPolicy,
    Node,
    Parameter,
    QoSProfile,
    SingleThreadedExecutor,
    Time,
)
from node_runtime.embedded import endpoint as endpoint_module
from node_runtime.embedded.messages import get_message, get_service
from node_runtime.embedded.timer import Timer

String = get_message("std_msgs/msg/String")
ClockMsg = get_message("rosgraph_msgs/msg/Clock")
AddTwoInts = get_service("example_interfaces/srv/AddTwoInts")


def _pair(context):
    talker = Node("talker", context=context, start_parameter_services=False)
    listener = Node("listener", context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(talker)
    executor.add_node(listener)
    return talker, listener, executor


def _wait_matched(executor, pub, spin, n=1):
    assert spin(executor, lambda: pub.get_subscription_count() >= n, 3.0)


def test_callbacks_run_on_the_spinning_thread_one_per_spin_once(context, spin) -> None:
    talker, listener, executor = _pair(context)
    threads, got = set(), []

    def on_msg(msg):
        threads.add(threading.get_ident())
        got.append(msg.data)

    sub = listener.create_subscription(String, "chatter", on_msg, 10)
    pub = talker.create_publisher(String, "chatter", 10)
    _wait_matched(executor, pub, spin)
    executor.remove_node(listener)               # let three samples queue up
    for i in range(3):
        pub.publish(String(data=str(i)))
    assert spin(executor, lambda: sub.stats.received == 3, 3.0)
    assert got == []                             # delivered only by spinning
    executor.add_node(listener)
    executor.spin_once(timeout_sec=1.0)
    assert len(got) == 1                         # exactly one callback per spin_once
    assert spin(executor, lambda: len(got) == 3, 3.0)
    assert got == ["0", "1", "2"]
    assert threads == {threading.get_ident()}


def test_spin_once_without_waiting_runs_a_ready_callback(context, spin) -> None:
    """spin_once(timeout_sec=0) runs a callback that is ready, whatever wake-ups are queued
    ahead of it."""
    talker, listener, executor = _pair(context)
    got = []
    sub = listener.create_subscription(String, "chatter", lambda m: got.append(m.data), 10)
    pub = talker.create_publisher(String, "chatter", 10)
    _wait_matched(executor, pub, spin)
    while not executor._queue.empty():              # nothing pending
        executor.spin_once(timeout_sec=0)
    pub.publish(String(data="now"))
    deadline = time.monotonic() + 3.0
    while not sub._inbox and time.monotonic() < deadline:   # arrived, not spun
        time.sleep(0.01)
    time.sleep(0.05)                                # its wake-ups are queued by now
    assert got == [] and len(sub._inbox) == 1
    executor.spin_once(timeout_sec=0)
    assert got == ["now"]


def test_a_raising_callback_is_logged_counted_and_the_node_lives_on(context, spin,
                                                                   capfd) -> None:
    talker, listener, executor = _pair(context)
    got = []

    def on_msg(msg):
        if msg.data == "bad":
            raise ValueError("boom")
        got.append(msg.data)

    sub = listener.create_subscription(String, "chatter", on_msg, 10)
    pub = talker.create_publisher(String, "chatter", 10)
    _wait_matched(executor, pub, spin)
    for text in ("bad", "good"):
        pub.publish(String(data=text))
    assert spin(executor, lambda: got == ["good"], 3.0)
    assert sub.stats.callback_errors == 1 and listener.callback_errors == 1
    err = capfd.readouterr().err
    assert "ValueError: boom" in err and "Traceback" in err and "node continues" in err


def test_malformed_and_oversized_payloads_are_counted_and_dropped(context, spin,
                                                                  monkeypatch) -> None:
    talker, listener, executor = _pair(context)
    got = []
    sub = listener.create_subscription(String, "chatter", lambda m: got.append(m.data), 10)
    pub = talker.create_publisher(String, "chatter", 10)
    _wait_matched(executor, pub, spin)
    raw = context.session.declare_publisher(sub.keyexpr)
    raw.put(b"\x00\x01\x00\x00\xff\xff\xff\x7fnot a string")   # absurd length
    raw.put(b"garbage")                                        # no CDR header
    monkeypatch.setattr(endpoint_module, "MAX_PAYLOAD_BYTES", 64)
    raw.put(bytes(65))
    pub.publish(String(data="after"))
    # "after" takes the intra-process path, which may overtake the raw puts on Zenoh (a
    # different publisher): wait for all four.
    assert spin(executor, lambda: got == ["after"] and sub.stats.received == 4, 3.0)
    assert sub.stats.dropped_malformed == 2
    assert sub.stats.dropped_oversized == 1
    assert sub.stats.delivered == 1
    raw.undeclare()


def test_keep_last_depth_keeps_the_newest(context, spin) -> None:
    talker, listener, executor = _pair(context)
    got = []
    sub = listener.create_subscription(String, "chatter", lambda m: got.append(m.data), 3)
    pub = talker.create_publisher(String, "chatter", 10)
    _wait_matched(executor, pub, spin)
    executor.remove_node(listener)           # not spun: samples wait in the queue
    for i in range(10):
        pub.publish(String(data=str(i)))
    assert spin(executor, lambda: sub.stats.received == 10, 3.0)
    executor.add_node(listener)
    assert spin(executor, lambda: len(got) == 3, 3.0)
    assert got == ["7", "8", "9"] and sub.stats.dropped_overflow == 7


def test_transient_local_late_joiner_gets_the_cached_samples(context, spin) -> None:
    talker, listener, executor = _pair(context)
    latched = QoSProfile(depth=2, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = talker.create_publisher(String, "latched", latched)
    for i in range(3):
        pub.publish(String(data=f"m{i}"))
    got = []
    listener.create_subscription(String, "latched", lambda m: got.append(m.data), latched)
    assert spin(executor, lambda: len(got) == 2, 5.0)
    assert got == ["m1", "m2"]
    volatile = []
    listener.create_subscription(String, "latched", lambda m: volatile.append(m.data), 10)
    pub.publish(String(data="m3"))
    assert spin(executor, lambda: "m3" in got and volatile == ["m3"], 5.0)


def test_services_async_sync_and_missing(context, spin) -> None:
    server = Node("server", context=context, start_parameter_services=False)
    caller = Node("caller", context=context, start_parameter_services=False)
    server.create_service(AddTwoInts, "add_two_ints",
                          lambda req, res: (setattr(res, "sum", req.a + req.b), res)[1])
    client = caller.create_client(AddTwoInts, "add_two_ints")
    assert client.wait_for_service(3.0)
    assert client.service_is_ready()
    # no executor needed for the blocking call when the server spins elsewhere:
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(server)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(0.05)
                                               for _ in iter(lambda: stop.is_set(), True)])
    spinner.start()
    try:
        assert client.call(AddTwoInts.Request(a=20, b=22), timeout_sec=3.0).sum == 42
        futures = [client.call_async(AddTwoInts.Request(a=i, b=i)) for i in range(5)]
        assert all(f._wait(3.0) for f in futures)
        assert [f.result().sum for f in futures] == [0, 2, 4, 6, 8]
    finally:
        stop.set()
        spinner.join(3)
    nobody = caller.create_client(AddTwoInts, "nobody_home")
    assert not nobody.wait_for_service(0.2)
    assert not nobody.service_is_ready()
    with pytest.raises(TimeoutError):
        nobody.call(AddTwoInts.Request(a=1, b=1), timeout_sec=2.0)
    with pytest.raises(TypeError):
        client.call_async(String())


def test_a_raising_service_callback_sends_no_reply_and_is_counted(context, spin) -> None:
    server = Node("server", context=context, start_parameter_services=False)
    service = server.create_service(AddTwoInts, "broken",
                                    lambda req, res: 1 / 0)
    caller = Node("caller", context=context, start_parameter_services=False)
    client = caller.create_client(AddTwoInts, "broken")
    assert client.wait_for_service(3.0)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(server)
    executor.add_node(caller)
    future = client.call_async(AddTwoInts.Request(a=1, b=2))
    assert spin(executor, future.done, 5.0)
    assert isinstance(future.exception(), TimeoutError)
    assert service.stats.callback_errors == 1


def test_timer_schedule_follows_rcl() -> None:
    """On a controllable clock: exactly one period forward; missed periods are skipped."""
    from node_runtime.embedded.clock import ROSClock

    clock = ROSClock()
    clock.ros_time_is_active = True
    clock.set_ros_time_override(Time(seconds=10))

    class FakeNode:
        def wake(self, entity=None):
            pass

        def forget_entity(self, entity):
            pass

    timer = Timer(lambda: None, 100_000_000, clock, FakeNode())
    assert not timer.is_ready()
    clock.set_ros_time_override(Time(seconds=10, nanoseconds=100_000_000))
    assert timer.is_ready()
    timer._call()
    assert timer.time_until_next_call() == 100_000_000
    clock.set_ros_time_override(Time(seconds=10, nanoseconds=450_000_000))   # 2.5 periods late
    assert timer.is_ready()
    timer._call()
    assert timer.time_until_next_call() == 50_000_000                       # back on the grid
    clock.set_ros_time_override(Time(seconds=1))                              # time went back
    assert not timer.is_ready()
    assert timer.time_until_next_call() == 100_000_000
    timer.cancel()
    assert not timer.is_ready() and timer.time_until_next_call() is None


def test_a_timer_made_due_sooner_while_spin_waits_runs(context) -> None:
    """The executor polls its timers only when the earliest deadline it saw comes or after
    a bare wake-up: a timer created, or one given a shorter period, while ``spin`` waits
    on an hour-long timer still runs, from another thread too."""
    node = Node("timers", context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    node.create_timer(3600.0, lambda: None)
    created, shortened = threading.Event(), threading.Event()
    slow = node.create_timer(3600.0, shortened.set)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        time.sleep(0.2)                               # spin now waits on the hour
        node.create_timer(0.01, created.set)
        assert created.wait(5.0)
        slow.timer_period_ns = 20_000_000             # reset with a 20 ms period
        assert shortened.wait(5.0)
    finally:
        executor.shutdown()
        thread.join(5.0)
    assert not thread.is_alive()


def test_the_time_source_sets_the_clock_as_clock_messages_arrive(context, remote) -> None:
    """``/clock`` sets a sim-time node's clock where it arrives, from a publisher of the
    same Context or of another session, without the node's executor spinning."""
    follower = Node("follower", context=context, start_parameter_services=False,
                    parameter_overrides=[Parameter("use_sim_time", value=True)])
    local = Node("local_clock", context=context, start_parameter_services=False)
    far = Node("remote_clock", context=remote, start_parameter_services=False)
    qos = QoSProfile(depth=1)
    local_pub = local.create_publisher(ClockMsg, "/clock", qos)
    remote_pub = far.create_publisher(ClockMsg, "/clock", qos)
    local_pub.publish(ClockMsg(clock=Time(seconds=3).to_msg()))
    assert follower.get_clock().now().nanoseconds == 3_000_000_000
    deadline = time.monotonic() + 5.0
    while follower.get_clock().now().nanoseconds != 7_000_000_000:
        assert time.monotonic() < deadline, "the remote clock never arrived"
        remote_pub.publish(ClockMsg(clock=Time(seconds=7).to_msg()))
        time.sleep(0.05)
    assert follower.executor is None                       # nothing spun it


def test_sim_time_timer_is_driven_by_clock_messages(context, spin) -> None:
    sim = Node("sim_node", context=context, start_parameter_services=False,
               parameter_overrides=[Parameter("use_sim_time", value=True)])
    source = Node("clock_source", context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim)
    executor.add_node(source)
    assert sim.get_clock().ros_time_is_active
    assert sim.get_clock().now().nanoseconds == 0          # nothing received yet
    stamps = []
    sim.create_timer(0.1, lambda: stamps.append(sim.get_clock().now().nanoseconds))
    wall_ticks = []
    sim.create_timer(0.01, lambda: wall_ticks.append(1),
                     clock=Clock(clock_type=ClockType.STEADY_TIME))
    pub = source.create_publisher(ClockMsg, "/clock", 10)
    _wait_matched(executor, pub, spin)
    for step in range(1, 11):                               # 0.05 s .. 0.5 s of sim time
        msg = ClockMsg()
        msg.clock = Time(nanoseconds=step * 50_000_000).to_msg()
        pub.publish(msg)
        target = step * 50_000_000
        assert spin(executor, lambda t=target: sim.get_clock().now().nanoseconds == t, 3.0)
        executor.spin_once(timeout_sec=0.0)
    assert spin(executor, lambda: len(stamps) == 5, 2.0)
    assert stamps == [100_000_000, 200_000_000, 300_000_000, 400_000_000, 500_000_000]
    assert spin(executor, lambda: bool(wall_ticks), 2.0)    # the wall timer runs meanwhile
    # switching sim time off at run time goes back to the system clock
    assert sim.set_parameters([Parameter("use_sim_time", value=False)])[0].successful
    assert sim.get_clock().now().nanoseconds > 1_000_000_000_000_000_000


def test_a_subclass_callback_named_on_clock_leaves_the_time_source_alone(context, spin) -> None:
    """A node subclass with its own ``_on_clock`` for ``/clock`` (scenario_node has one):
    its callback runs once per message and the node's clock still follows ``/clock``."""
    seen = []

    class ClockWatcher(Node):
        def __init__(self) -> None:
            super().__init__("clock_watcher", context=context, start_parameter_services=False,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
            self.create_subscription(ClockMsg, "/clock", self._on_clock, 10)

        def _on_clock(self, msg) -> None:
            seen.append(Time.from_msg(msg.clock).nanoseconds)

    watcher = ClockWatcher()
    source = Node("clock_source", context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher)
    executor.add_node(source)
    pub = source.create_publisher(ClockMsg, "/clock", 10)
    _wait_matched(executor, pub, spin, n=2)       # the time source's and the node's own
    for step in (1, 2, 3):
        pub.publish(ClockMsg(clock=Time(nanoseconds=step * 10_000_000).to_msg()))
    assert spin(executor, lambda: watcher.get_clock().now().nanoseconds == 30_000_000
                and len(seen) >= 3, 3.0)
    for _ in range(5):
        executor.spin_once(timeout_sec=0.01)
    assert seen == [10_000_000, 20_000_000, 30_000_000]


def test_timers_on_another_nodes_clock_hold_no_reference_after_destroy(context, spin) -> None:
    """A node's timers on another node's sim clock wake it when that clock moves: one
    wake-up per clock however many timers, and none left once the node is destroyed."""
    owner = Node("clock_owner", context=context, start_parameter_services=False,
                 parameter_overrides=[Parameter("use_sim_time", value=True)])
    user = Node("clock_user", context=context, start_parameter_services=False)
    clock = owner.get_clock()
    before = len(clock._jump_callbacks)
    ticks: list[int] = []
    for _ in range(3):
        user.create_timer(0.1, lambda: ticks.append(clock.now().nanoseconds), clock=clock)
    assert len(clock._jump_callbacks) == before + 1
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(user)
    clock.set_ros_time_override(Time(nanoseconds=100_000_000))
    assert spin(executor, lambda: len(ticks) == 3, 3.0)   # driven by the other node's clock
    user.destroy_node()
    assert len(clock._jump_callbacks) == before
    owner.destroy_node()


def test_graph_queries_and_destroy_node(context, spin) -> None:
    talker, listener, executor = _pair(context)
    pub = talker.create_publisher(String, "chatter", 10)
    listener.create_subscription(String, "chatter", lambda m: None, 10)
    assert spin(executor, lambda: talker.count_subscribers("chatter") == 1
                and talker.count_publishers("/chatter") == 1, 3.0)
    assert ("/chatter", ["std_msgs/msg/String"]) in talker.get_topic_names_and_types()
    assert {("talker", "/"), ("listener", "/")} <= set(
        talker.get_node_names_and_namespaces())
    listener.destroy_node()
    assert spin(executor, lambda: pub.get_subscription_count() == 0
                and "listener" not in talker.get_node_names(), 3.0)


def test_namespace_and_remaps_from_cli_args(context, spin) -> None:
    node = Node("talker", context=context, start_parameter_services=False,
                cli_args=["-r", "__ns:=/robot", "-r", "__node:=mover", "-r",
                          "chatter:=/shared/chat", "-p", "rate:=5"])
    assert node.get_fully_qualified_name() == "/robot/mover"
    pub = node.create_publisher(String, "chatter", 10)
    assert pub.topic_name == "/shared/chat"
    assert node.create_publisher(String, "other", 10).topic_name == "/robot/other"
    assert node.create_publisher(String, "~/private", 10).topic_name == \
        "/robot/mover/private"
    assert node.declare_parameter("rate", 1).value == 5


def test_log_records_are_published_on_rosout(context, spin, capfd) -> None:
    Log = get_message("rcl_interfaces/msg/Log")
    speaker = Node("speaker", context=context, start_parameter_services=False)
    reader = Node("reader", context=context, start_parameter_services=False,
                  enable_rosout=False)
    records = []
    reader.create_subscription(Log, "/rosout", records.append,
                               QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(speaker)
    executor.add_node(reader)
    speaker.get_logger().warning("hello rosout")
    speaker.get_logger().get_child("sub").info("from a child")
    assert spin(executor, lambda: len(records) >= 2, 5.0)
    assert [(r.name, r.level, r.msg) for r in records[-2:]] == [
        ("speaker", Log.WARN, "hello rosout"), ("speaker.sub", Log.INFO, "from a child")]
    assert records[-2].file.endswith("test_runtime_inprocess.py") and records[-2].line > 0
    assert "[WARN]" in capfd.readouterr().err


def test_a_held_rosout_writer_leaves_log_calls_free_and_counts_what_it_drops(
        context, spin, capfd) -> None:
    """The /rosout writer thread publishes; while it is held (here inside a TRANSIENT_LOCAL
    publish, by the intra-process lock that publish takes), log calls return at once and
    what does not fit in its queue is dropped and counted; afterwards the rest arrives,
    in order."""
    from node_runtime.embedded.send_queue import ROSOUT_CAPACITY as CAPACITY

    Log = get_message("rcl_interfaces/msg/Log")
    speaker = Node("speaker", context=context, start_parameter_services=False)
    reader = Node("reader", context=context, start_parameter_services=False,
                  enable_rosout=False)
    records = []
    reader.create_subscription(Log, "/rosout", records.append, QoSProfile(
        depth=2 * CAPACITY, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(reader)
    writer = context.rosout
    extra = 25
    with context.intra_process.lock:
        speaker.get_logger().info("record 0")  # the writer takes it and waits for the lock
        deadline = time.monotonic() + 10
        while writer.pending() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert writer.pending() == 0
        for i in range(1, CAPACITY + extra + 1):
            speaker.get_logger().info(f"record {i}")  # returns: the writer is not needed
        assert writer.pending() == CAPACITY and writer.dropped == extra
    assert writer.flush(10.0)
    assert spin(executor, lambda: len(records) >= CAPACITY + 1, 10.0)
    assert [r.msg for r in records] == [f"record {i}" for i in range(CAPACITY + 1)]
    assert "rosout-writer: held up; log records are dropped" in capfd.readouterr().err


def test_a_held_reply_thread_leaves_the_servers_executor_free(context, spin) -> None:
    """Service replies are sent by the Context's reply thread: while it is held (here by a
    send of the test's own, queued first), the server's executor still runs the callbacks
    and its timers; the replies follow, in order, once it is free."""
    server = Node("server", context=context, start_parameter_services=False)
    caller = Node("caller", context=context, start_parameter_services=False)
    served = []

    def add(req, res):
        served.append(req.a)
        res.sum = req.a + req.b
        return res

    server.create_service(AddTwoInts, "add_two_ints", add)
    ticks = []
    server.create_timer(0.01, lambda: ticks.append(1))
    client = caller.create_client(AddTwoInts, "add_two_ints")
    assert client.wait_for_service(3.0)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(server)
    executor.add_node(caller)
    release = threading.Event()
    assert context.replies.submit(lambda: release.wait(30))
    futures = [client.call_async(AddTwoInts.Request(a=i, b=1)) for i in range(3)]
    assert spin(executor, lambda: len(served) == 3 and len(ticks) >= 5, 10.0)
    assert not any(f.done() for f in futures)  # their replies wait behind the held send
    release.set()
    assert spin(executor, lambda: all(f.done() for f in futures), 10.0)
    assert [f.result().sum for f in futures] == [1, 2, 3]
