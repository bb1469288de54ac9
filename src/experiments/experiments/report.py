"""``report.md``: our Table II beside the paper's, ratios, orderings, amplitudes, figures.

Every number in the report is read from the ``metrics.json`` document (which is computed
from the bags); the report names the command that made it, without the machine's absolute
paths (:func:`portable_command`). Table II and the findings come first, then the captioned
figures, the scenarios and choices; extra runs and the per-run tables are appendices.
"""

from __future__ import annotations

import math
import os
import shlex
from collections.abc import Mapping, Sequence
from itertools import pairwise
from pathlib import Path
from typing import Any

__all__ = ["markdown_tables", "ordering", "portable_command", "render_report"]

INDICES: tuple[str, str, str] = ("ISE", "IAE", "ITAE")
_SHORT = {"solidary-clipping": "solidary clipping", "selfish-constrained": "selfish constrained",
          "solidary-constrained": "solidary constrained"}


def ordering(values: Mapping[str, float]) -> list[str]:
    """Controller names sorted from the smallest to the largest value."""
    return sorted(values, key=lambda k: values[k])


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        if math.isnan(value):
            return "—"
        return f"{value:.{digits}f}"
    return str(value)


def portable_command(command: str, base: str | Path) -> str:
    """``command`` without the machine's absolute paths: ``base`` (the directory the
    report is in) becomes ``DIR``, a path under it ``DIR/<relative>``, any other absolute
    path ``…/<its name>``; relative paths stay as typed. ``--opt=PATH`` is handled too."""
    root = os.path.normpath(os.path.abspath(base))
    tokens = []
    for token in shlex.split(command):
        prefix, _, value = token.rpartition("=") if token.startswith("--") else ("", "", token)
        if os.path.isabs(value):
            path = os.path.normpath(value)
            if path == root:
                value = "DIR"
            elif path.startswith(root + os.sep):
                value = "DIR/" + os.path.relpath(path, root)
            else:
                value = "…/" + os.path.basename(path)
        tokens.append(f"{prefix}={value}" if prefix else value)
    return " ".join(t if t == shlex.quote(t) or t.startswith("…/") else shlex.quote(t)
                    for t in tokens)


def _deg(rad: float) -> str:
    return f"{math.degrees(rad):.1f}°"


def _order_text(names: Sequence[str]) -> str:
    return " < ".join(_SHORT.get(n, n) for n in names)


def _interval(step: Mapping[str, Any] | None) -> str:
    """The interval a step's figures cover and what ends it:
    ``[2, 12) s, until the yaw step``."""
    if step is None or "interval_s" not in step:
        return "—"
    a, b = step["interval_s"]
    until = "the window's end" if step["ends_at"] == "window end" else f"the {step['ends_at']}"
    return f"[{a:g}, {b:g}) s, until {until}"


def markdown_tables(doc: Mapping[str, Any], *, window: str | None = None) -> str:
    """Per-run markdown tables of the error indices (both conventions) and step/effort figures.

    ``window`` selects one window name (default: every window of each run).
    """
    lines: list[str] = []
    for name, run in doc["runs"].items():
        for wname, w in run["windows"].items():
            if window is not None and wname != window:
                continue
            lines.append(f"### {name} — window `{wname}` [{w['t0']:g}, {w['t1']:g}) s,"
                         f" {w['samples']} samples")
            lines.append("")
            lines.append("| convention | axis | ISE | IAE | ITAE |")
            lines.append("|---|---|---:|---:|---:|")
            for conv, per_axis in w["indices"].items():
                for axis in ("pitch", "yaw", "total"):
                    v = per_axis[axis]
                    lines.append(f"| {conv} | {axis} | {_fmt(v['ISE'])} | {_fmt(v['IAE'])} |"
                                 f" {_fmt(v['ITAE'])} |")
            lines.append("")
            lines.append("| axis | step | measured over | overshoot % | rise 10-90 % (s) |"
                         " settling 2 % (s) | steady-state error (rad) | max \\|e\\| (rad) |")
            lines.append("|---|---|---|---:|---:|---:|---:|---:|")
            for axis, a in w["axes"].items():
                st = a["step"]
                step = "—" if st is None else (f"{st['from_rad']:.3f} → {st['to_rad']:.3f} rad"
                                               f" at {st['step_time_s']:g} s")
                lines.append(
                    f"| {axis} | {step} | {_interval(st)}"
                    f" | {_fmt(None if st is None else st['overshoot_pct'], 2)}"
                    f" | {_fmt(None if st is None else st['rise_time_s'], 3)}"
                    f" | {_fmt(None if st is None else st['settling_time_s'], 3)}"
                    f" | {_fmt(a['steady_state_error_rad'], 5)} | {_fmt(a['max_abs_error_rad'])} |")
            lines.append("")
            lines.append("| input | RMS (V) | total variation (V) | peak applied (V) |"
                         " peak requested (V) | time saturated (s) | time clipped (s) |")
            lines.append("|---|---:|---:|---:|---:|---:|---:|")
            for inp, m in w["inputs"].items():
                lines.append(
                    f"| {inp} | {_fmt(m['rms_v'], 3)} | {_fmt(m['total_variation_v'], 2)}"
                    f" | {_fmt(m['peak_applied_v'], 3)} | {_fmt(m['peak_requested_v'], 3)}"
                    f" | {_fmt(m['time_saturated_s'], 2)} | {_fmt(m['time_clipped_s'], 2)} |")
            lines.append("")
    return "\n".join(lines)


def _table2_section(rows: Sequence[Mapping[str, Any]], paper_rows: Sequence[Mapping[str, Any]],
                    heading: str) -> tuple[list[str], bool]:
    """Table II, ratios and orderings for one set of rows; returns the lines and whether
    every ordering equals the paper's."""
    ours = {r["controller"]: r for r in rows}
    paper = {r["controller"]: r for r in paper_rows}
    lines = [heading, ""]
    if not ours:
        lines.append("No run of a Table II controller with a Table II window"
                     " (`table2_window`): no comparison.")
        lines.append("")
        return lines, False
    if set(ours) != set(paper):
        lines.append(f"Only {', '.join(ours)} of the three Table II controllers were run:"
                     " no comparison.")
        lines.append("")
        return lines, False
    w = rows[0]["window"]
    lines.append(f"Window [{w[0]:g}, {w[1]:g}) s; **paper convention** (sums over samples,"
                 " errors in rad, time weight = absolute time; total = pitch + yaw).")
    lines.append("")
    lines.append("| controller | ISE (ours) | ISE (paper) | IAE (ours) | IAE (paper) |"
                 " ITAE (ours) | ITAE (paper) |")
    lines.append("|---|---:|---:|---:|---:|---:|---:|")
    for c in paper:
        o, p = ours[c], paper[c]
        lines.append(f"| {_SHORT[c]} | {o['ISE']:.4f} | {p['ISE']:.4f} | {o['IAE']:.4f} |"
                     f" {p['IAE']:.4f} | {o['ITAE']:.4f} | {p['ITAE']:.4f} |")
    lines.append("")
    lines.append("Ratios clipping / constrained (the paper's claim is that constraining beats"
                 " clipping; how close are the ratios):")
    lines.append("")
    lines.append("| index | clipping / selfish (ours) | (paper) | difference |"
                 " clipping / solidary (ours) | (paper) | difference |")
    lines.append("|---|---:|---:|---:|---:|---:|---:|")
    clip, self_, sol = "solidary-clipping", "selfish-constrained", "solidary-constrained"
    gaps = []
    for idx in INDICES:
        r_s, p_s = ours[clip][idx] / ours[self_][idx], paper[clip][idx] / paper[self_][idx]
        r_o, p_o = ours[clip][idx] / ours[sol][idx], paper[clip][idx] / paper[sol][idx]
        gaps += [r_s - p_s, r_o - p_o]
        lines.append(f"| {idx} | {r_s:.3f} | {p_s:.3f} | {r_s - p_s:+.3f} | {r_o:.3f} |"
                     f" {p_o:.3f} | {r_o - p_o:+.3f} |")
    lines.append("")
    worst = max(gaps, key=abs)
    paper_ratios = [paper[clip][i] / paper[c][i] for i in INDICES for c in (self_, sol)]
    lines.append(f"Every ratio is within {abs(worst):.3f} of the paper's (mean absolute"
                 f" difference {sum(abs(g) for g in gaps) / len(gaps):.3f}); the paper's"
                 f" own ratios lie between {min(paper_ratios):.3f} and"
                 f" {max(paper_ratios):.3f}.")
    lines.append("")
    lines.append("Orderings, smallest first:")
    lines.append("")
    lines.append("| index | ours | paper | equal |")
    lines.append("|---|---|---|---|")
    all_equal = True
    tied = []
    for idx in INDICES:
        values = {c: ours[c][idx] for c in ours}
        ours_order = ordering(values)
        paper_order = ordering({c: paper[c][idx] for c in paper})
        equal = ours_order == paper_order
        all_equal &= equal
        if any(math.isclose(values[a], values[b], rel_tol=1e-6)
               for a, b in pairwise(ours_order)):
            tied.append(idx)
        lines.append(f"| {idx} | {_order_text(ours_order)} | {_order_text(paper_order)} |"
                     f" {'yes' if equal else '**no**'} |")
    lines.append("")
    if tied:
        lines.append(f"Ties (within 1e-6, relative) in {', '.join(tied)}: where the input"
                     " constraints are not active the three controllers act alike"
                     " (docs/paper-errata.md §6) and an ordering carries no information.")
        lines.append("")
    return lines, all_equal


def _events_text(events: Sequence[Mapping[str, Any]]) -> list[str]:
    out = []
    for ev in events:
        if ev["kind"] == "setpoint":
            out.append(f"- {ev['at']:g} s: {ev['axis']} setpoint → {ev['value']:g} rad"
                       f" ({_deg(ev['value'])})")
        elif ev["kind"] == "parameters":
            values = ", ".join(f"`{k}` = {v}" for k, v in ev["values"].items())
            out.append(f"- {ev['at']:g} s: controller parameters set: {values}")
        else:
            out.append(f"- {ev['at']:g} s: {ev['axis']} disturbance torque {ev['value']:g} N·m"
                       f" for {ev['duration']:g} s")
    return out


def _comparison_sections(doc: Mapping[str, Any]) -> list[str]:
    """Per-window step figures of the scenarios that are not Table II's (experiment 1)."""
    runs = doc["runs"]
    table2_scenarios = set(doc.get("table2_by_scenario", {}))
    lines: list[str] = []
    for scen in dict.fromkeys(r["scenario"] for r in runs.values()):
        if scen in table2_scenarios:
            continue
        members = [(n, r) for n, r in runs.items() if r["scenario"] == scen]
        lines.append(f"## {scen}: step responses and disturbance rejection")
        lines.append("")
        lines.append("Per window and setpoint step: the stepped axis' overshoot and 2 % settling"
                     " time and the other axis' largest deviation, each measured from the step"
                     " to the next setpoint change on either axis or the window's end (the"
                     " interval given); the window's largest error and total IAE (paper"
                     " convention).")
        lines.append("")
        lines.append("| window | controller | step | measured over | overshoot % | settling (s) |"
                     r" max \|e\| other axis (rad) | max \|e\| in window (rad) | IAE total |")
        lines.append("|---|---|---|---|---:|---:|---:|---:|---:|")
        for wname in members[0][1]["windows"]:
            for _, run in members:
                w = run["windows"][wname]
                label = run.get("label") or run["controller"]
                iae = w["indices"]["paper"]["total"]["IAE"]
                worst = max(w["axes"][a]["max_abs_error_rad"] for a in ("pitch", "yaw"))
                stepped = [a for a in ("pitch", "yaw") if w["axes"][a]["step"] is not None]
                for axis in stepped:
                    st = w["axes"][axis]["step"]
                    lines.append(
                        f"| {wname} | {label} | {axis} {st['from_rad']:g} → {st['to_rad']:g} rad"
                        f" | {_interval(st)} | {_fmt(st['overshoot_pct'], 1)}"
                        f" | {_fmt(st['settling_time_s'], 2)}"
                        f" | {_fmt(st.get('other_axis_max_abs_error_rad'), 4)}"
                        f" | {_fmt(worst, 4)} | {iae:.3f} |")
                if not stepped:
                    lines.append(f"| {wname} | {label} | none | [{w['t0']:g}, {w['t1']:g}) s"
                                 f" | — | — | — | {_fmt(worst, 4)} | {iae:.3f} |")
        lines.append("")
        lines += _lqr_claims(members)
    return lines


def _verdict(ours: float | None, theirs: float | None) -> str:
    if ours is None or theirs is None:
        return "not measurable"
    return "holds" if ours < theirs else "**does not hold**"


def _lqr_claims(members: Sequence[tuple[str, Mapping[str, Any]]]) -> list[str]:
    """Section III-C's claims (MPC against LQR), checked window by window."""
    lqr = [r for _, r in members if r.get("controller_type") == "lqr"]
    mpc = [r for _, r in members if r.get("controller_type") == "epsac"]
    if len(lqr) != 1 or len(mpc) != 1:
        return []
    lqr_run, mpc_run = lqr[0], mpc[0]
    lines = ["The paper's claims for this comparison (Section III-C), checked on these runs:", ""]
    disturbance_fails = False
    for wname, w_mpc in mpc_run["windows"].items():
        w_lqr = lqr_run["windows"][wname]
        stepped = [a for a in ("pitch", "yaw") if w_mpc["axes"][a]["step"] is not None]
        if len(stepped) == 1:
            axis = stepped[0]
            other = "yaw" if axis == "pitch" else "pitch"
            m, q = w_mpc["axes"][axis]["step"], w_lqr["axes"][axis]["step"]
            lines.append(
                f"- `{wname}`, {axis} step (over {_interval(m)}):"
                f" MPC overshoot {m['overshoot_pct']:.1f} % vs LQR"
                f" {q['overshoot_pct']:.1f} %, settling {_fmt(m['settling_time_s'], 2)} s vs"
                f" {_fmt(q['settling_time_s'], 2)} s — \"MPC outperforms the LQR in overshoot"
                f" and settling time\": overshoot"
                f" {_verdict(m['overshoot_pct'], q['overshoot_pct'])}, settling"
                f" {_verdict(m['settling_time_s'], q['settling_time_s'])}; {other} deviates"
                f" by {w_mpc['axes'][other]['max_abs_error_rad']:.4f} rad (MPC) vs"
                f" {w_lqr['axes'][other]['max_abs_error_rad']:.4f} rad (LQR).")
        elif not stepped:
            m_err = max(w_mpc["axes"][a]["max_abs_error_rad"] for a in ("pitch", "yaw"))
            q_err = max(w_lqr["axes"][a]["max_abs_error_rad"] for a in ("pitch", "yaw"))
            m_iae = w_mpc["indices"]["paper"]["total"]["IAE"]
            q_iae = w_lqr["indices"]["paper"]["total"]["IAE"]
            disturbance_fails |= not m_iae < q_iae
            lines.append(
                f"- `{wname}`, no setpoint change: largest deviation {m_err:.4f} rad (MPC) vs"
                f" {q_err:.4f} rad (LQR), IAE {m_iae:.3f} vs {q_iae:.3f} — \"the MPC presents a"
                f" better disturbance rejection\": {_verdict(m_iae, q_iae)}.")
    lines.append("")
    if disturbance_fails:
        lines.append("The disturbance claim is reported as measured, not tuned away: under a"
                     " constant torque the EPSAC's error settles to a constant offset while the"
                     " torque lasts (Fig 3) and the LQR's integral action removes it. A"
                     " constant torque acts on an integrator of the model, which the paper's"
                     " filter `1/(1−q⁻¹)` predicts as a constant: the mechanism of"
                     " docs/paper-errata.md §12.")
        lines.append("")
    return lines


def _figure_lines(figures: Sequence[str | tuple[str, str]]) -> list[str]:
    """The figures section: each figure linked, with its caption where given."""
    lines = ["## Figures", ""]
    lines.append("Each figure is a PNG at print resolution with a vector PDF of the same name"
                 " beside it; angles in degrees, voltages in volts. Shaded: disturbance"
                 " intervals and the Table II window; dotted: the voltage a clipping"
                 " controller requested where it differs from the applied one; dash-dotted:"
                 " the actuator limits.")
    lines.append("")
    for fig in figures:
        path, caption = (fig, "") if isinstance(fig, str) else fig
        lines.append(f"- [{path}]({path})" + (f" — {caption}" if caption else ""))
    lines.append("")
    return lines


def render_report(doc: Mapping[str, Any], *, figures: Sequence[str | tuple[str, str]] = (),
                  command: str = "heli-experiments reproduce --out DIR") -> str:
    """The text of ``report.md`` for the ``metrics.json`` document ``doc``.

    ``figures`` are paths relative to the report's directory, or ``(path, caption)``
    pairs. ``command`` is shown as given: pass it through :func:`portable_command`.
    """
    runs = doc["runs"]
    scenarios = list(dict.fromkeys(r["scenario"] for r in runs.values()))
    paper_runs = {"exp1_lqr_vs_clipping", "exp2_constrained"}
    title = ("Reproduction of the paper's experiments" if paper_runs <= set(scenarios)
             else "Results of " + ", ".join(f"`{s}`" for s in scenarios))
    lines = [f"# {title}", ""]
    where = " (`DIR`: the directory of this report)" if "DIR" in command.split() or \
        "DIR/" in command else ""
    lines.append(f"Made by `{command}`{where}. Every number below is read from `metrics.json`"
                 " beside this file, which `heli-experiments metrics` computes from the"
                 " bags in `bags/` alone (each bag directory also holds the `run.yaml` that"
                 " repeats it).")
    lines.append("")
    main_lines, all_equal = _table2_section(doc["table2"], doc["paper_table2"],
                                            "## Table II")
    lines += main_lines
    complete = len(doc["table2"]) == len(doc["paper_table2"])
    if complete:
        lines.append("**All three orderings equal the paper's.**" if all_equal else
                      "**Not every ordering equals the paper's** (see above).")
        lines.append("")
        lines.append("The magnitudes differ from the paper's: the paper prints neither its"
                     " amplitudes nor the window of Table II, so ours are the project's"
                     " choice (below); sums over samples scale with the window length and the"
                     " step size. The comparison that carries over is the ratios and the"
                     " orderings.")
        lines.append("")
    main_scenario = doc["table2"][0]["scenario"] if doc["table2"] else None
    appendix: list[str] = []
    letters = iter("ABCDEFGHIJKLMNOPQRSTUVWXYZ")
    extras = [s for s in doc.get("table2_by_scenario", {}) if s != main_scenario]
    for scen in extras:
        extra, equal = _table2_section(
            doc["table2_by_scenario"][scen], doc["paper_table2"],
            f"## Appendix {next(letters)}: Table II on scenario `{scen}` (extra run)")
        appendix += extra
        appendix.append("All three orderings equal the paper's." if equal else
                        "Not every ordering equals the paper's on this plant.")
        appendix.append("")
    if extras:
        lines.append("Table II of the extra runs (" + ", ".join(f"`{s}`" for s in extras)
                     + "): in the appendix.")
        lines.append("")
    # Integral convention for the same rows.
    if complete:
        lines.append("### The same window in the integral convention")
        lines.append("")
        lines.append("`Ts`-weighted integrals with time from the window start (for readers"
                     " who compare with continuous-time indices):")
        lines.append("")
        lines.append("| controller | ISE (rad²·s) | IAE (rad·s) | ITAE (rad·s²) |")
        lines.append("|---|---:|---:|---:|")
        for row in doc["table2"]:
            run = runs[row["run"]]
            tot = run["windows"][run["table2_window"]]["indices"]["integral"]["total"]
            lines.append(f"| {_SHORT[row['controller']]} | {tot['ISE']:.5f} | {tot['IAE']:.5f}"
                         f" | {tot['ITAE']:.5f} |")
        lines.append("")
        lines.append("### What the controllers do at the yaw step (paper, Section III-D)")
        lines.append("")
        lines.append("| controller | peak requested V_my (V) | min applied V_mp (V) |"
                     " max \\|pitch error\\| (rad) | yaw overshoot % | yaw settling 2 % (s) |")
        lines.append("|---|---:|---:|---:|---:|---:|")
        for row in doc["table2"]:
            run = runs[row["run"]]
            w = run["windows"][run["table2_window"]]
            st = w["axes"]["yaw"]["step"] or {}
            peak = w["inputs"]["V_my"]["peak_requested_v"]
            lines.append(
                f"| {_SHORT[row['controller']]} | {_fmt(peak, 1)}"
                f" | {_fmt(w['inputs']['V_mp'].get('min_applied_v'), 2)}"
                f" | {_fmt(w['axes']['pitch']['max_abs_error_rad'], 4)}"
                f" | {_fmt(st.get('overshoot_pct'), 2)} | {_fmt(st.get('settling_time_s'), 3)} |")
        lines.append("")
        lines.append("The paper quotes, for clipping, a requested `V_my` of 120 V and `V_mp`"
                     " dropping to about 11 V; selfish keeps pitch nearly still; solidary raises"
                     " pitch to help yaw.")
        lines.append("")
    lines += _comparison_sections(doc)
    if figures:
        lines += _figure_lines(figures)
    # Scenarios.
    lines.append("## Scenarios and amplitudes (the project's choice)")
    lines.append("")
    lines.append("The paper prints no amplitudes; these are ours, written in the scenario"
                 " files (`src/experiments/config/scenarios/`).")
    lines.append("")
    seen: set[str] = set()
    for run in runs.values():
        scen = run["scenario"]
        if scen in seen:
            continue
        seen.add(scen)
        members = [n for n, r in runs.items() if r["scenario"] == scen]
        lines.append(f"**{scen}** — plant `{run['plant_parameter_set']}`, {run['duration']:g} s"
                     f" at Ts = {run['Ts']:g} s; runs: {', '.join(f'`{m}`' for m in members)}")
        lines.append("")
        lines += _events_text(run["events"])
        lines.append("")
    lines.append("## Choices")
    lines.append("")
    lines.append("- **Plant.** The experiments run the `identified` parameter set: the plant"
                 " whose linearisation is exactly eq (15), the controllers' model, and whose"
                 " trim is the paper's operating point (18.05 V, −7.5 V). The paper's figures"
                 " show zero steady-state error, which holds for this plant; with the printed"
                 " Table I (`table_i`) the yaw axis keeps a constant offset under the paper's"
                 " filters (docs/paper-errata.md §12). Where the reproduction includes the"
                 " `table_i` extra run, its table and steady-state errors are reported here too.")
    lines.append("- **LQR.** Experiment 1 uses `LqrConfig`'s default discrete design (the"
                 " weights of eq (17) on the sampled cost): the continuous design of eq (16)"
                 " is unstable when sampled at 100 Hz (docs/paper-errata.md §11).")
    lines.append("- **Conventions.** Table II is compared in the paper convention; both"
                 " conventions are in `metrics.json` for every run and window.")
    lines.append("")
    extra_runs = [(n, r) for n, r in runs.items() if r.get("plant_parameter_set") == "table_i"]
    if extra_runs:
        lines.append("Steady-state errors at the end of the full window (mean over its last"
                     " 10 %), rad:")
        lines.append("")
        lines.append("| run | plant | pitch | yaw |")
        lines.append("|---|---|---:|---:|")
        for n, r in runs.items():
            if "full" in r["windows"]:
                ax = r["windows"]["full"]["axes"]
                lines.append(f"| {n} | {r['plant_parameter_set']} |"
                             f" {ax['pitch']['steady_state_error_rad']:.2e} |"
                             f" {ax['yaw']['steady_state_error_rad']:.2e} |")
        lines.append("")
    lines += appendix
    lines.append(f"## Appendix {next(letters)}: every run, every window")
    lines.append("")
    lines.append(markdown_tables(doc))
    return "\n".join(lines).rstrip() + "\n"
