"""metrics.json's table2 list and the report's comparison with the paper's Table II."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments.analysis import TABLE2_CONTROLLERS, metrics_document, table2_entries
from experiments.metrics import run_metrics
from experiments.report import ordering, portable_command, render_report

LIMITS = {"v_min": (0.0, -10.0), "v_max": (20.0, 10.0)}


def _entry(make_run, controller, pitch_err, yaw_err, scenario="exp2_constrained"):
    """A run entry whose errors after the yaw step at 1 s are given constants."""
    t = np.arange(301) * 0.01
    r = np.zeros((301, 2))
    r[100:, 1] = 0.5
    y = r.copy()
    y[100:200, 0] -= pitch_err
    y[100:200, 1] -= yaw_err
    windows = {"table2": (1.0, 2.0), "full": (0.0, 3.0)}
    return {
        "bag": f"bags/{scenario}__{controller}", "scenario": scenario, "controller": controller,
        "controller_type": "epsac", "label": controller, "plant_parameter_set": "identified",
        "Ts": 0.01, "duration": 3.0, "samples": 301, "limits": {"v_min": [0, -10],
                                                                 "v_max": [20, 10]},
        "events": [{"at": 1.0, "kind": "setpoint", "axis": "yaw", "value": 0.5}],
        "table2_window": "table2", "zoom_window": "table2", "solve_time_s": None,
        "windows": run_metrics(make_run(t, y, r), windows, **LIMITS),
    }


@pytest.fixture
def doc(make_run):
    # ISE: con-sol < con-self < clip; IAE/ITAE: con-self < con-sol < clip (the paper's).
    errors = {"solidary-clipping": (0.1, 0.5), "selfish-constrained": (0.0, 0.5),
              "solidary-constrained": (0.2, 0.38)}
    entries = [(f"exp2_constrained__{c}", _entry(make_run, c, *errors[c])) for c in errors]
    return metrics_document(entries, command="test")


def test_table2_list_has_the_issue_fields(doc):
    rows = doc["table2"]
    assert [r["controller"] for r in rows] == list(TABLE2_CONTROLLERS)
    for r in rows:
        assert r["run"] == f"exp2_constrained__{r['controller']}"
        assert r["window"] == [1.0, 2.0]
        assert set(r) >= {"controller", "run", "ISE", "IAE", "ITAE", "window"}
    # 100 samples of constant error: ISE = 100 (ep² + ey²), IAE = 100 (ep + ey) (paper sums).
    clip = rows[0]
    assert clip["ISE"] == pytest.approx(100 * (0.1**2 + 0.5**2))
    assert clip["IAE"] == pytest.approx(100 * 0.6)
    assert clip["ITAE"] == pytest.approx(0.6 * np.sum(1.0 + np.arange(100) * 0.01))
    json.dumps(doc, allow_nan=False)  # machine-readable: plain JSON, no NaN


def test_report_compares_orderings_and_ratios(doc):
    text = render_report(doc, figures=["figures/a.png"], command="cmd --out X")
    assert "Made by `cmd --out X`" in text
    assert "**All three orderings equal the paper's.**" in text
    # clipping/selfish ISE = (0.1² + 0.5²) / 0.5² = 1.040 (paper 1.052); clipping/solidary
    # ISE = 0.26 / (0.2² + 0.38²) = 1.410 (paper 1.085).
    assert "| ISE | 1.040 | 1.052 | -0.012 | 1.410 | 1.085 | +0.325 |" in text
    assert "Every ratio is within " in text
    assert "[figures/a.png](figures/a.png)" in text
    assert "4.9713" in text  # the paper's value beside ours


def test_report_says_when_an_ordering_differs(make_run):
    errors = {"solidary-clipping": (0.0, 0.1), "selfish-constrained": (0.0, 0.5),
              "solidary-constrained": (0.2, 0.38)}
    entries = [(f"exp2_constrained__{c}", _entry(make_run, c, *errors[c])) for c in errors]
    text = render_report(metrics_document(entries))
    assert "**Not every ordering equals the paper's**" in text
    assert "**no**" in text


def test_table2_needs_the_table2_window(make_run):
    e = _entry(make_run, "solidary-clipping", 0.1, 0.5)
    e["table2_window"] = None
    assert table2_entries({"a": e}) == []


def test_ordering():
    assert ordering({"a": 3.0, "b": 1.0, "c": 2.0}) == ["b", "c", "a"]


def test_report_flags_ties(make_run):
    """Identical responses (constraints inactive): the ordering is noise and says so."""
    entries = [(f"exp2_constrained__{c}", _entry(make_run, c, 0.0, 0.02))
               for c in TABLE2_CONTROLLERS]
    text = render_report(metrics_document(entries))
    assert "Ties (within 1e-6, relative) in ISE, IAE, ITAE" in text


@pytest.mark.parametrize(("command", "expected"), [
    ("heli-experiments reproduce --out /home/me/res", "heli-experiments reproduce --out DIR"),
    ("heli-experiments reproduce --out=/home/me/res", "heli-experiments reproduce --out=DIR"),
    ("heli-experiments metrics /home/me/res/bags/a /srv/other/b",
     "heli-experiments metrics DIR/bags/a …/b"),
    ("heli-experiments run /home/me/s.yaml --out out/s",
     "heli-experiments run …/s.yaml --out out/s"),
    ("heli-experiments run 'my scenario.yaml' --out DIR", "heli-experiments run"
     " 'my scenario.yaml' --out DIR"),
])
def test_portable_command_keeps_the_machines_paths_out(command, expected):
    assert portable_command(command, "/home/me/res") == expected


def test_report_puts_table2_and_findings_first_and_the_runs_in_an_appendix(doc):
    text = render_report(doc, figures=[("figures/fig5_x.png", "Fig. 5 of the paper: outputs")],
                         command="heli-experiments reproduce --out DIR")
    assert "Made by `heli-experiments reproduce --out DIR` (`DIR`: the directory of this" \
        " report)" in text
    heads = [line for line in text.splitlines() if line.startswith("## ")]
    assert heads[0] == "## Table II"
    assert heads.index("## Figures") < heads.index("## Appendix A: every run, every window")
    assert heads[-1] == "## Appendix A: every run, every window"
    assert "- [figures/fig5_x.png](figures/fig5_x.png) — Fig. 5 of the paper: outputs" in text
    # Every step's figures name the interval they cover.
    assert "| yaw | 0.000 → 0.500 rad at 1 s | [1, 2) s, until the window's end |" in text
