"""The shared bounded YAML loader (heli_contract.bounded_yaml): what safe_load accepts, it
accepts; deep nesting, alias expansion (billion laughs), huge collections and huge files
are refused with a YamlLimitError (a yaml.YAMLError, with the line) before they are built."""

from __future__ import annotations

import os

import pytest
import yaml

from heli_contract.bounded_yaml import (
    MAX_BYTES,
    MAX_DEPTH,
    MAX_NODES,
    YamlLimitError,
    compose_yaml,
    load_yaml,
    read_yaml_file,
)


def laughs(levels: int = 9, fanout: int = 10) -> str:
    """The billion laughs document: each level a list of ``fanout`` aliases of the one
    below (10^9 leaves for 9 levels), a few hundred bytes of text."""
    lines = ["l0: &l0 [" + ", ".join(["lol"] * fanout) + "]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * fanout) + "]")
    return "\n".join(lines) + "\n"


def test_what_safe_load_reads_it_reads_the_same():
    text = ("a: 1\nb: [1.5, -2e-3, .inf, true, null, ~, 2001-12-14]\nc: {d: 'x', e: [[1, 2]]}\n"
            "anchor: &x {k: [1, 2, 3]}\nalias: *x\nmerged: {<<: *x, extra: 1}\n")
    assert load_yaml(text) == yaml.safe_load(text)
    assert load_yaml("") is None
    node = compose_yaml("a:\n  b: 1\n")
    assert node is not None and node.value[0][1].value[0][0].start_mark.line == 1


def test_billion_laughs_is_refused_before_expanding():
    text = laughs()
    assert len(text) < 1000
    with pytest.raises(YamlLimitError, match=rf"more than {MAX_NODES} nodes \(aliases expanded\)"
                                             r" \(line \d+\)"):
        load_yaml(text)
    with pytest.raises(yaml.YAMLError):  # every reader's `except yaml.YAMLError` catches it
        compose_yaml(text)


@pytest.mark.parametrize("text", ["&a [*a]", "a: &a {b: *a}", "x: &a [1, {y: [2, *a]}]"])
def test_a_recursive_alias_is_refused(text):
    """safe_load builds a structure containing itself; every walk of it would not end."""
    assert yaml.safe_load(text)  # what the loader refuses
    with pytest.raises(YamlLimitError, match=r"the alias \*a refers to a collection that"
                                             r" contains it"):
        load_yaml(text)


def test_aliases_within_the_limit_are_accepted():
    data = load_yaml(laughs(levels=3, fanout=10))  # 1000 leaves
    assert len(data["l2"]) == 10 and data["l2"][0][0] == ["lol"] * 10


@pytest.mark.parametrize("text", [
    "[" * 10_000 + "]" * 10_000,                                   # flow sequences
    "{a: " * 10_000 + "1" + "}" * 10_000,                          # flow mappings
    "- " * 10_000 + "x",                                           # compact block sequences
    "".join(" " * i + "a:\n" for i in range(1000)),               # block mappings (1000)
], ids=["flow-seq", "flow-map", "block-seq", "block-map"])
def test_ten_thousand_levels_of_nesting_are_refused(text):
    """libyaml's scanner refuses deep flow nesting itself; the composer refuses the rest."""
    with pytest.raises(yaml.YAMLError, match=r"nested deeper than|maximum nesting depth"):
        load_yaml(text)


def test_nesting_up_to_the_limit_is_accepted():
    assert load_yaml("[" * MAX_DEPTH + "]" * MAX_DEPTH) is not None
    with pytest.raises(YamlLimitError, match=rf"nested deeper than {MAX_DEPTH} levels"):
        load_yaml("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1))


def test_a_huge_collection_is_refused():
    text = "[" + "0," * (MAX_NODES + 10) + "]"
    with pytest.raises(YamlLimitError, match="more than"):
        load_yaml(text)
    with pytest.raises(YamlLimitError, match="more than 10 nodes"):
        load_yaml("[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]", max_nodes=10)


def test_text_longer_than_the_limit_is_refused():
    with pytest.raises(YamlLimitError, match="longer than 100 bytes"):
        load_yaml("a: " + "x" * 100, max_bytes=100)
    with pytest.raises(YamlLimitError, match="longer than 10 bytes"):
        load_yaml("é" * 6, max_bytes=10)  # 12 bytes in UTF-8


def test_a_huge_file_is_refused_unread(tmp_path):
    """A 64 GiB (sparse) file: only MAX_BYTES + 1 bytes are read before it is refused."""
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:
        fh.truncate(64 << 30)
    with pytest.raises(YamlLimitError, match=f"longer than {MAX_BYTES} bytes"):
        read_yaml_file(big)
    small = tmp_path / "small.yaml"
    small.write_text("a: 1\n", encoding="utf-8")
    assert read_yaml_file(small) == "a: 1\n"
    os.remove(big)
