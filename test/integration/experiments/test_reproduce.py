"""The paper reproduction through the README command: every output, and Table II's
orderings equal to the paper's for all three indices."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from heli_contract import paper

RUNS = ["exp1_lqr_vs_clipping__lqr", "exp1_lqr_vs_clipping__solidary-clipping",
        "exp2_constrained__solidary-clipping", "exp2_constrained__selfish-constrained",
        "exp2_constrained__solidary-constrained",
        "exp2_constrained_table_i__solidary-clipping",
        "exp2_constrained_table_i__selfish-constrained",
        "exp2_constrained_table_i__solidary-constrained"]


def test_outputs(reproduction):
    out, doc, _ = reproduction
    assert sorted(p.name for p in (out / "bags").iterdir()) == sorted(RUNS)
    for run in RUNS:
        bag = out / "bags" / run
        assert (bag / "metadata.yaml").is_file() and (bag / "run.yaml").is_file()
        assert (bag / f"{run}.mcap").is_file()
    figures = {p.name for p in (out / "figures").glob("*.png")}
    for n in range(3, 9):
        assert any(f.startswith(f"fig{n}_") for f in figures), n
    assert (out / "report.md").is_file()
    assert set(doc["runs"]) == set(RUNS)


def test_progress_per_run(reproduction):
    _, _, lines = reproduction
    progress = [line for line in lines if re.match(r"\[\d/8\] ", line)]
    assert len(progress) == 8
    assert re.search(r"simulated in [\d.]+ s \(\d+x real time\)", progress[0])


def test_table2_list(reproduction):
    _, doc, _ = reproduction
    rows = doc["table2"]
    assert [r["controller"] for r in rows] == list(paper.TABLE_II)
    for r in rows:
        assert r["run"] == f"exp2_constrained__{r['controller']}"
        assert r["window"] == [10.5, 12.5]
        run = doc["runs"][r["run"]]
        total = run["windows"]["table2"]["indices"]["paper"]["total"]
        assert (r["ISE"], r["IAE"], r["ITAE"]) == (total["ISE"], total["IAE"], total["ITAE"])


def _order(rows, index):
    return [r["controller"] for r in sorted(rows, key=lambda r: r[index])]


@pytest.mark.parametrize("index", ["ISE", "IAE", "ITAE"])
def test_table2_orderings_equal_the_papers(reproduction, index):
    _, doc, _ = reproduction
    paper_rows = [{"controller": c, **dict(v)} for c, v in paper.TABLE_II.items()]
    assert _order(doc["table2"], index) == _order(paper_rows, index)


def test_the_yaw_step_looks_like_the_papers(reproduction):
    """Clipping asks for about 120 V on V_my and drops V_mp to about 11 V; selfish keeps
    pitch nearly still; solidary moves pitch more than selfish (Section III-D)."""
    _, doc, _ = reproduction
    w = {c: doc["runs"][f"exp2_constrained__{c}"]["windows"]["table2"]
         for c in paper.TABLE_II}
    clip = w["solidary-clipping"]["inputs"]
    assert 100.0 < clip["V_my"]["peak_requested_v"] < 140.0
    assert 9.0 < clip["V_mp"]["min_applied_v"] < 13.0
    for c in ("selfish-constrained", "solidary-constrained"):
        assert w[c]["inputs"]["V_my"]["time_clipped_s"] == 0.0
    pitch = {c: w[c]["axes"]["pitch"]["max_abs_error_rad"] for c in w}
    assert pitch["selfish-constrained"] < 0.1 * pitch["solidary-constrained"]


def test_steady_state_depends_on_the_plant(reproduction):
    """Zero steady-state error (to 1e-4 rad) on the identified plant; the Table I plant
    keeps a yaw offset under the paper's filters (docs/paper-errata.md §12)."""
    _, doc, _ = reproduction
    for name, run in doc["runs"].items():
        yaw = run["windows"]["full"]["axes"]["yaw"]["steady_state_error_rad"]
        if run["plant_parameter_set"] == "identified":
            assert abs(yaw) < 1e-4, name
        else:
            assert abs(yaw) > 5e-3, name


def test_report_names_command_and_orderings(reproduction):
    out, _, _ = reproduction
    text = (out / "report.md").read_text()
    # The command as run, with the output directory the report is in as DIR: the
    # machine's absolute paths stay out of the report.
    assert "Made by `heli-experiments reproduce --out DIR` (`DIR`: the directory of this" \
        " report)" in text
    assert "**All three orderings equal the paper's.**" in text
    assert "exp2_constrained_table_i" in text
    for fig in (out / "figures").glob("fig*.png"):
        assert f"(figures/{fig.name})" in text


def test_experiment1_claims_are_checked(reproduction):
    """Section III-C: MPC beats LQR in overshoot and settling at every setpoint step; the
    report gives a verdict for each window, including the disturbance one."""
    out, doc, _ = reproduction
    lqr = doc["runs"]["exp1_lqr_vs_clipping__lqr"]["windows"]
    mpc = doc["runs"]["exp1_lqr_vs_clipping__solidary-clipping"]["windows"]
    for window in ("pitch_step", "yaw_step_12s", "yaw_step_25s"):
        axis = "pitch" if window == "pitch_step" else "yaw"
        m, q = mpc[window]["axes"][axis]["step"], lqr[window]["axes"][axis]["step"]
        assert m["overshoot_pct"] < q["overshoot_pct"], window
        assert m["settling_time_s"] < q["settling_time_s"], window
    text = (out / "report.md").read_text()
    claims = text[text.index("The paper's claims for this comparison"):]
    for window in ("pitch_step", "yaw_step_12s", "yaw_step_25s", "yaw_disturbance"):
        assert f"- `{window}`," in claims
    assert "better disturbance rejection\": " in claims


def test_report_holds_no_absolute_path_of_the_machine(reproduction, repo_root):
    out, doc, _ = reproduction
    text = (out / "report.md").read_text()
    for path in {str(out), str(out.parent), str(repo_root), str(Path.home()), "/tmp/"}:
        assert path not in text, path
    assert str(out) not in json.dumps(doc)


def test_report_puts_table2_and_findings_before_the_appendices(reproduction):
    out, _, _ = reproduction
    heads = [line for line in (out / "report.md").read_text().splitlines()
             if line.startswith("## ")]
    assert heads[0] == "## Table II"
    findings = heads.index("## exp1_lqr_vs_clipping: step responses and disturbance rejection")
    first_appendix = next(i for i, h in enumerate(heads) if h.startswith("## Appendix"))
    assert findings < heads.index("## Figures") < first_appendix
    assert heads[first_appendix:] == [
        "## Appendix A: Table II on scenario `exp2_constrained_table_i` (extra run)",
        "## Appendix B: every run, every window"]


def test_a_step_is_measured_until_the_next_setpoint_change(reproduction):
    """Experiment 1's whole-run window measures the pitch step up to the yaw step at 12 s,
    so its figures are those of the pitch step's own window (the yaw steps' coupling
    bumps do not count against it), and the report says which interval each covers."""
    out, doc, _ = reproduction
    for run in ("exp1_lqr_vs_clipping__lqr", "exp1_lqr_vs_clipping__solidary-clipping"):
        windows = doc["runs"][run]["windows"]
        full, own = windows["full"]["axes"]["pitch"]["step"], \
            windows["pitch_step"]["axes"]["pitch"]["step"]
        assert full["interval_s"] == [2.0, 12.0] and full["ends_at"] == "yaw step"
        for key in ("overshoot_pct", "rise_time_s", "settling_time_s"):
            assert full[key] == pytest.approx(own[key], rel=1e-12), (run, key)
    mpc = doc["runs"]["exp1_lqr_vs_clipping__solidary-clipping"]["windows"]["full"]
    assert mpc["axes"]["pitch"]["step"]["overshoot_pct"] < 2.0
    text = (out / "report.md").read_text()
    assert "| full | solidary EPSAC, clipping | pitch 0 → 0.2 rad | [2, 12) s, until the" \
        " yaw step |" in text
