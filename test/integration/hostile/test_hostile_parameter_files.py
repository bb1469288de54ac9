"""Hostile ROS 2 parameter files (``--params-file``) for the embedded runtime: billion
laughs, deep nesting, huge arrays and a huge file are refused with a one-line
ParameterFileError naming the file; a node started with one exits 1 with one line; a
seeded fuzz of the shipped demo parameter file either parses or raises
ParameterFileError."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from node_runtime.embedded.parameters import ParameterFileError, load_parameter_file
from node_runtime.execution import _file_parameters

DEMO = Path(__file__).resolve().parents[3] / "src" / "node_runtime" / "config" / "demo.yaml"
FUZZ_CASES = 200

LAUGHS = ("l0: &l0 [" + ", ".join(["lol"] * 10) + "]\n"
          + "".join(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]\n"
                    for i in range(1, 9))
          + "/talker:\n  ros__parameters:\n    period: 0.5\n    x: *l8\n")
HOSTILE = {
    "billion-laughs": (LAUGHS, r"more than \d+ nodes \(aliases expanded\)"),
    "nesting-10k": ("/talker: {ros__parameters: {a: " + "[" * 10_000 + "]" * 10_000 + "}}\n",
                    r"nest"),
    "block-nesting-10k": ("/talker:\n  ros__parameters:\n    a:\n      " + "- " * 10_000 + "1\n",
                          r"nested deeper than"),
    "recursive-alias": ("/talker: {ros__parameters: &a {b: *a}}\n", r"recursive structure"),
    "array-60k": ("/talker:\n  ros__parameters:\n    a: [" + "1, " * 60_000 + "1]\n",
                  r"more than \d+ nodes"),
}


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_hostile_parameter_files_are_refused_in_one_line(tmp_path, kind):
    text, pattern = HOSTILE[kind]
    path = tmp_path / "params.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ParameterFileError, match=rf"parameter file {path} is not valid YAML:"
                                                 rf" .*{pattern}") as err:
        load_parameter_file(path)
    assert "\n" not in str(err.value)
    assert _file_parameters(str(path)) == set()  # the source lookup reads it bounded too


def test_a_huge_parameter_file_is_refused_unread(tmp_path):
    path = tmp_path / "params.yaml"
    with open(path, "wb") as fh:
        fh.write(b"/talker:\n  ros__parameters:\n    period: 0.5\n")
        fh.truncate(16 << 30)  # sparse
    with pytest.raises(ParameterFileError, match=r"longer than \d+ bytes"):
        load_parameter_file(path)


def test_a_node_given_billion_laughs_exits_1_with_one_line(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(LAUGHS, encoding="utf-8")
    env = dict(os.environ, ROS_DOMAIN_ID="231")
    done = subprocess.run([sys.executable, "-m", "node_runtime.demo", "talker", "--ros-args",
                           "--params-file", str(path)], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"talker: cannot start: --params-file {path}: ")
    assert "nodes (aliases expanded)" in lines[0] and "Traceback" not in done.stderr


def test_fuzzed_parameter_files_parse_or_raise_parameter_file_error(tmp_path):
    valid = DEMO.read_bytes()
    path = tmp_path / "params.yaml"
    path.write_bytes(valid)
    assert load_parameter_file(path)
    rng = random.Random(424242)
    refused = 0
    for case in range(FUZZ_CASES):
        buf = bytearray(valid)
        kind = rng.randrange(3)
        if kind == 0:
            for _ in range(rng.randint(1, 4)):
                buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        elif kind == 1:
            del buf[rng.randrange(len(buf)):]
        else:
            at = rng.randrange(len(buf))
            buf[at:at] = bytes(rng.choice(b"[]{}&*!:-,'\"#|>\n \x00\xff") for _ in range(4))
        path.write_bytes(bytes(buf))
        try:
            load_parameter_file(path)
        except ParameterFileError as err:
            refused += 1
            assert "\n" not in str(err), f"case {case}: {err}"
    assert 0 < refused < FUZZ_CASES
