"""The recorder's and the player's parameter tables: --help lists them without starting
anything, and docs/experiments.md names every parameter with its default."""

from __future__ import annotations

import re

import pytest

from experiments import bag_player, recorder_node
from node_runtime.parameter_table import format_value


@pytest.mark.parametrize("module", [recorder_node, bag_player], ids=lambda m: m.__name__)
def test_help_lists_every_parameter(module, capsys):
    assert module.main([module.__name__.rsplit(".", 1)[1], "--help"]) == 0
    out = capsys.readouterr().out
    for row in module.TABLE:
        assert re.search(rf"^  {re.escape(row.name)}\s", out, re.M), row.name


@pytest.mark.parametrize("module", [recorder_node, bag_player], ids=lambda m: m.__name__)
def test_the_docs_name_every_parameter_and_its_default(module, repo_root):
    text = (repo_root / "docs" / "experiments.md").read_text(encoding="utf-8")
    section = text.split("## Recording the graph", 1)[1]
    part = section.split(f"### {module.__name__.rsplit('.', 1)[1]}", 1)[1].split("###", 1)[0]
    rows = [line for line in part.splitlines() if line.startswith("| `")]
    for row in module.TABLE:
        line = next((r for r in rows if f"`{row.name}`" in r.split("|")[1]), None)
        assert line is not None, row.name
        if not isinstance(row.default, list) or len(row.default) == 1:
            assert f"`{format_value(row.default)}`" in line, (row.name, line)
