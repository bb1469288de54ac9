#!/usr/bin/env python3
"""The controller nodes' parameter tables in docs/controllers.md, made from the nodes'
own tables (``EpsacNode.TABLE``, ``LqrNode.TABLE``: the one source).

    .venv/bin/python tools/parameter_tables.py           # rewrite the tables in the doc
    .venv/bin/python tools/parameter_tables.py --check   # exit 1 if the doc differs

Each table stands between ``<!-- parameter-table: EXECUTABLE -->`` and
``<!-- end parameter-table -->``; the test suite runs ``--check``.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

DOC = Path(__file__).resolve().parents[1] / "docs" / "controllers.md"
BLOCK = re.compile(r"(<!-- parameter-table: (\w+) -->\n)(.*?)(<!-- end parameter-table -->)",
                   re.S)


def _tables() -> dict[str, Any]:
    from epsac_controller.node import EpsacNode
    from lqr_controller.node import LqrNode

    return {"epsac_node": EpsacNode.TABLE, "lqr_node": LqrNode.TABLE}


def _value(value: Any) -> str:
    """A default as a parameter file writes it (YAML: ``.inf``, ``true``, ``[1, 2]``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return str(value)


def render(rows: Iterable[Any]) -> str:
    """A Markdown table of parameter rows (:class:`heli_contract.parameters.ParameterInfo`)."""
    from node_runtime.parameter_table import type_name

    lines = ["| parameter | type | default | range | run time | description |",
             "|---|---|---|---|---|---|"]
    for row in rows:
        span = f"[{_value(row.range[0])}, {_value(row.range[1])}]" if row.range else ""
        change = "read-only" if row.read_only else "changeable"
        description = row.description.replace("|", "\\|")
        lines.append(f"| `{row.name}` | {type_name(row.default)} | `{_value(row.default)}` | "
                     f"{span} | {change} | {description} |")
    return "\n".join(lines) + "\n"


def updated(text: str) -> str:
    """``text`` with every parameter-table block made from its node's table."""
    tables = _tables()
    seen = set()

    def block(match: re.Match[str]) -> str:
        name = match.group(2)
        if name not in tables:
            raise SystemExit(f"parameter_tables.py: {DOC.name}: unknown executable {name!r} "
                             f"(known: {', '.join(tables)})")
        seen.add(name)
        return match.group(1) + render(tables[name]) + match.group(4)

    out = BLOCK.sub(block, text)
    missing = sorted(set(tables) - seen)
    if missing:
        raise SystemExit(f"parameter_tables.py: {DOC.name} has no block "
                         f"'<!-- parameter-table: {missing[0]} -->'")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when the doc's tables differ from the nodes' tables")
    args = parser.parse_args(argv)
    text = DOC.read_text(encoding="utf-8")
    new = updated(text)
    if args.check:
        if new != text:
            print(f"parameter_tables.py: the tables in {DOC} differ from the nodes' tables; "
                  "run .venv/bin/python tools/parameter_tables.py", file=sys.stderr)
            return 1
        return 0
    if new != text:
        DOC.write_text(new, encoding="utf-8")
        print(f"parameter_tables.py: updated {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
