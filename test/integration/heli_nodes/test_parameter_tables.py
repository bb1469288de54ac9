"""The controller nodes' parameter tables are the one source: of the declarations (with
descriptors), of the parameter files under config/ and of docs/controllers.md's tables."""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import pytest
import yaml

from epsac_controller import EpsacConfig
from epsac_controller.node import EpsacNode
from heli_nodes.controller_node import NODE_PARAMETERS
from lqr_controller import LqrConfig
from lqr_controller.node import LqrNode

NODES = {
    "epsac": (EpsacNode, EpsacConfig, "src/epsac_controller/config/epsac.yaml",
              {"mode", "Ts", "output_names", "input_names"}),
    "lqr": (LqrNode, LqrConfig, "src/lqr_controller/config/lqr.yaml",
            {"mode", "Ts", "a_matrix", "b_matrix", "c_matrix", "input_names", "output_names"}),
}


def _flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _same(a: Any, b: Any) -> bool:
    """Equal values of the same ROS 2 parameter types (1 is no 1.0; inf equals inf)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if type(a) is not type(b):
        return False
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize("name", sorted(NODES))
def test_the_table_is_the_node_rows_then_every_configuration_parameter(name):
    node, config, _, _ = NODES[name]
    defaults = config().as_parameters()
    assert [row.name for row in node.TABLE] == [r.name for r in NODE_PARAMETERS] + list(defaults)
    for row in node.TABLE[len(NODE_PARAMETERS):]:
        assert _same(row.default, defaults[row.name]), row.name
    assert node.CONFIG_NAMES == tuple(defaults)
    assert [spec.name for spec in node.PARAMETERS] == [row.name for row in node.TABLE]


@pytest.mark.parametrize("name", sorted(NODES))
def test_descriptors_carry_description_range_and_read_only(name):
    node, _, _, read_only = NODES[name]
    assert {row.name for row in node.TABLE if row.read_only} == read_only
    for row, spec in zip(node.TABLE, node.PARAMETERS, strict=True):
        assert row.description and "{" not in row.description, row.name
        descriptor = spec.descriptor()
        assert descriptor.description == row.description
        assert descriptor.read_only == row.read_only
        if row.range is not None:
            assert isinstance(row.default, int | float) and not isinstance(row.default, bool)
            assert row.range[0] <= row.default <= row.range[1], row.name
            ranges = (descriptor.integer_range if isinstance(row.default, int)
                      else descriptor.floating_point_range)
            assert (ranges[0].from_value, ranges[0].to_value) == row.range
        else:
            assert not descriptor.integer_range and not descriptor.floating_point_range


@pytest.mark.parametrize("name", sorted(NODES))
def test_the_parameter_file_equals_the_table(name, repo_root):
    node, _, path, _ = NODES[name]
    doc = yaml.safe_load((repo_root / path).read_text())
    assert list(doc) == ["/**"]
    values = _flatten(doc["/**"]["ros__parameters"])
    assert list(values) == [row.name for row in node.TABLE]
    for row in node.TABLE:
        assert _same(values[row.name], row.default), (row.name, values[row.name], row.default)


def test_the_docs_tables_are_made_from_the_node_tables(repo_root):
    out = subprocess.run([sys.executable, str(repo_root / "tools/parameter_tables.py"),
                          "--check"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    text = (repo_root / "docs/controllers.md").read_text()
    for node, *_ in NODES.values():
        for row in node.TABLE:
            assert f"| `{row.name}` |" in text, row.name
