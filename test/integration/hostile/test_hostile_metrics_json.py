"""A hostile metrics.json given to `heli-experiments report DIR`: nesting deep enough to
exhaust the JSON parser's recursion and a 16 GiB (sparse) file are one line and exit 1,
the file named; the file is refused after reading at most the limit."""

from __future__ import annotations

import pytest

from experiments.cli import MAX_METRICS_BYTES, main


@pytest.mark.parametrize("kind,expected", [
    ("deep", "not valid JSON: nested too deeply"),
    ("huge", f"longer than {MAX_METRICS_BYTES} bytes"),
])
def test_a_hostile_metrics_json_is_one_line(tmp_path, capsys, kind, expected):
    path = tmp_path / "metrics.json"
    if kind == "deep":
        path.write_text("[" * 100_000 + "]" * 100_000, encoding="utf-8")
    else:
        with open(path, "wb") as fh:
            fh.write(b'{"runs": {}}')
            fh.truncate(16 << 30)
    assert main(["report", str(tmp_path), "--no-figures"]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("heli-experiments: error: ")
    assert str(path) in lines[0] and expected in lines[0], lines
