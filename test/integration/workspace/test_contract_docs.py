"""The README's graph-contract table names the topics and types of heli_contract.topics."""

from __future__ import annotations

import re
from pathlib import Path

from heli_contract.topics import TOPICS


def test_readme_table_matches_the_contract(repo_root: Path) -> None:
    text = (repo_root / "README.md").read_text(encoding="utf-8")
    section = text.split("## Graph contract", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `(\w+)` \| ([\w/]+) \|", section, flags=re.M)
    assert dict(rows) == {name: t.type for name, t in TOPICS.items()}
    assert [name for name, _ in rows] == list(TOPICS)
