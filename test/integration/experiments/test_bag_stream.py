"""Streaming bags (experiments.bag_stream) and their repair (experiments.bag_reindex): a
streamed bag reads as the in-process one; a file cut anywhere (a killed writer) keeps every
complete chunk, is refused by the analysis naming `heli-experiments bag reindex`, and that
command makes it whole for both independent readers."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from experiments.bag import BagError, read_run_bag
from experiments.bag_raw import _mcap_files, _read_mcap_fast
from experiments.bag_reindex import has_summary, reindex_bag, unfinished_reason
from experiments.bag_stream import StreamingBagWriter
from experiments.cli import main
from experiments.paths import ArgumentError, check_bag

FIELDS = ("stamps_ns", "position", "velocity", "setpoint", "disturbance", "command_stamps_ns",
          "command", "requested", "solve_time_s")


def _messages(bag: Path) -> list[tuple[str, str, int, bytes]]:
    """(topic, type, log time, bytes) of every message, in recorded order (rosbags)."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return [(c.topic, c.msgtype, t, bytes(d)) for c, t, d in reader.messages()]


def _mcap_ros2(file: Path) -> list[tuple[str, int]]:
    """(topic, log time) of every message decoded by mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(ch.topic, msg.log_time)
                for _, ch, msg, _ in reader.iter_decoded_messages(log_time_order=False)]


def _stream(messages, path: Path, flush_every: int) -> StreamingBagWriter:
    """``messages`` written through a streaming writer, flushed every ``flush_every``."""
    writer = StreamingBagWriter(path).open()
    for i, (topic, msgtype, log_ns, data) in enumerate(messages):
        writer.write(writer.add_topic(topic, msgtype), log_ns, data)
        if (i + 1) % flush_every == 0:
            writer.flush()
    return writer


@pytest.fixture(scope="module")
def source(smoke_out: Path) -> Path:
    return smoke_out / "bags" / "smoke__selfish-constrained"


def test_a_streamed_bag_reads_as_the_in_process_bag(source, tmp_path):
    messages = _messages(source)
    streamed = tmp_path / "streamed"
    _stream(messages, streamed, flush_every=37).close()
    assert _messages(streamed) == messages
    a, b = read_run_bag(source), read_run_bag(streamed)
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert np.array_equal(x, y, equal_nan=np.issubdtype(x.dtype, np.floating)), f
    meta = [yaml.safe_load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
            for p in (source, streamed)]
    for key in ("version", "storage_identifier", "duration", "starting_time", "message_count",
                "compression_format", "compression_mode"):
        assert meta[0][key] == meta[1][key], key
    topics = [sorted(m["topics_with_message_count"], key=lambda t: t["topic_metadata"]["name"])
              for m in meta]  # connections in order of first message: clock first here
    assert topics[0] == topics[1]
    assert meta[1]["relative_file_paths"] == ["streamed.mcap"]
    assert _read_mcap_fast(_mcap_files(streamed), ["/joint_states"]) is not None  # indexed
    assert _mcap_ros2(streamed / "streamed.mcap") == [(m[0], m[2]) for m in messages]


def test_flush_writes_the_open_chunk_and_maybe_flush_waits_for_the_interval(tmp_path):
    now = [0.0]
    writer = StreamingBagWriter(tmp_path / "b", flush_interval=0.5, clock=lambda: now[0]).open()
    conn = writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    size = writer.file.stat().st_size
    writer.write(conn, 10, b"\x00\x01\x00\x00" + bytes(8))
    assert not writer.maybe_flush() and writer.file.stat().st_size == size  # not yet due
    now[0] = 0.6
    assert writer.maybe_flush() and writer.file.stat().st_size > size
    assert not writer.flush()  # nothing pending
    writer.close()
    assert has_summary(writer.file) and writer.message_count == 1
    with pytest.raises(BagError, match="exists already"):
        StreamingBagWriter(tmp_path / "b")
    with pytest.raises(BagError, match="flush_interval"):
        StreamingBagWriter(tmp_path / "c", flush_interval=0)
    with pytest.raises(BagError, match="not in the ROS 2 Jazzy type store"):
        StreamingBagWriter(tmp_path / "d").open().add_topic("/x", "no_pkg/msg/Nothing")


def test_a_cut_file_keeps_every_complete_chunk_and_reindex_makes_it_whole(source, tmp_path):
    messages = _messages(source)
    writer = _stream(messages, tmp_path / "live", flush_every=50)
    raw = writer.file.read_bytes()
    writer.close()
    # The file as a killed writer leaves it, cut at many points (mid-record included).
    for cut in [*range(0, len(raw), len(raw) // 23), len(raw)]:
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / f"{bag.name}.mcap").write_bytes(raw[:cut])
        assert "heli-experiments bag reindex" in (unfinished_reason(bag) or "")
        if cut < 8:
            with pytest.raises(BagError, match="not an MCAP file"):
                reindex_bag(bag)
            continue
        report = reindex_bag(bag)
        assert unfinished_reason(bag) is None and has_summary(bag / f"{bag.name}.mcap")
        kept = _messages(bag)
        assert report.messages == len(kept) and kept == messages[:len(kept)]
        assert len(kept) % 50 == 0 or len(kept) == len(messages)  # whole chunks only
        assert _mcap_ros2(bag / f"{bag.name}.mcap") == [(m[0], m[2]) for m in kept]
        assert report.kept_bytes <= cut and report.file_bytes == cut
    assert reindex_bag(tmp_path / f"cut{len(raw)}").complete  # the live file, whole


def test_the_analysis_refuses_an_unfinished_bag_naming_reindex(source, tmp_path, capsys):
    messages = _messages(source)
    writer = _stream(messages, tmp_path / "run", flush_every=100)
    writer.flush()
    bag = writer.path  # no close: as after a SIGKILL
    with pytest.raises(ArgumentError, match=r"without metadata\.yaml"):
        check_bag(bag)
    assert main(["metrics", str(bag)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.strip().endswith(f"make it whole with `heli-experiments bag reindex {bag}`")
    # metadata.yaml present, but the MCAP file has no summary
    shutil.copy(source / "metadata.yaml", bag / "metadata.yaml")
    with pytest.raises(BagError, match=r"has no MCAP summary.*heli-experiments bag reindex"):
        read_run_bag(bag)
    assert main(["bag", "reindex", str(bag)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"reindexed {bag}: {len(messages)} messages (/clock 201,")
    assert main(["metrics", str(bag)]) == 0
    assert "ISE" in capsys.readouterr().out
    assert read_run_bag(bag).stamps_ns.size == 201


def test_bag_reindex_refusals_are_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk.mcap").write_bytes(b"not an mcap file at all")
    cases = [(tmp_path / "none", "not a bag directory (no such directory)"),
             (tmp_path / "empty", "no .mcap file in it, so nothing to reindex"),
             (tmp_path / "junk", "not an MCAP file (no MCAP magic at the start)")]
    for path, needle in cases:
        assert main(["bag", "reindex", str(path)]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("heli-experiments: error: ") and \
            needle in err, err
