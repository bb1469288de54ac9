"""Real processes on loopback: demo nodes, the ``ros2z`` CLI and the ``zenoh_router``
entry point, each a separate Python process; no fake middleware."""

from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import yaml


def test_talker_and_listener_in_separate_processes(procs) -> None:
    talker = procs.node("talker", "-p", "period:=0.05")
    listener = procs.node("listener")
    heard = listener.wait_for(r"I heard: \[Hello World: \d+\]", timeout=15, count=5)
    numbers = [int(re.search(r"(\d+)\]$", line).group(1)) for line in heard]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    talker.wait_for(rf"Publishing: 'Hello World: {numbers[-1]}'")  # it logs after sending
    published = {int(m) for line in talker.matching(r"Publishing") for m in
                 re.findall(r"(\d+)'$", line)}
    assert set(numbers) <= published
    assert len(talker.matching(r"\[node_runtime\] using the embedded")) == 1  # logged once


def test_late_joiner_gets_the_transient_local_sample(procs) -> None:
    talker = procs.node("latched_talker", "-p", "data:=latched-42")
    talker.wait_for("Published once", timeout=15)
    time.sleep(0.5)  # the publication is over well before anyone subscribes
    out = procs.ros2z("--timeout", "5", "topic", "echo", "/latched", "--once")
    assert out.returncode == 0, out.stderr
    assert yaml.safe_load(out.stdout.split("---")[0]) == {"data": "latched-42"}


def test_parameters_from_another_process_with_the_cli(procs) -> None:
    node = procs.node("param_demo")
    node.wait_for(r"\[node_runtime\] using", timeout=15)
    procs.wait_graph(lambda names: "/param_demo" in names)

    listed = procs.ros2z("param", "list", "/param_demo")
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.split() == ["frozen", "gain", "horizon", "mode", "use_sim_time"]

    refused = procs.ros2z("param", "set", "/param_demo", "gain", "20.0")
    assert refused.returncode == 1
    assert "Set parameter failed" in refused.stderr and "[0.0, 10.0]" in refused.stderr
    assert procs.ros2z("param", "get", "/param_demo", "gain").stdout.strip() == \
        "Double value is: 1.0"                                  # the old value stays

    refused = procs.ros2z("param", "set", "/param_demo", "mode", "crazy")
    assert refused.returncode == 1
    assert "mode must be one of solidary, selfish, got 'crazy'" in refused.stderr
    refused = procs.ros2z("param", "set", "/param_demo", "frozen", "thawed")
    assert refused.returncode == 1 and "read-only" in refused.stderr
    refused = procs.ros2z("param", "set", "/param_demo", "gain", "2")
    assert refused.returncode == 1 and "expected Type.DOUBLE" in refused.stderr

    accepted = procs.ros2z("param", "set", "/param_demo", "gain", "2.5")
    assert accepted.returncode == 0 and "Set parameter successful" in accepted.stdout
    node.wait_for(r"parameter gain := 2\.5")
    dump = yaml.safe_load(procs.ros2z("param", "dump", "/param_demo").stdout)
    assert dump == {"/param_demo": {"ros__parameters": {
        "frozen": "fixed", "gain": 2.5, "horizon": 10, "mode": "solidary",
        "use_sim_time": False}}}
    missing = procs.ros2z("param", "get", "/param_demo", "nope")
    assert missing.returncode == 1 and "Parameter not set" in missing.stderr
    absent = procs.ros2z("--timeout", "0.5", "param", "get", "/no_such_node", "x")
    assert absent.returncode == 1 and "Node not found" in absent.stderr


def test_node_list_shows_a_node_and_drops_it_after_sigkill(procs) -> None:
    listener = procs.node("listener")
    procs.wait_graph(lambda names: "/listener" in names)
    listener.popen.kill()
    listener.popen.wait(5)
    procs.wait_graph(lambda names: "/listener" not in names)


def test_sigint_and_sigterm_shut_down_cleanly(procs) -> None:
    talker = procs.node("talker", "-p", "period:=0.1")
    listener = procs.node("listener")
    procs.wait_graph(lambda names: {"/talker", "/listener"} <= set(names))
    procs.wait_graph(lambda topics: "/chatter" in topics, ("topic", "list"))
    assert talker.stop(signal.SIGINT) == 0
    assert listener.stop(signal.SIGTERM) == 0
    assert not talker.matching("Traceback") and not listener.matching("Traceback")
    procs.wait_graph(lambda names: not {"/talker", "/listener"} & set(names))
    procs.wait_graph(lambda topics: "/chatter" not in topics, ("topic", "list"))


def test_sigusr1_prints_every_thread_and_the_node_goes_on(procs) -> None:
    talker = procs.node("talker", "-p", "period:=0.05")
    talker.wait_for(r"Publishing: 'Hello World: 2'", timeout=15)
    talker.popen.send_signal(signal.SIGUSR1)
    talker.wait_for(r"File .*executor\.py", timeout=15)  # the spinning thread's frames
    assert talker.matching(r"^(Current thread|Thread) 0x")
    published = len(talker.matching(r"Publishing"))
    talker.wait_for(rf"Publishing: 'Hello World: {published + 2}'", timeout=15)
    assert talker.stop(signal.SIGINT) == 0


def test_params_file_and_remaps(procs, tmp_path: Path) -> None:
    params = tmp_path / "talker.yaml"
    params.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"period": 5.0}},
        "/robots/chatty": {"ros__parameters": {"period": 0.05}},
    }))
    procs.node("talker", "--params-file", str(params), "-r", "__node:=chatty",
               "-r", "__ns:=/robots", "-r", "chatter:=/robots/chat")
    procs.wait_graph(lambda names: "/robots/chatty" in names)
    got = procs.ros2z("param", "get", "/robots/chatty", "period")
    assert got.stdout.strip() == "Double value is: 0.05", got.stderr
    topics = procs.wait_graph(lambda t: "/robots/chat" in t, ("topic", "list"))
    assert "/chatter" not in topics
    echo = procs.ros2z("--timeout", "5", "topic", "echo", "/robots/chat", "--once")
    assert echo.returncode == 0 and "Hello World" in echo.stdout
    hz = procs.ros2z("topic", "hz", "/robots/chat", "--duration", "2")
    rates = [float(x) for x in re.findall(r"average rate: ([\d.]+)", hz.stdout)]
    assert rates and 5.0 < rates[-1] < 40.0                 # ~20 Hz, loosely


def test_sim_time_timer_driven_by_a_clock_publisher(procs) -> None:
    timer = procs.node("sim_timer", "-p", "use_sim_time:=true", "-p", "period:=0.1")
    procs.wait_graph(lambda names: "/sim_timer" in names)
    procs.node("sim_clock", "-p", "step:=0.05", "-p", "period:=0.05", "-p", "count:=20",
               "-p", "wait_for_subscribers:=1")
    ticks = timer.wait_for(r"tick \d+ at t=\d+ ns", timeout=20, count=10)
    times = [int(re.search(r"t=(\d+) ns", line).group(1)) for line in ticks]
    assert times == [k * 100_000_000 for k in range(1, 11)]   # 0.1 s .. 1.0 s of sim time
    time.sleep(0.5)
    assert len(timer.matching(r"tick \d+ at")) == 10          # the clock stopped at 1.0 s


#: A service client process: calls add_two_ints(k, 1000) every 0.1 s, prints each sum.
_ADDER_CLIENT = """
import itertools, node_runtime as rt
rt.init()
node = rt.Node('adder_client')
cli = node.create_client(rt.get_service('example_interfaces/srv/AddTwoInts'), 'add_two_ints')
print('client up', flush=True)
for k in itertools.count():
    request = cli.srv_type.Request(a=k, b=1000)
    try:
        print(f'sum {cli.call(request, timeout_sec=1.0).sum}', flush=True)
    except Exception as exc:
        print(f'no reply: {type(exc).__name__}', flush=True)
    rt.spin_once(node, timeout_sec=0.1)
"""


def _heard(proc) -> list[int]:
    return [int(m) for line in proc.matching(r"I heard: \[Hello World: \d+\]")
            for m in re.findall(r"(\d+)\]$", line)]


def test_router_restart_is_reconnected(make_harness) -> None:
    """After a router restart the nodes declared before it keep working: the same
    publisher/subscription pair keeps exchanging, the same client gets replies from the
    same server, and every token is announced again (a new listener finds the talker)."""
    h = make_harness(90 + int(time.time()) % 10)
    try:
        h.router.start()
        talker = h.node("talker", "-p", "period:=0.1")
        first = h.node("listener")
        server = h.node("add_two_ints_server")
        client = h.spawn("-c", _ADDER_CLIENT)
        first.wait_for("I heard", timeout=15)
        client.wait_for(r"^sum 1\d{3}$", timeout=20)
        h.router.stop()
        time.sleep(1.0)
        heard_before = max(_heard(first))
        sums_before = len(client.matching(r"^sum "))
        h.router.start()
        second = h.node("listener")                # discovers the talker via the new router
        second.wait_for("I heard", timeout=20, count=3)
        h.wait_graph(lambda names: {"/talker", "/listener", "/add_two_ints_server",
                                    "/adder_client"} <= set(names), timeout=15)
        # the pair and the client/server declared before the restart, still working
        first.wait_for(r"I heard", timeout=20, count=len(_heard(first)) + 3)
        assert max(_heard(first)) > heard_before + 2
        client.wait_for(r"^sum ", timeout=20, count=sums_before + 3)
        sums = [int(line.split()[1]) for line in client.matching(r"^sum ")]
        assert sums == sorted(sums) and all(1000 <= s for s in sums)
        server.wait_for(r"Incoming request", count=len(sums))
        assert "/add_two_ints" in h.wait_graph(
            lambda lines: "/add_two_ints" in lines, verb=("service", "list"))
        assert not talker.matching("Traceback") and not client.matching("Traceback")
    finally:
        h.cleanup()


def test_a_composition_and_a_remote_listener_both_hear_every_message(procs) -> None:
    """talker and listener in one process (intra-process delivery), a second listener in
    another process (Zenoh): each hears every message, once, in order, from its first."""
    remote = procs.node("listener", "-r", "__node:=remote_listener")
    procs.wait_graph(lambda names: "/remote_listener" in names, timeout=15)
    both = procs.node("talker_listener", "-p", "period:=0.02")
    remote.wait_for(r"I heard: \[Hello World: \d+\]", timeout=20, count=40)
    both.wait_for(r"I heard: \[Hello World: \d+\]", timeout=20, count=40)
    assert both.stop(signal.SIGTERM) == 0
    published = [int(m) for line in both.matching(r"Publishing: 'Hello World: \d+'")
                 for m in re.findall(r"(\d+)'$", line)]
    time.sleep(0.5)                                # the last ones reach the remote
    local, heard = _heard(both), _heard(remote)
    assert published == list(range(len(published)))
    # every one, once, in order (SIGTERM may come between the last publish and its turn)
    assert local == published[:len(local)] and len(published) - len(local) <= 1
    assert heard == published[heard[0]:]          # every one from its first on
    assert heard[0] < 25                           # matched from (about) the start


def test_sigterm_without_spinning_still_shuts_down(procs) -> None:
    script = ("import time, node_runtime as rt\n"
              "rt.init()\n"
              "node = rt.Node('sleeper')\n"
              "print('up', flush=True)\n"
              "while True:\n"
              "    time.sleep(0.1)\n")
    sleeper = procs.spawn("-c", script)
    sleeper.wait_for("^up$", timeout=15)
    procs.wait_graph(lambda names: "/sleeper" in names)
    assert sleeper.stop(signal.SIGTERM) == 143            # terminated on request, cleanly
    assert not sleeper.matching("Traceback")
    procs.wait_graph(lambda names: "/sleeper" not in names)


def test_sigterm_reaches_a_context_of_its_own(procs) -> None:
    # rclpy's signal handling shuts down every initialised context, not only the default
    script = ("import node_runtime.embedded as rt\n"
              "ctx = rt.Context()\n"
              "rt.init(context=ctx)\n"
              "node = rt.Node('own_context', context=ctx)\n"
              "executor = rt.SingleThreadedExecutor(context=ctx)\n"
              "executor.add_node(node)\n"
              "print('up', flush=True)\n"
              "try:\n"
              "    executor.spin()\n"
              "except rt.ExternalShutdownException:\n"
              "    print('external shutdown, context ok:', ctx.ok(), flush=True)\n")
    proc = procs.spawn("-c", script)
    proc.wait_for("^up$", timeout=15)
    procs.wait_graph(lambda names: "/own_context" in names)
    assert proc.stop(signal.SIGTERM) == 0
    assert proc.matching("^external shutdown, context ok: False$")
    assert not proc.matching("Traceback")
    procs.wait_graph(lambda names: "/own_context" not in names)


def test_log_level_and_domain_isolation(procs) -> None:
    quiet = procs.node("talker", "-p", "period:=0.05", "--log-level", "warn")
    procs.wait_graph(lambda names: "/talker" in names)
    time.sleep(0.5)
    assert quiet.matching(r"\[node_runtime\] using")       # the runtime line is not a log
    assert not quiet.matching(r"\[INFO\]")                 # INFO is below --log-level warn
    other = dict(procs.env, ROS_DOMAIN_ID=str(procs.domain_id + 1))
    out = subprocess.run([sys.executable, "-m", "node_runtime.cli", "node", "list"],
                         env=other, capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and "/talker" not in out.stdout.split()


def test_router_honours_its_config_variable(procs, tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    config = tmp_path / "router.json5"
    config.write_text(json.dumps({"mode": "router", "listen": {
        "endpoints": [f"tcp/127.0.0.1:{port}"]}, "scouting": {"multicast": {
            "enabled": False}}}))
    env = dict(procs.env, ZENOH_ROUTER_CONFIG_URI=str(config))
    router = subprocess.Popen([sys.executable, "-m", "node_runtime.router"], env=env,
                              stdout=subprocess.PIPE, text=True)
    try:
        line = router.stdout.readline()
        assert f"tcp/127.0.0.1:{port}" in line and "ready" in line
    finally:
        router.terminate()
        router.wait(10)
    bad = subprocess.run([sys.executable, "-m", "node_runtime.router"], env=dict(
        procs.env, ZENOH_ROUTER_CONFIG_URI=str(tmp_path / "missing.json5")),
        capture_output=True, text=True, timeout=20)
    assert bad.returncode == 2 and "ZENOH_ROUTER_CONFIG_URI" in bad.stderr


def test_echo_into_a_closed_pipe_exits_quietly(procs) -> None:
    """`ros2z topic echo /chatter | head -n 1`: once the reader has gone the echo ends with
    exit 0 and no traceback (a write to a closed pipe is not a callback failure to log and
    go on from)."""
    procs.node("talker", "-p", "period:=0.05")
    procs.wait_graph(lambda t: "/chatter" in t, ("topic", "list"))
    echo = subprocess.Popen([sys.executable, "-m", "node_runtime.cli", "--timeout", "5",
                             "topic", "echo", "/chatter"], env=procs.env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert echo.stdout is not None and echo.stderr is not None
    first = echo.stdout.readline()
    echo.stdout.close()                       # what `head -n 1` does after its line
    try:
        rc = echo.wait(15)
    finally:
        echo.kill()
    err = echo.stderr.read()
    assert first.startswith("data: 'Hello World"), first
    assert rc == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_echo_of_a_topic_with_a_foreign_type_fails_with_the_reason(procs) -> None:
    """A publisher token whose type is no ROS 2 DDS type name: `topic echo` says the type
    is invalid (exit 1), no traceback."""
    script = ("import time, zenoh\n"
              "from node_runtime.embedded.session import domain_id_from_env, session_config\n"
              "s = zenoh.open(session_config())\n"
              "d, z = domain_id_from_env(), s.zid()\n"
              "t = s.liveliness().declare_token(\n"
              "    f'@ros2_lv/{d}/{z}/0/1/MP/%/%/foreign/%odd/odd_type/RIHS01_0/::,7:,:,:,,')\n"
              "print('up', flush=True)\n"
              "while True:\n"
              "    time.sleep(0.1)\n")
    foreign = procs.spawn("-c", script)
    foreign.wait_for("^up$", timeout=15)
    procs.wait_graph(lambda t: "/odd" in t, ("topic", "list"))
    out = procs.ros2z("--timeout", "2", "topic", "echo", "/odd")
    assert out.returncode == 1, out.stderr
    assert "The message type 'odd_type' is invalid" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_router_check_count_that_is_no_integer_is_named_not_waited_on(procs) -> None:
    """rmw_zenoh reads ZENOH_ROUTER_CHECK_ATTEMPTS with strtoll (text would mean 0: wait
    forever); here the value is named in a warning and the default (one check) is used."""
    env = dict(procs.env, ZENOH_ROUTER_CHECK_ATTEMPTS="three")
    out = subprocess.run([sys.executable, "-m", "node_runtime.cli", "node", "list"],
                         env=env, capture_output=True, text=True, timeout=20)
    assert out.returncode == 0, out.stderr
    assert "ZENOH_ROUTER_CHECK_ATTEMPTS='three' is not an integer" in out.stderr
