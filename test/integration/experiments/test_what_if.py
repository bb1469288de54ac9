"""``heli-experiments counterfactual`` (another controller fed a bag's measurements, open
loop, written as a bag with its figure) and ``rerun`` (the bag's scenario and plant again,
closed loop, with another controller)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from experiments.analysis import analyse_bag
from experiments.bag import read_run_bag, write_run_bag
from experiments.cli import main
from experiments.counterfactual import FIGURE, FORMAT
from experiments.reproduce import run_pipeline
from experiments.scenario_file import resolve_scenario
from heli_contract.topics import BAG_TOPIC_TYPES

RECORDED = ("stamps_ns", "position", "velocity", "setpoint", "disturbance")


def _bag(smoke_out: Path, controller: str) -> Path:
    return smoke_out / "bags" / f"smoke__{controller}"


def _counterfactual(bag: Path, spec: str, out: Path, *extra: str) -> Path:
    assert main(["counterfactual", str(bag), "--controller", spec, "--out", str(out),
                 *extra]) == 0
    made = [p for p in out.iterdir() if p.name.startswith(f"{bag.name}__counterfactual__")]
    assert len(made) == 1, made
    return made[0]


def _one_line_error(argv: list[str], capsys) -> str:
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("heli-experiments: error: "), err
    return err.removeprefix("heli-experiments: error: ").rstrip("\n")


@pytest.fixture(scope="module")
def switch_bag(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("switch") / "out"
    run_pipeline([resolve_scenario("switch_strategy")], out, command="test", figures=False)
    return out / "bags" / "switch_strategy__solidary-to-selfish"


@pytest.mark.parametrize("controller", ["lqr", "solidary-clipping", "selfish-constrained"])
def test_its_own_controller_reproduces_the_recorded_voltages(smoke_out, tmp_path, controller,
                                                             capsys):
    bag = _bag(smoke_out, controller)
    cf = _counterfactual(bag, controller, tmp_path)
    assert cf.name == f"smoke__{controller}__counterfactual__{controller}"
    assert "at most 0 V (V_mp) and 0 V (V_my) from the recorded ones" in capsys.readouterr().err
    recorded, made = read_run_bag(bag), read_run_bag(cf)
    assert np.max(np.abs(made.command - recorded.command)) <= 1e-12
    assert np.array_equal(made.command_stamps_ns, recorded.command_stamps_ns)
    assert np.allclose(made.requested, recorded.requested, rtol=0, atol=1e-12)
    for field in RECORDED:
        assert np.array_equal(getattr(made, field), getattr(recorded, field)), field


def test_the_bag_has_the_recorded_layout_and_says_what_it_is(smoke_out, tmp_path):
    from rosbags.rosbag2 import Reader

    bag = _bag(smoke_out, "solidary-clipping")
    cf = _counterfactual(bag, "epsac:strategy=selfish,constraints=constrained", tmp_path)
    name = "epsac_strategy-selfish_constraints-constrained"
    assert cf.name == f"smoke__solidary-clipping__counterfactual__{name}"
    assert sorted(p.name for p in cf.iterdir()) == sorted([
        "metadata.yaml", "run.yaml", f"{cf.name}.mcap", FIGURE,
        FIGURE.replace(".png", ".pdf")])
    assert (cf / FIGURE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Reader(bag) as a, Reader(cf) as b:
        counts = {c.topic: c.msgcount for c in a.connections}
        assert {c.topic: c.msgcount for c in b.connections} == counts
        assert {c.topic: c.msgtype for c in b.connections} == BAG_TOPIC_TYPES
    info = yaml.safe_load((cf / "run.yaml").read_text())
    assert info["format"] == FORMAT and info["run"] == cf.name
    assert info["counterfactual"]["of_bag"] == bag.name
    assert info["counterfactual"]["recorded_controller"]["name"] == "solidary-clipping"
    assert info["counterfactual"]["controller_argument"] == \
        "epsac:strategy=selfish,constraints=constrained"
    assert info["counterfactual"]["parameter_changes"] == "none recorded"
    assert info["controller"]["name"] == name
    assert info["controller"]["config"]["strategy"] == "selfish"
    assert "the plant never received these commands" in info["semantics"]
    diag = read_run_bag(cf, exact=True)
    assert np.array_equal(diag.command, read_run_bag(cf).command)


def test_another_controller_differs_and_metrics_read_it(smoke_out, tmp_path, capsys):
    bag = _bag(smoke_out, "solidary-clipping")
    cf = _counterfactual(bag, "smoke/selfish-constrained", tmp_path)
    recorded, made = read_run_bag(bag), read_run_bag(cf)
    assert np.max(np.abs(made.command - recorded.command)) > 1.0
    assert np.all(np.isfinite(made.requested)) and np.all(np.isfinite(made.solve_time_s))
    capsys.readouterr()
    assert main(["metrics", str(cf), "--json", str(tmp_path / "m.json")]) == 0
    assert f"### {cf.name} — window `full`" in capsys.readouterr().out
    doc = json.loads((tmp_path / "m.json").read_text())
    entry = doc["runs"][cf.name]
    assert entry["controller"] == "selfish-constrained"
    assert entry["scenario"] == "smoke__counterfactual"
    assert doc["table2"] == [] and entry["table2_window"] is None  # not its tracking errors
    _, own = analyse_bag(bag)
    # the tracking errors are the recorded run's, the inputs the counterfactual's
    assert entry["windows"]["full"]["indices"] == own["windows"]["full"]["indices"]
    assert entry["windows"]["full"]["inputs"] != own["windows"]["full"]["inputs"]


def test_by_default_it_is_written_beside_the_bag(smoke_out, tmp_path):
    bag = tmp_path / "bags" / "smoke__lqr"
    shutil.copytree(_bag(smoke_out, "lqr"), bag)
    assert main(["counterfactual", str(bag), "--controller", "lqr", "--no-figures"]) == 0
    cf = tmp_path / "bags" / "smoke__lqr__counterfactual__lqr"
    assert sorted(p.name for p in cf.iterdir()) == [
        "metadata.yaml", "run.yaml", f"{cf.name}.mcap"]


def test_recorded_parameter_changes_apply_unless_left_out(switch_bag, tmp_path, capsys):
    own = "solidary-to-selfish"
    cf = _counterfactual(switch_bag, own, tmp_path)
    recorded, made = read_run_bag(switch_bag), read_run_bag(cf)
    assert np.max(np.abs(made.command - recorded.command)) <= 1e-12
    without = _counterfactual(switch_bag, own, tmp_path / "without", "--no-parameter-changes",
                              "--name", "never-switched")
    kept = read_run_bag(without)
    assert np.array_equal(kept.command[:500], recorded.command[:500])
    assert np.max(np.abs(kept.command[500:] - recorded.command[500:])) > 0.1
    info = yaml.safe_load((without / "run.yaml").read_text())
    assert info["counterfactual"]["parameter_changes"] == "left out"
    assert not [e for e in info["scenario"]["events"] if e["kind"] == "parameters"]
    capsys.readouterr()
    reason = _one_line_error(["counterfactual", str(switch_bag), "--controller", "lqr",
                              "--out", str(tmp_path / "lqr")], capsys)
    assert reason.startswith("--controller lqr: the recorded run's scheduled parameter"
                             " changes do not apply: ")
    assert "strategy: unknown parameter" in reason
    assert reason.endswith("(--no-parameter-changes leaves them out)")
    assert not (tmp_path / "lqr").exists()


def test_a_bag_without_run_yaml_takes_Ts_from_its_stamps(smoke_out, tmp_path, capsys):
    recorded = read_run_bag(_bag(smoke_out, "lqr"))
    bag = tmp_path / "graph_bag"
    diagnostics = [{"requested_v_mp": float(v[0]), "requested_v_my": float(v[1])}
                   for v in recorded.requested]
    write_run_bag(bag, recorded, diagnostics)
    cf = _counterfactual(bag, "lqr", tmp_path / "out")
    made = read_run_bag(cf)
    assert np.max(np.abs(made.command - recorded.command)) <= 1e-12  # LQR defaults = smoke's
    capsys.readouterr()
    reason = _one_line_error(["counterfactual", str(bag), "--controller", "solidary-clipping",
                              "--out", str(tmp_path / "out")], capsys)
    assert reason.startswith("--controller solidary-clipping: solidary-clipping: not a"
                             " controller type (epsac, lqr), SCENARIO/CONTROLLER")


@pytest.mark.parametrize(("spec", "needle"), [
    ("pid", "--controller pid: pid: not the recorded controller (lqr), a controller type"),
    ("epsac:stratgy=selfish", "--controller epsac:stratgy=selfish: epsac (epsac): stratgy:"
                              " unknown parameter (did you mean 'strategy'?)"),
    ("epsac:N2=20", "--controller epsac:N2=20: epsac (epsac): N2: expected a list of"
                    " integers"),
])
def test_refusals_are_one_line_and_write_nothing(smoke_out, tmp_path, spec, needle, capsys):
    reason = _one_line_error(["counterfactual", str(_bag(smoke_out, "lqr")), "--controller",
                              spec, "--out", str(tmp_path / "out")], capsys)
    assert reason.startswith(needle), reason
    assert not (tmp_path / "out").exists()


def test_an_existing_counterfactual_is_never_overwritten(smoke_out, tmp_path, capsys):
    bag = _bag(smoke_out, "lqr")
    cf = _counterfactual(bag, "lqr", tmp_path, "--no-figures")
    before = (cf / "metadata.yaml").read_bytes()
    capsys.readouterr()
    reason = _one_line_error(["counterfactual", str(bag), "--controller", "lqr", "--out",
                              str(tmp_path)], capsys)
    assert reason == f"{cf}: exists already (a bag is never overwritten); remove it or give" \
                     " another --out or --name"
    assert (cf / "metadata.yaml").read_bytes() == before


def test_a_results_directory_is_no_bag(smoke_out, capsys):
    reason = _one_line_error(["counterfactual", str(smoke_out), "--controller", "lqr"], capsys)
    assert reason == f"{smoke_out}: a results directory, not a bag; give its bags:" \
                     f" {smoke_out / 'bags'}/*"


def test_rerun_with_its_own_controller_repeats_the_run(smoke_out, tmp_path, capsys):
    bag = _bag(smoke_out, "selfish-constrained")
    out = tmp_path / "again"
    assert main(["rerun", str(bag), "--controller", "selfish-constrained", "--out", str(out),
                 "--no-figures"]) == 0
    assert "[1/1] smoke / selfish-constrained" in capsys.readouterr().err
    recorded = read_run_bag(bag)
    again = read_run_bag(out / "bags" / "smoke__selfish-constrained")
    assert np.max(np.abs(again.position - recorded.position)) <= 1e-12
    assert np.max(np.abs(again.velocity - recorded.velocity)) <= 1e-12
    assert np.array_equal(again.command, recorded.command)


def test_rerun_with_another_controller_runs_closed_loop(smoke_out, tmp_path, capsys):
    bag = _bag(smoke_out, "solidary-clipping")
    out = tmp_path / "lqr"
    assert main(["rerun", str(bag), "--controller", "lqr:anti_windup=true", "--out",
                 str(out), "-q"]) == 0
    assert capsys.readouterr().err == ""
    run = out / "bags" / "smoke__lqr_anti_windup-true"
    assert sorted(p.name for p in (out / "figures").glob("*.png")) == [
        "smoke_control.png", "smoke_outputs.png", "smoke_zoom_control.png",
        "smoke_zoom_outputs.png"]
    recorded, made = read_run_bag(bag), read_run_bag(run)
    assert np.array_equal(made.setpoint, recorded.setpoint)
    assert np.array_equal(made.disturbance, recorded.disturbance)
    assert np.max(np.abs(made.position - recorded.position)) > 1e-3  # another loop
    info = yaml.safe_load((run / "run.yaml").read_text())
    assert info["controller"]["config"]["anti_windup"] is True
    assert info["plant"] == yaml.safe_load((bag / "run.yaml").read_text())["plant"]
    assert "rerun of smoke__solidary-clipping with --controller lqr:anti_windup=true" in \
        info["scenario"]["description"]
    assert main(["metrics", str(run)]) == 0
    assert "### smoke__lqr_anti_windup-true — window `full`" in capsys.readouterr().out


def test_rerun_refusals(switch_bag, smoke_out, tmp_path, capsys):
    reason = _one_line_error(["rerun", str(switch_bag), "--controller", "lqr", "--out",
                              str(tmp_path / "x")], capsys)
    assert reason.endswith("(--no-parameter-changes leaves them out)")
    assert not (tmp_path / "x").exists()
    assert main(["rerun", str(switch_bag), "--controller", "lqr", "--out",
                 str(tmp_path / "x"), "--no-parameter-changes", "--no-figures", "-q"]) == 0
    assert (tmp_path / "x" / "bags" / "switch_strategy__lqr").is_dir()
    bare = tmp_path / "bare"
    shutil.copytree(_bag(smoke_out, "lqr"), bare)
    (bare / "run.yaml").unlink()
    reason = _one_line_error(["rerun", str(bare), "--controller", "lqr"], capsys)
    assert "only bags written by heli-experiments can be re-run" in reason
