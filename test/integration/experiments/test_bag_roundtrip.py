"""Bags: the contract's topics and Jazzy types, readable by rosbags and mcap-ros2-support,
bulk decoding equal to rosbags' deserialiser, fast encoders equal to rosbags' serialiser."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from experiments.bag import BagError, read_run_bag, typestore, write_run_bag
from experiments.cdr import encode_diagnostic_array
from experiments.rundata import RunData
from heli_contract.topics import BAG_TOPIC_TYPES as TOPIC_TYPES

FIELDS = ("stamps_ns", "position", "velocity", "setpoint", "disturbance", "command_stamps_ns",
          "command", "requested", "solve_time_s")


def _bag(smoke_out: Path, controller: str = "solidary-clipping") -> Path:
    return smoke_out / "bags" / f"smoke__{controller}"


def _same(a: RunData, b: RunData) -> None:
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape, f
        assert np.array_equal(x, y, equal_nan=np.issubdtype(x.dtype, np.floating)), f


def test_bag_directory_layout(smoke_out):
    bag = _bag(smoke_out)
    assert sorted(p.name for p in bag.iterdir()) == [
        "metadata.yaml", "run.yaml", f"{bag.name}.mcap"]


def test_rosbags_reads_contract_topics_with_jazzy_hashes(smoke_out):
    from rosbags.rosbag2 import Reader

    ts = typestore()
    with Reader(_bag(smoke_out)) as reader:
        topics = {c.topic: c for c in reader.connections}
        assert set(topics) == set(TOPIC_TYPES)
        for topic, conn in topics.items():
            assert conn.msgtype == TOPIC_TYPES[topic]
            assert conn.digest == ts.hash_rihs01(conn.msgtype)
        assert topics["/joint_states"].msgcount == 201
        assert topics["/motor_voltages"].msgcount == 200
        assert topics["/diagnostics"].msgcount == 200
        assert topics["/setpoint"].msgcount == 3       # t0, pitch step, yaw step
        assert topics["/disturbance"].msgcount == 3    # t0, on, off
        assert reader.duration == 2_000_000_001


def test_bulk_reader_equals_rosbags_deserialiser(smoke_out):
    for controller in ("lqr", "solidary-clipping", "selfish-constrained"):
        fast = read_run_bag(_bag(smoke_out, controller))
        exact = read_run_bag(_bag(smoke_out, controller), exact=True)
        _same(fast, exact)
        assert np.all(np.isfinite(fast.requested))


def test_bag_holds_what_the_runner_computed(smoke_out):
    from experiments.runner import run_controller
    from experiments.scenario_file import resolve_scenario

    sc = resolve_scenario("smoke")
    result = run_controller(sc, sc.controller("selfish-constrained"))
    read = read_run_bag(_bag(smoke_out, "selfish-constrained"))
    for f in ("stamps_ns", "position", "velocity", "setpoint", "disturbance", "command",
              "requested"):
        assert np.array_equal(getattr(result.data, f), getattr(read, f)), f
    assert read.info["controller"]["config"]["strategy"] == "selfish"
    assert read.info["plant"]["parameter_set"] == "identified"


def test_mcap_ros2_support_decodes_the_bag(smoke_out):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = _bag(smoke_out)
    data = read_run_bag(bag)
    js, mv, diag, clock = [], [], [], []
    with open(bag / f"{bag.name}.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, ros_msg in reader.iter_decoded_messages():
            topic = channel.topic
            if topic == "/joint_states":
                js.append((message.log_time, list(ros_msg.name), list(ros_msg.position),
                           list(ros_msg.velocity)))
            elif topic == "/motor_voltages":
                mv.append(list(ros_msg.data))
            elif topic == "/diagnostics":
                diag.append({kv.key: kv.value for kv in ros_msg.status[0].values})
            elif topic == "/clock":
                clock.append(ros_msg.clock.sec * 10**9 + ros_msg.clock.nanosec)
    assert all(n == ["pitch", "yaw"] for _, n, _, _ in js)
    assert np.array_equal([t for t, *_ in js], data.stamps_ns)
    assert np.array_equal([p for _, _, p, _ in js], data.position)
    assert np.array_equal([v for *_, v in js], data.velocity)
    assert np.array_equal(mv, data.command)
    assert np.array_equal(clock, data.stamps_ns)
    assert np.array_equal([float(d["requested_v_my"]) for d in diag], data.requested[:, 1])
    assert {d["strategy"] for d in diag} == {"solidary"}


def test_fast_and_rosbags_serialisers_write_identical_bags(smoke_out, tmp_path):
    data = read_run_bag(_bag(smoke_out))
    from experiments.runner import run_controller
    from experiments.scenario_file import resolve_scenario

    sc = resolve_scenario("smoke")
    diagnostics = run_controller(sc, sc.controller("solidary-clipping")).diagnostics
    a = write_run_bag(tmp_path / "a" / "bag", data, diagnostics, serializer="fast")
    b = write_run_bag(tmp_path / "b" / "bag", data, diagnostics, serializer="rosbags")
    assert (a / "bag.mcap").read_bytes() == (b / "bag.mcap").read_bytes()
    assert (a / "metadata.yaml").read_text() == (b / "metadata.yaml").read_text()


@pytest.mark.parametrize("values", [
    [("k", "1.5"), ("", ""), ("ünïcode", "välue"), ("a" * 33, "b" * 7)],
    [],
    [(f"key{i}", "x" * i) for i in range(9)],
])
def test_diagnostics_encoder_equals_rosbags(values):
    ts = typestore()
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=12, nanosec=345)
    for frame_id, name, message, hwid, level in (("", "n", "", "heli", 0),
                                                 ("base", "epsac_controller", "ok", "", 2)):
        msg = T["diagnostic_msgs/msg/DiagnosticArray"](
            header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id),
            status=[T["diagnostic_msgs/msg/DiagnosticStatus"](
                level=level, name=name, message=message, hardware_id=hwid,
                values=[T["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in values])])
        expected = bytes(ts.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))
        got = encode_diagnostic_array(12 * 10**9 + 345, level, name, message, hwid, values,
                                      frame_id=frame_id)
        assert got == expected


def _foreign_bag(path: Path, *, names=("yaw", "pitch"), every_step=True, diag_gap=None,
                 origin_ns=0, odd_values=False):
    """A bag written with rosbags directly, the way another recorder might: joint order
    swapped, setpoint published every step in two layouts (or on change), no clock, no
    disturbance; optionally one diagnostics message without the requested voltages."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = typestore()
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    JS, F64 = T["sensor_msgs/msg/JointState"], T["std_msgs/msg/Float64MultiArray"]
    L = T["std_msgs/msg/MultiArrayLayout"]
    DA = T["diagnostic_msgs/msg/DiagnosticArray"]
    DS = T["diagnostic_msgs/msg/DiagnosticStatus"]
    KV = T["diagnostic_msgs/msg/KeyValue"]
    order = [("pitch", "yaw").index(n) for n in names]
    n = 50
    t = np.arange(n) * 0.02
    y = np.stack([0.1 * t, -0.2 * t], axis=1)
    r = np.zeros((n, 2))
    r[10:, 0] = 0.3
    v = np.stack([15 + t, -5 - t], axis=1)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = {topic: w.add_connection(topic, TOPIC_TYPES[topic], typestore=ts)
             for topic in ("/joint_states", "/setpoint", "/motor_voltages", "/diagnostics")}
        for k in range(n):
            ns = origin_ns + k * 20_000_000
            h = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base")
            w.write(c["/joint_states"], ns, ts.serialize_cdr(JS(
                header=h, name=list(names), position=y[k, order], velocity=y[k, order] * 0,
                effort=np.zeros(0)), JS.__msgtype__))
            if every_step or k in (0, 10):
                # Every other setpoint message carries velocities: two layouts in one topic.
                w.write(c["/setpoint"], ns, ts.serialize_cdr(JS(
                    header=h, name=list(names), position=r[k, order],
                    velocity=np.zeros(2 * (k % 2)), effort=np.zeros(0)), JS.__msgtype__))
            w.write(c["/motor_voltages"], ns, ts.serialize_cdr(
                F64(layout=L(dim=[], data_offset=0), data=v[k]), F64.__msgtype__))
            kvs = [KV(key="requested_v_mp", value=repr(float(2 * v[k, 0]))),
                   KV(key="requested_v_my", value=repr(float(2 * v[k, 1])))]
            if diag_gap == k:
                kvs = [KV(key="note", value="no voltages this time")]
            if odd_values and k == 3:
                kvs.append(KV(key="requested_v_mp", value="1.0"))  # the key twice
            if odd_values and k == 5:
                kvs[1] = KV(key="requested_v_my", value="n/a")  # not a number
            w.write(c["/diagnostics"], ns, ts.serialize_cdr(DA(header=h, status=[DS(
                level=0, name="x", message="", hardware_id="", values=kvs)]), DA.__msgtype__))
    return t, y, r, v


@pytest.mark.parametrize("every_step", [True, False])
def test_reads_a_bag_made_elsewhere(tmp_path, every_step):
    _, y, r, v = _foreign_bag(tmp_path / "bag", every_step=every_step, diag_gap=7)
    for exact in (False, True):
        data = read_run_bag(tmp_path / "bag", exact=exact)
        assert np.array_equal(data.position, y)
        assert np.array_equal(data.setpoint, r)
        assert np.array_equal(data.command, v)
        assert np.all(data.disturbance == 0.0)
        assert data.Ts == pytest.approx(0.02)
        expected = 2 * v
        expected[7] = np.nan
        assert np.array_equal(data.requested, expected, equal_nan=True)


def test_odd_diagnostics_values_fall_back_to_rosbags(tmp_path):
    """A key twice in one message or a value that is not a number: the bulk scan steps
    aside and the per-message path decides (last value wins; not a number is NaN)."""
    _, _, _, v = _foreign_bag(tmp_path / "bag", odd_values=True)
    fast = read_run_bag(tmp_path / "bag")
    exact = read_run_bag(tmp_path / "bag", exact=True)
    assert np.array_equal(fast.requested, exact.requested, equal_nan=True)
    assert fast.requested[3, 0] == 1.0
    assert np.isnan(fast.requested[5, 1])
    assert fast.requested[6, 1] == 2 * v[6, 1]


def test_metrics_of_a_bag_made_elsewhere(tmp_path):
    from experiments.analysis import analyse_bag

    _foreign_bag(tmp_path / "bag")
    _, entry = analyse_bag(tmp_path / "bag")
    assert list(entry["windows"]) == ["full"]
    full = entry["windows"]["full"]
    assert full["samples"] == 50
    assert full["axes"]["pitch"]["step"]["step_time_s"] == pytest.approx(0.2)


def test_time_counts_from_the_first_sample(tmp_path):
    """A bag stamped with wall-clock time is analysed like one stamped from zero."""
    from experiments.analysis import analyse_bag

    _foreign_bag(tmp_path / "zero")
    _foreign_bag(tmp_path / "epoch", origin_ns=1_700_000_000 * 10**9)
    windows = {"w": (0.1, 0.7)}
    _, a = analyse_bag(tmp_path / "zero", windows=windows)
    _, b = analyse_bag(tmp_path / "epoch", windows=windows)
    assert a["windows"] == b["windows"]
    assert a["windows"]["w"]["samples"] == 30


def test_missing_topic_and_not_a_bag(tmp_path):
    with pytest.raises(BagError, match="not a bag directory"):
        read_run_bag(tmp_path / "nothing")
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(tmp_path / "empty", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection("/joint_states", TOPIC_TYPES["/joint_states"], typestore=typestore())
    with pytest.raises(BagError, match="/setpoint"):
        read_run_bag(tmp_path / "empty")


@pytest.mark.parametrize(("positions", "velocities", "field"),
                         [(1, 0, "position"), (2, 1, "velocity")])
def test_joint_states_with_too_few_values_are_refused_by_name(tmp_path, positions,
                                                              velocities, field):
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = typestore()
    T = ts.types
    JS, F64 = T["sensor_msgs/msg/JointState"], T["std_msgs/msg/Float64MultiArray"]
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                      frame_id="")
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = {t: w.add_connection(t, TOPIC_TYPES[t], typestore=ts)
             for t in ("/joint_states", "/setpoint", "/motor_voltages")}
        for k in range(3):
            ns = k * 10_000_000
            w.write(c["/joint_states"], ns, ts.serialize_cdr(JS(
                header=header, name=["pitch", "yaw"], position=np.zeros(positions),
                velocity=np.zeros(velocities), effort=np.zeros(0)), JS.__msgtype__))
            w.write(c["/setpoint"], ns, ts.serialize_cdr(JS(
                header=header, name=["pitch", "yaw"], position=np.zeros(2),
                velocity=np.zeros(0), effort=np.zeros(0)), JS.__msgtype__))
            w.write(c["/motor_voltages"], ns, ts.serialize_cdr(F64(
                layout=T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0),
                data=np.zeros(2)), F64.__msgtype__))
    for exact in (False, True):
        with pytest.raises(BagError, match=f"/joint_states: {field} has"):
            read_run_bag(tmp_path / "bag", exact=exact)


def test_a_bag_is_never_overwritten_and_a_failed_write_leaves_nothing(smoke_out, tmp_path):
    data = read_run_bag(_bag(smoke_out))
    target = tmp_path / "bag"
    target.mkdir()
    with pytest.raises(BagError, match="exists already"):
        write_run_bag(target, data, [{}] * data.command.shape[0])
    shutil.rmtree(target)
    with pytest.raises(BagError, match="diagnostics"):
        write_run_bag(target, data, [{}])
    assert not target.exists()
    bad = [{"x": object()}] * (data.command.shape[0] - 1) + [{"y": 1}]
    write_run_bag(target, data, bad)  # any value is written as its text
    assert read_run_bag(target).command.shape == data.command.shape


def test_bag_setpoints_are_the_players_messages(smoke_out):
    """The bags record what a scenario node publishes (experiments.player)."""
    from rosbags.rosbag2 import Reader

    from experiments.player import ScenarioPlayer
    from experiments.scenario_file import resolve_scenario

    player = ScenarioPlayer(resolve_scenario("smoke"))
    expected = {"/setpoint": [], "/disturbance": []}
    for k in range(player.n_steps + 1):
        for topic, values in player.messages_at(k):
            expected["/" + topic].append((k * 10_000_000, values))
    ts = typestore()
    got = {"/setpoint": [], "/disturbance": []}
    with Reader(_bag(smoke_out)) as reader:
        conns = [c for c in reader.connections if c.topic in got]
        for conn, ns, raw in reader.messages(connections=conns):
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            values = msg.position if conn.topic == "/setpoint" else msg.data
            got[conn.topic].append((ns, tuple(float(v) for v in values)))
    assert got == expected


def test_a_damaged_message_record_is_refused_naming_the_bag(tmp_path):
    """A message record whose length runs past its chunk: the bulk reader steps aside
    (it read the next records as this one's payload) and both paths refuse the bag with a
    BagError that names it."""
    import struct

    from mcap.reader import make_reader

    _foreign_bag(tmp_path / "bag")
    mcap_file = next((tmp_path / "bag").glob("*.mcap"))
    raw = bytearray(mcap_file.read_bytes())
    with open(mcap_file, "rb") as f:
        summary = make_reader(f).get_summary()
    channel = next(c.id for c in summary.channels.values() if c.topic == "/motor_voltages")
    chunk = summary.chunk_indexes[0]
    assert chunk.compression == ""
    index_at = chunk.message_index_offsets[channel]
    (count,) = struct.unpack_from("<I", raw, index_at + 11)
    last = struct.unpack_from(f"<{count // 8}Q", raw, index_at + 15)[-1]
    record_at = chunk.chunk_start_offset + 49 + len(chunk.compression) + last
    assert raw[record_at] == 0x05  # a message record
    struct.pack_into("<Q", raw, record_at + 1, 10**6)
    mcap_file.write_bytes(bytes(raw))
    for exact in (False, True):
        with pytest.raises(BagError, match=r"bag: cannot read bag: .*Truncated record"):
            read_run_bag(tmp_path / "bag", exact=exact)
