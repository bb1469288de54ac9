"""Hostile bag directories: MCAP files with a record length of 2^63, chunks that claim or
expand to gigabytes (zstd and lz4 bombs), metadata.yaml naming files outside the bag or
built to hurt the YAML reader, run.yaml likewise, a CDR payload whose sequence length
exceeds its bytes. Every reader (read_run_bag both ways, read_bag for playback, reindex)
refuses with a one-line BagError naming the file; `heli-experiments` prints that line
and exits 1; the bombs are refused under an address-space limit far below what they
expand to. Seeded fuzz of a valid bag's MCAP file and metadata.yaml: BagError or a read,
nothing else."""

from __future__ import annotations

import os
import random
import re
import shutil
import struct
import subprocess
import sys
import zlib
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from experiments.bag_common import BagError
from experiments.bag_reader import read_run_bag
from experiments.bag_reindex import reindex_bag
from experiments.bag_stream import StreamingBagWriter
from experiments.bag_writer import write_run_bag
from experiments.mcap_bounds import MAX_CHUNK_BYTES, check_mcap_file
from experiments.playback import read_bag
from experiments.rundata import RunData

MAGIC = b"\x89MCAP0\r\n"
GIB = 1 << 30
FUZZ_MCAP = 80
FUZZ_METADATA = 80
FUZZ_RUN_YAML = 80
FUZZ_REINDEX = 40


def _run(n: int = 40) -> RunData:
    stamps = np.arange(n, dtype=np.int64) * 10_000_000
    t = stamps * 1e-9
    pos = np.stack([0.1 * t, -0.2 * t], axis=1)
    return RunData(stamps, pos, pos * 0, pos * 0 + 0.1, pos * 0, stamps[:-1].copy(),
                   np.ones((n - 1, 2)), np.ones((n - 1, 2)), np.full(n - 1, 1e-4))


@pytest.fixture(scope="module")
def valid_bag(tmp_path_factory) -> Path:
    """A small valid bag written by the project's writer (one uncompressed chunk)."""
    path = tmp_path_factory.mktemp("valid") / "bag"
    write_run_bag(path, _run(), [{"requested_v_mp": 1.0, "requested_v_my": 1.0,
                                  "solve_time_s": 1e-4}] * 39)
    return path


@pytest.fixture
def bag(valid_bag, tmp_path) -> Path:
    """A fresh copy of the valid bag to damage."""
    out = tmp_path / "bag"
    shutil.copytree(valid_bag, out)
    return out


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def _records(raw: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of each top-level record."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(raw):
        op, length = struct.unpack_from("<BQ", raw, pos)
        out.append((pos, op, length))
        if op == 0x02:
            break
        pos += 9 + length
    return out


def _refused_everywhere(bag: Path, pattern: str) -> None:
    """read_run_bag (fast and exact) and read_bag refuse ``bag`` with ``pattern``."""
    for read in (lambda: read_run_bag(bag), lambda: read_run_bag(bag, exact=True),
                 lambda: read_bag(bag)):
        with pytest.raises(BagError, match=pattern) as err:
            read()
        assert "\n" not in str(err.value)


def test_the_valid_bag_reads(valid_bag):
    assert read_run_bag(valid_bag).stamps_ns.size == 40
    check_mcap_file(_mcap(valid_bag))


@pytest.mark.parametrize("length", [2**63, 2**64 - 1, 2**40])
def test_a_record_length_past_the_file_is_refused(bag, length):
    file = _mcap(bag)
    raw = bytearray(file.read_bytes())
    at = next(pos for pos, op, _ in _records(bytes(raw)) if op == 0x06)  # the chunk
    struct.pack_into("<Q", raw, at + 1, length)
    file.write_bytes(bytes(raw))
    _refused_everywhere(bag, rf"{file.name}: the record at byte {at} \(opcode 0x06\) claims"
                             rf" {length} bytes, past the end of the file")
    report = reindex_bag(bag)  # the repair tool keeps what comes before it
    assert report.problem == f"a record of {length} bytes at byte {at} is cut off"


def test_a_summary_record_length_of_2_63_is_refused(bag):
    file = _mcap(bag)
    raw = bytearray(file.read_bytes())
    at = next(pos for pos, op, _ in _records(bytes(raw)) if op == 0x08)  # a chunk index
    struct.pack_into("<Q", raw, at + 1, 2**63)
    file.write_bytes(bytes(raw))
    _refused_everywhere(bag, r"claims 9223372036854775808 bytes, past the end of the file")


def test_a_chunk_claiming_a_terabyte_uncompressed_is_refused(bag):
    file = _mcap(bag)
    raw = bytearray(file.read_bytes())
    at = next(pos for pos, op, _ in _records(bytes(raw)) if op == 0x06)
    struct.pack_into("<Q", raw, at + 9 + 16, 1 << 40)  # uncompressed_size
    file.write_bytes(bytes(raw))
    _refused_everywhere(bag, rf"chunk at byte {at}: claims {1 << 40} uncompressed bytes, more"
                             rf" than the {MAX_CHUNK_BYTES} accepted")


def test_a_chunk_index_naming_a_huge_compressed_size_is_refused(bag):
    """rosbags reads a chunk's bytes by its chunk index's compressed_size: checked too."""
    file = _mcap(bag)
    raw = bytearray(file.read_bytes())
    at, _, length = next(r for r in _records(bytes(raw)) if r[1] == 0x08)
    struct.pack_into("<Q", raw, at + 9 + length - 16, 2**62)  # compressed_size
    file.write_bytes(bytes(raw))
    _refused_everywhere(bag, rf"the chunk index at byte {at}: its sizes or compression")


# -- decompression bombs ----------------------------------------------------------------

def zstd_rle_bomb(expanded: int, declare: bool) -> bytes:
    """A zstd frame of RLE blocks (4 bytes per 128 KiB of zeros) that expands to
    ``expanded`` bytes; ``declare``: with the content size in its header."""
    block = 128 * 1024
    assert expanded % block == 0
    head = struct.pack("<I", 0xFD2FB528)
    head += bytes([0xE0]) + struct.pack("<Q", expanded) if declare else bytes([0x00, 0x38])
    blocks = [struct.pack("<I", (block << 3) | (1 << 1))[:3] + b"\0"] * (expanded // block)
    last = blocks[-1]
    blocks[-1] = struct.pack("<I", (block << 3) | (1 << 1) | 1)[:3] + last[3:]
    return head + b"".join(blocks)


def lz4_bomb(expanded: int) -> bytes:
    """Concatenated lz4 frames of 4 MiB of zeros each, ``expanded`` bytes in all."""
    import lz4.frame

    frame = lz4.frame.compress(bytes(4 << 20))
    return frame * (expanded // (4 << 20))


def chunk_record(compression: str, data: bytes, uncompressed_size: int) -> bytes:
    body = struct.pack("<QQQI", 0, 0, uncompressed_size, 0)
    body += struct.pack("<I", len(compression)) + compression.encode()
    body += struct.pack("<Q", len(data)) + data
    return struct.pack("<BQ", 0x06, len(body)) + body


def mcap_with(records: bytes) -> bytes:
    """Magic, a ros2 header, ``records``, a footer without summary, magic."""
    profile = b"ros2"
    header_body = struct.pack("<I", len(profile)) + profile + struct.pack("<I", 0)
    header = struct.pack("<BQ", 0x01, len(header_body)) + header_body
    footer = struct.pack("<BQQQI", 0x02, 20, 0, 0, 0)
    return MAGIC + header + records + footer + MAGIC


BOMBS = {
    # name: (compression, data, claimed uncompressed size)
    "zstd-declares-4GiB": ("zstd", zstd_rle_bomb(4 * GIB, declare=True), 1000),
    "zstd-expands-4GiB": ("zstd", zstd_rle_bomb(4 * GIB, declare=False), 1000),
    "lz4-expands-1GiB": ("lz4", lz4_bomb(GIB), 1000),
}


@pytest.mark.parametrize("name", sorted(BOMBS))
def test_a_decompression_bomb_is_refused(bag, name):
    compression, data, claimed = BOMBS[name]
    file = _mcap(bag)
    file.write_bytes(mcap_with(chunk_record(compression, data, claimed)))
    assert len(data) < 5 << 20  # megabytes on disk, gigabytes expanded
    refusal = rf"(decompresses to|its zstd frame declares \d+ bytes,) more than the {claimed}"
    _refused_everywhere(bag, rf"{file.name}: chunk at byte \d+: {refusal} bytes it claims")
    report = reindex_bag(bag)  # keeps what is whole: nothing of the bomb
    assert report.messages == 0 and re.search(refusal, report.problem or "")


def test_a_bomb_is_refused_by_the_cli_under_a_512_mib_address_space_limit(bag, tmp_path):
    """`heli-experiments metrics` in a process that cannot map more than its imports and
    512 MiB: the 4 GiB zstd bomb that declares its size is one line and exit 1."""
    compression, data, claimed = BOMBS["zstd-declares-4GiB"]
    _mcap(bag).write_bytes(mcap_with(chunk_record(compression, data, claimed)))
    script = (
        "import resource, sys\n"
        "import numpy, rosbags.rosbag2, zstandard, lz4.frame, mcap.reader, yaml\n"
        "import experiments.cli, experiments.bag_reader, experiments.metrics\n"
        "used = int(open('/proc/self/statm').read().split()[0]) * resource.getpagesize()\n"
        "limit = used + (512 << 20)\n"
        "resource.setrlimit(resource.RLIMIT_AS, (limit, limit))\n"
        "sys.exit(experiments.cli.main(sys.argv[1:]))\n")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", script, "metrics", str(bag)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("heli-experiments: error: "), done.stderr
    assert "its zstd frame declares 4294967296 bytes, more than the 1000 bytes it" in lines[0]
    assert "Traceback" not in done.stderr


# -- metadata.yaml ----------------------------------------------------------------------

def _set_files(bag: Path, names: list[str]) -> None:
    import yaml

    meta = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = names
    for entry in info.get("files", []):
        entry["path"] = names[0]
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta), encoding="utf-8")


@pytest.mark.parametrize("name", ["../outside.mcap", "/etc/passwd", "sub/../../x.mcap", "..",
                                  "C:\\x.mcap", "a\\..\\..\\x.mcap"])
def test_metadata_paths_escaping_the_bag_are_refused(bag, name):
    shutil.copy(_mcap(bag), bag.parent / "outside.mcap")
    _set_files(bag, [name])
    _refused_everywhere(bag, r"metadata\.yaml: relative_file_paths: .* is not a file name in"
                             r" the bag directory")


def test_a_metadata_path_that_is_a_symlink_out_of_the_bag_is_refused(bag):
    outside = bag.parent / "outside.mcap"
    file = _mcap(bag)
    shutil.move(file, outside)
    file.symlink_to(outside)
    _refused_everywhere(bag, rf"relative_file_paths: '{file.name}' leads out of the bag"
                             r" directory")


LAUGHS = ("l0: &l0 [" + ", ".join(["lol"] * 10) + "]\n"
          + "".join(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]\n"
                    for i in range(1, 9)))


@pytest.mark.parametrize("kind,text,pattern", [
    ("billion-laughs", LAUGHS + "rosbag2_bagfile_information: *l8\n", r"nodes \(aliases"),
    ("nesting-10k", "a: " + "[" * 10_000 + "]" * 10_000 + "\n", r"nest"),
    ("array", "a: [" + "0, " * 60_000 + "0]\n", r"more than \d+ nodes"),
    ("recursive-alias", "rosbag2_bagfile_information: &a {files: *a}\n", r"recursive structure"),
])
def test_hostile_metadata_yaml_is_refused(bag, kind, text, pattern):
    (bag / "metadata.yaml").write_text(text, encoding="utf-8")
    if kind == "array":  # the slowest to refuse (its 50k nodes are parsed): one reader
        with pytest.raises(BagError, match=rf"metadata\.yaml: refused: .*{pattern}"):
            read_run_bag(bag)
    else:
        _refused_everywhere(bag, rf"metadata\.yaml: refused: .*{pattern}")


def test_a_huge_metadata_yaml_is_refused_unread(bag):
    with open(bag / "metadata.yaml", "r+b") as fh:
        fh.truncate(32 << 30)  # sparse
    _refused_everywhere(bag, r"metadata\.yaml: refused: longer than \d+ bytes")


def test_hostile_run_yaml_is_refused(bag):
    (bag / "run.yaml").write_text(LAUGHS, encoding="utf-8")
    with pytest.raises(BagError, match=r"run\.yaml: not valid YAML: more than \d+ nodes"):
        read_run_bag(bag)
    (bag / "run.yaml").write_text("- a list\n", encoding="utf-8")
    with pytest.raises(BagError, match=r"run\.yaml: expected a mapping .*, got list"):
        read_run_bag(bag)


def test_fuzzed_run_yaml_reads_or_raises_bag_error(valid_bag, tmp_path):
    from experiments.recording import write_run_yaml

    bag = tmp_path / "bag"
    shutil.copytree(valid_bag, bag)
    smoke = Path(__file__).resolve().parents[3] / "src/experiments/config/scenarios/smoke.yaml"
    import yaml

    write_run_yaml(bag, {"scenario": yaml.safe_load(smoke.read_text(encoding="utf-8")),
                         "controller": "lqr"}, "run.yaml of the fuzz")
    original = (bag / "run.yaml").read_bytes()
    read_run_bag(bag)
    rng = random.Random(zlib.crc32(b"run.yaml"))
    assert _fuzz_file_in_place(bag, "run.yaml", original, rng, FUZZ_RUN_YAML) > 0


# -- CDR --------------------------------------------------------------------------------

def _names_count_at(payload: bytes) -> int:
    """Offset of a JointState payload's name count (after stamp and frame_id)."""
    (frame_len,) = struct.unpack_from("<I", payload, 12)
    end = 16 + frame_len
    return end + (-(end - 4)) % 4


@pytest.mark.parametrize("field", ["name", "position"])
def test_a_cdr_sequence_longer_than_its_payload_is_refused(valid_bag, tmp_path, field):
    """One /joint_states message claims 2^32-1 names (or positions): both decoding paths
    refuse the bag naming the topic and message, without allocating for the count."""
    from rosbags.rosbag2 import Reader

    out = tmp_path / "bag"
    writer = StreamingBagWriter(out).open()
    conns: dict[str, object] = {}
    with Reader(valid_bag) as reader:
        for i, (conn, ns, data) in enumerate(reader.messages()):
            payload = bytearray(data)
            if conn.topic == "/joint_states" and i > 20 and "bad" not in conns:
                at = _names_count_at(bytes(payload))
                if field == "position":  # past the two names
                    at += 4
                    for _ in range(2):
                        (n,) = struct.unpack_from("<I", payload, at)
                        at += 4 + n
                        at += (-(at - 4)) % 4
                struct.pack_into("<I", payload, at, 0xFFFFFFFF)
                conns["bad"] = True
            if conn.topic not in conns:
                conns[conn.topic] = writer.add_topic(conn.topic, conn.msgtype)
            writer.write(conns[conn.topic], ns, bytes(payload))
    writer.close()
    for exact in (False, True):
        with pytest.raises(BagError, match=r"/joint_states: message \d+ is not valid CDR of"
                                           r" sensor_msgs/msg/JointState: .*4294967295"):
            read_run_bag(out, exact=exact)


# -- the CLI ----------------------------------------------------------------------------

def test_the_cli_prints_one_line_and_exits_1_for_each_kind(bag, tmp_path):
    """A record of 2^63 bytes, a path out of the bag, billion laughs in metadata.yaml."""
    cases = []
    file = _mcap(bag)
    raw = bytearray(file.read_bytes())
    at = next(pos for pos, op, _ in _records(bytes(raw)) if op == 0x06)
    struct.pack_into("<Q", raw, at + 1, 2**63)
    long_record = tmp_path / "long" / "bag"
    shutil.copytree(bag, long_record)
    _mcap(long_record).write_bytes(bytes(raw))
    cases.append((long_record, "past the end of the file"))
    escape = tmp_path / "escape" / "bag"
    shutil.copytree(bag, escape)
    _set_files(escape, ["../../bag.mcap"])
    cases.append((escape, "is not a file name in the bag directory"))
    laughs = tmp_path / "laughs" / "bag"
    shutil.copytree(bag, laughs)
    (laughs / "metadata.yaml").write_text(LAUGHS, encoding="utf-8")
    cases.append((laughs, "nodes (aliases expanded)"))
    cli = Path(sys.executable).with_name("heli-experiments")
    for path, expected in cases:
        done = subprocess.run([str(cli), "metrics", str(path)], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 1, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and expected in lines[0] and str(path) in lines[0], done.stderr


# -- fuzz -------------------------------------------------------------------------------

def _damage(data: bytes, rng: random.Random) -> bytes:
    buf = bytearray(data)
    kind = rng.randrange(4)
    if kind == 0:  # flipped bytes
        for _ in range(rng.randint(1, 8)):
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
    elif kind == 1:  # cut
        del buf[rng.randrange(len(buf)):]
    elif kind == 2:  # a random u64 somewhere (a length, an offset)
        at = rng.randrange(max(1, len(buf) - 8))
        struct.pack_into("<Q", buf, at, rng.choice([2**63, 2**64 - 1, 2**32, rng.getrandbits(64)]))
    else:  # a slice repeated
        a = rng.randrange(len(buf))
        b = min(len(buf), a + rng.randint(1, 256))
        buf[b:b] = buf[a:b] * rng.randint(1, 8)
    return bytes(buf)


def _fuzz_file_in_place(bag: Path, name: str, original: bytes, rng: random.Random,
                        cases: int) -> int:
    """Write ``cases`` damaged copies of ``original`` to ``bag / name`` in turn, reading the
    bag after each: it reads or raises a one-line ``BagError``. Returns the refusals."""
    refused = 0
    for case in range(cases):
        (bag / name).write_bytes(_damage(original, rng))
        try:
            read_run_bag(bag)
        except BagError as err:
            refused += 1
            assert "\n" not in str(err), f"case {case}: {err}"
    return refused


def test_fuzzed_mcap_files_read_or_raise_bag_error(valid_bag, tmp_path):
    original = _mcap(valid_bag).read_bytes()
    rng = random.Random(20261221)
    refused = 0
    for case in range(FUZZ_MCAP):
        bag = tmp_path / f"case{case}"
        shutil.copytree(valid_bag, bag)
        _mcap(bag).write_bytes(_damage(original, rng))
        reads = [partial(read_run_bag, bag)]
        if case % 4 == 0:  # also the exact decoder and playback's reader
            reads += [partial(read_run_bag, bag, exact=True), partial(read_bag, bag)]
        for read in reads:
            try:
                read()
            except BagError as err:
                refused += 1
                assert "\n" not in str(err), f"case {case}: {err}"
        shutil.rmtree(bag)
    assert refused > 0


def test_fuzzed_metadata_yaml_reads_or_raises_bag_error(valid_bag, tmp_path):
    original = (valid_bag / "metadata.yaml").read_bytes()
    rng = random.Random(zlib.crc32(b"metadata"))
    bag = tmp_path / "bag"
    shutil.copytree(valid_bag, bag)
    assert _fuzz_file_in_place(bag, "metadata.yaml", original, rng, FUZZ_METADATA) > 0


def test_reindex_never_follows_a_path_out_of_the_bag(bag):
    """`bag reindex` on a bag whose metadata.yaml names ../outside.mcap: the file outside
    is left alone, the bag's own MCAP file is rebuilt and named."""
    outside = bag.parent / "outside.mcap"
    outside.write_bytes(b"not touched")
    _set_files(bag, ["../outside.mcap"])
    report = reindex_bag(bag)
    assert outside.read_bytes() == b"not touched"
    assert report.file == _mcap(bag) and report.messages > 0
    assert read_run_bag(bag).stamps_ns.size == 40


def test_fuzzed_mcap_files_reindex_or_raise_bag_error(valid_bag, tmp_path):
    """`bag reindex` keeps what is whole of a damaged file, or refuses it: never another
    exception, and what it writes reads (or is refused) as a bag."""
    original = _mcap(valid_bag).read_bytes()
    rng = random.Random(1221)
    rebuilt = 0
    for case in range(FUZZ_REINDEX):
        bag = tmp_path / f"case{case}"
        shutil.copytree(valid_bag, bag)
        _mcap(bag).write_bytes(_damage(original, rng))
        try:
            reindex_bag(bag)
            rebuilt += 1
            read_run_bag(bag)
        except BagError as err:
            assert "\n" not in str(err), f"case {case}: {err}"
        shutil.rmtree(bag)
    assert rebuilt > 0
