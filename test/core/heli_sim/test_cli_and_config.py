"""``heli_model`` and the node parameter file ``config/heli_sim.yaml``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from heli_contract import paper
from heli_sim import PARAMETER_SETS, parameter_set, trim
from heli_sim.cli import main
from heli_sim.node_parameters import DEFAULT_PARAMETERS, plant_from_parameters


def _run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_report_identified(capsys: pytest.CaptureFixture[str]) -> None:
    rep = _run_json(capsys, "--set", "identified")
    assert rep["parameter_set"] == "identified"
    assert rep["params"] == parameter_set("identified").as_dict()
    assert rep["trim"] == pytest.approx([18.04, -7.49], abs=0.006)
    assert rep["trim_within_limits"] is True
    cmp_ = rep["eq15_comparison"]
    np.testing.assert_allclose(cmp_["b_ratio"], 1.0, rtol=1e-9)
    np.testing.assert_allclose(cmp_["a_ratio"], 1.0, rtol=1e-9)
    assert cmp_["b_eq15"] == [list(r) for r in paper.EQ15_NUM]


def test_json_report_table_i_shows_the_mismatch(capsys: pytest.CaptureFixture[str]) -> None:
    rep = _run_json(capsys, "--set", "table_i")
    assert rep["trim"] == pytest.approx([12.53, -3.81], abs=0.006)
    ratio = np.array(rep["eq15_comparison"]["b_ratio"])
    assert ratio[0, 0] > 1.2 and ratio[1, 1] > 1.2
    # Notes §3: at (18.05, −7.5) V Table I's pitch accelerates hard.
    assert rep["eq15_operating_point_residual"]["theta_ddot"] > 10.0


def test_json_report_at_nonzero_pitch_and_coupled(capsys: pytest.CaptureFixture[str]) -> None:
    rep = _run_json(capsys, "--set", "table_i", "--theta", "0.3")
    assert rep["trim"] == pytest.approx(trim(parameter_set("table_i"), 0.3).tolist())
    assert rep["eq15_comparison"]["c"][0] < 0.0  # gravity's stiffness term
    rep = _run_json(capsys, "--set", "table_i", "--theta", "0.3", "--v-op", "18.05", "-7.5")
    assert rep["transfer"]["decoupled"] is False and rep["eq15_comparison"] is None


def test_text_report(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--set", "table_i"]) == 0
    out = capsys.readouterr().out
    assert "V_mp = 12.5348 V, V_my = -3.8127 V" in out
    assert "b theta/V_mp" in out and "a psi" in out


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--set", "table_ii"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["--theta", "nan"])
    assert exc.value.code == 2
    assert "must be finite" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "expected"), [
    (["--set", "table_ii"], "argument --set: invalid choice: 'table_ii' (choose from"),
    (["--theta", "abc"], "argument --theta: expected a number in rad, got 'abc'"),
    (["--psi", "inf"], "argument --psi: must be finite (a number in rad), got 'inf'"),
    (["--v-op", "18", "x"], "argument --v-op: expected a number in V, got 'x'"),
    (["--v-op", "18"], "argument --v-op: expected 2 arguments"),
    (["--bogus"], "unrecognized arguments: --bogus"),
])
def test_refusals_are_one_line_naming_the_argument(argv, expected, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"heli_model: error: {expected}"), err
    assert err.endswith(" (see --help)\n")
    assert "usage:" not in err and "_finite" not in err


def test_a_closed_stdout_ends_quietly():
    """``heli_model | head`` that stopped reading: no traceback, exit code of SIGPIPE."""
    import os
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)  # nobody reads: the first write fails with EPIPE
    try:
        proc = subprocess.run([sys.executable, "-m", "heli_sim.cli", "--set", "identified"],
                              stdout=write, stderr=subprocess.PIPE, text=True, timeout=120,
                              check=False)
    finally:
        os.close(write)
    assert (proc.returncode, proc.stderr) == (141, "")


# -- the parameter file ----------------------------------------------------------------


@pytest.fixture(scope="module")
def yaml_parameters(repo_root: Path) -> dict:
    data = yaml.safe_load((repo_root / "src/heli_sim/config/heli_sim.yaml").read_text())
    return data["/**"]["ros__parameters"]


def test_parameter_file_holds_the_defaults(yaml_parameters: dict) -> None:
    assert set(yaml_parameters) == set(DEFAULT_PARAMETERS)
    for key, value in DEFAULT_PARAMETERS.items():
        assert yaml_parameters[key] == pytest.approx(value), key
    assert yaml_parameters["parameter_set"] in PARAMETER_SETS


def test_parameter_file_builds_the_default_plant(yaml_parameters: dict) -> None:
    name, params, config, x0 = plant_from_parameters(yaml_parameters)
    assert name == "identified" and params == parameter_set("identified")
    assert config.Ts == paper.TS and config.v_min == paper.V_MIN and config.v_max == paper.V_MAX
    assert config.pitch_limits is None and config.encoder_resolution is None
    assert config.noise_std is None and x0.tolist() == [0.0] * 4


def test_enabled_options_reach_the_config(yaml_parameters: dict) -> None:
    values = dict(yaml_parameters, pitch_limits_enabled=True, quantisation_enabled=True,
                  noise_enabled=True, seed=-1, parameter_set="table_i")
    name, params, config, _ = plant_from_parameters(values)
    assert name == "table_i" and params == parameter_set("table_i")
    assert config.pitch_limits == tuple(yaml_parameters["pitch_limits"])
    assert config.encoder_resolution == tuple(yaml_parameters["encoder_resolution"])
    assert config.noise_std == tuple(yaml_parameters["noise_std"]) and config.seed is None


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("Ts", -1.0),
        ("v_max", [20.0]),
        ("parameter_set", "table_ii"),
        ("noise_enabled", "yes"),
        ("seed", -2),
        ("initial_state", [0.0, 0.0]),
        ("bogus", 1),
    ],
)
def test_refused_parameters_are_named(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"^{key}:"):
        plant_from_parameters({key: value})


@pytest.mark.parametrize("value", ["table_ii", 5, None])
def test_refused_parameter_set_is_named_once(value: object) -> None:
    with pytest.raises(ValueError, match=r"^parameter_set: ") as err:
        plant_from_parameters({"parameter_set": value})
    assert str(err.value).count("parameter_set") == 1, str(err.value)
    assert "table_i" in str(err.value) and "identified" in str(err.value)
