"""EpsacConfig: paper defaults, validation naming the field, replace, records, YAML."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from epsac_controller import EpsacConfig, EpsacController
from epsac_controller.parameters import PARAMETERS
from heli_contract import paper


def test_defaults_are_the_paper_tuning():
    cfg = EpsacConfig()
    assert (cfg.strategy, cfg.constraints) == ("solidary", "clipping")
    assert cfg.Ts == paper.TS
    assert cfg.N1 == (1, 1) and cfg.N2 == (10, 10) and cfg.Nu == (1, 1)
    assert cfg.u_op == (18.05, -7.5)
    assert cfg.u_min == paper.V_MIN and cfg.u_max == paper.V_MAX
    assert cfg.noise_d == ((1.0, -2.0, 1.0), (1.0, -1.0))
    assert cfg.model_num[1][0] == (0.2542,)
    assert cfg.model_den[0][1] == (1.0, 9.275, 0.0)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"strategy": "greedy"}, "strategy"),
        ({"constraints": "soft"}, "constraints"),
        ({"N1": (3, 1), "N2": (2, 10)}, "N2[0]"),
        ({"Nu": (0, 1)}, "Nu[0]"),
        ({"Nu": (11, 1)}, "Nu[0]"),
        ({"Ts": math.nan}, "Ts"),
        ({"u_op": (math.nan, 0.0)}, "u_op[0]"),
        ({"u_min": (20.0, -10.0)}, "u_min[0]"),
        ({"u_min": (0.0, 11.0)}, "u_min[1]"),
        ({"N2": 10.5}, "N2[0]"),
        ({"move_weight": (-1.0, 0.0)}, "move_weight[0]"),
        ({"slew_rate": (0.0, 1.0)}, "slew_rate[0]"),
        ({"y_min": (0.5, -1.0), "y_max": (0.4, 1.0)}, "y_min[0]"),
        ({"pairing": (0, 0)}, "pairing"),
        ({"noise_c": ((1.0, -1.5), (1.0,))}, "noise_c[0]"),
        ({"noise_d": ((0.0, 1.0), (1.0,))}, "noise_d[0]"),
        (
            {
                "model_num": (((1.0, 0.0, 0.0),), ((1.0,),)),
                "model_den": (((1.0, 1.0),), ((1.0, 1.0),)),
            },
            "model_num[0][0]",
        ),
        ({"output_names": ("theta", "theta")}, "output_names"),
        ({"nash_tol": 0.0}, "nash_tol"),
    ],
)
def test_refused_values_name_the_field(changes, field):
    with pytest.raises(ValueError) as err:
        EpsacConfig(**changes)
    assert str(err.value).startswith(field), str(err.value)


def test_selfish_needs_a_square_model():
    num = (((1.0,), (0.5,), (0.2,)), ((0.3,), (1.0,), (0.1,)))
    den = tuple(tuple((1.0, 2.0) for _ in row) for row in num)
    kwargs = dict(
        model_num=num,
        model_den=den,
        u_op=0.0,
        u_min=-1.0,
        u_max=1.0,
        slew_rate=math.inf,
        move_weight=0.0,
        Nu=1,
        input_names=("a", "b", "c"),
    )
    EpsacConfig(**kwargs)  # solidary: fine
    with pytest.raises(ValueError, match=r"^strategy: 'selfish' needs a square model"):
        EpsacConfig(strategy="selfish", **kwargs)


def test_scalars_broadcast_and_lists_become_tuples():
    cfg = EpsacConfig(N2=50, Nu=[5, 5], u_min=np.array([0.0, -10.0]))
    assert cfg.N2 == (50, 50) and cfg.Nu == (5, 5) and cfg.u_min == (0.0, -10.0)
    assert hash(cfg) == hash(EpsacConfig(N2=(50, 50), Nu=(5, 5)))


def test_replace_validates_and_names_unknown_fields():
    cfg = EpsacConfig()
    assert cfg.replace(strategy="selfish").strategy == "selfish"
    assert cfg.strategy == "solidary"
    with pytest.raises(ValueError, match=r"^Nu\[1\]"):
        cfg.replace(Nu=(1, 0))
    with pytest.raises(ValueError, match=r"^horizon: not an EpsacConfig field"):
        cfg.replace(horizon=3)


def test_as_dict_is_json_and_round_trips():
    cfg = EpsacConfig(strategy="selfish", constraints="constrained", N2=(12, 9))
    record = json.loads(json.dumps(cfg.as_dict()))
    assert EpsacConfig(**record) == cfg


def test_parameters_round_trip_and_refuse_unknown_names():
    cfg = EpsacConfig(noise_d=((1.0, -2.0, 1.0), (1.0, -2.0, 1.0)), Nu=(2, 3))
    params = cfg.as_parameters()
    assert params["model_num.psi.v_my"] == [0.6121]
    assert params["noise_d.psi"] == [1.0, -2.0, 1.0]
    assert all("." not in k or isinstance(v, list) for k, v in params.items())
    assert EpsacConfig.from_parameters(params) == cfg
    with pytest.raises(ValueError, match=r"^gain: not an EpsacConfig parameter"):
        EpsacConfig.from_parameters({"gain": 1.0})
    partial = {k: v for k, v in params.items() if k != "noise_d.psi"}
    with pytest.raises(ValueError, match=r"^noise_d\.psi"):
        EpsacConfig.from_parameters(partial)


def test_parameter_file_is_the_default_config(repo_root):
    text = (repo_root / "src/epsac_controller/config/epsac.yaml").read_text()
    params = yaml.safe_load(text)["/**"]["ros__parameters"]

    def flatten(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flatten(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}", v

    controller = {row.name for row in PARAMETERS}  # the rest are the node's own
    flat = {k: v for k, v in flatten(params) if k in controller}
    assert EpsacConfig.from_parameters(flat) == EpsacConfig()


def test_controller_refuses_a_non_config():
    with pytest.raises(ValueError, match=r"^config"):
        EpsacController({"strategy": "selfish"})  # type: ignore[arg-type]
