"""What the cores promise the node layer: refusals that carry their field, and two
controllers behind one interface (heli_contract.validation, heli_contract.controller)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from epsac_controller import EpsacConfig, EpsacController
from heli_contract.controller import Controller, make_controller
from heli_contract.diagnostics import DIAGNOSTIC_KEYS, encode_status, status_numbers
from heli_contract.validation import FieldError
from heli_sim import HeliParams, PlantConfig, parameter_set
from heli_sim.node_parameters import plant_from_parameters
from lqr_controller import LqrConfig, LqrController

# (what is built, the refused input, .field, .value, the start of str())
REFUSALS: list[tuple[Callable[..., Any], dict[str, Any], str, object, str]] = [
    (parameter_set, {"name": "table_ii"}, "parameter_set", "table_ii",
     "parameter_set: unknown set"),
    (lambda **kw: parameter_set("table_i", **kw), {"m_heli": -1.0}, "m_heli", -1.0,
     "m_heli: must be > 0 (kg), got -1.0"),
    (lambda **kw: parameter_set("table_i", **kw), {"K_zz": 1.0}, "K_zz", 1.0,
     "K_zz: unknown parameter (known: J_eqp"),
    (PlantConfig, {"v_max": (10.0, -20.0)}, "v_max", (10.0, -20.0), "v_max: V_my upper limit"),
    (PlantConfig, {"substeps": 0}, "substeps", 0, "substeps: must be >= 1, got 0"),
    (PlantConfig, {"noise_std": (0.1, -1.0)}, "noise_std", (0.1, -1.0), "noise_std: must be >= 0"),
    (plant_from_parameters, {"values": {"noise_enabled": "yes"}}, "noise_enabled", "yes",
     "noise_enabled: expected true or false"),
    (plant_from_parameters, {"values": {"rate": 100}}, "rate", 100,
     "rate: unknown heli_sim parameter"),
    (plant_from_parameters, {"values": {"Ts": -0.01}}, "Ts", -0.01, "Ts: must be > 0 (s)"),
    (EpsacConfig, {"strategy": "greedy"}, "strategy", "greedy", "strategy: must be one of"),
    (EpsacConfig, {"N1": 5, "N2": 3}, "N2", 3, "N2[0]: must be >= N1[0] = 5, got 3"),
    (EpsacConfig, {"Nu": [1, 20]}, "Nu", 20, "Nu[1]: must be <= N2"),
    (EpsacConfig, {"noise_c": [[1.0, -1.5], [1.0]]}, "noise_c", (1.0, -1.5),
     "noise_c[0]: roots must lie strictly inside the unit circle"),
    (EpsacConfig, {"model_num": [[[1.0, 0.0, 0.0], [0.07898]], [[0.2542], [0.6121]]]},
     "model_num", (1.0, 0.0, 0.0), "model_num[0][0]: the entry must be strictly proper"),
    (EpsacConfig.from_parameters, {"params": {"model_num.theta.v_mp": [1.0]}},
     "model_num.psi.v_mp", None, "model_num.psi.v_mp: model_num needs exactly one parameter"),
    (LqrConfig, {"r_diag": [0.05, 0.0]}, "r_diag", 0.0, "r_diag[1]: must be > 0"),
    (LqrConfig, {"anti_windup": "no"}, "anti_windup", "no", "anti_windup: expected a bool"),
    (LqrConfig.from_parameters, {"params": {"a_matrix": [1.0, 2.0, 3.0]}}, "a_matrix",
     [1.0, 2.0, 3.0], "a_matrix: expected n_x² values (row-major), got 3"),
    (lambda **kw: LqrController(LqrConfig(**kw)), {"b_matrix": [[0.0, 0.0]] * 4},  # no input
     "q_diag", None, "q_diag: the discrete Riccati equation has no stabilising solution"),
]


@pytest.mark.parametrize(("build", "kwargs", "field", "value", "message"), REFUSALS)
def test_refusals_name_their_field(build: Callable[..., Any], kwargs: dict[str, Any],
                                   field: str, value: object, message: str) -> None:
    with pytest.raises(FieldError) as info:
        build(**kwargs)
    assert info.value.field == field
    if value is not None:
        assert info.value.value == value
    assert str(info.value).startswith(message)


@pytest.mark.parametrize(("cls", "typo", "meant"), [(EpsacConfig, "Nuu", "Nu"),
                                                    (LqrConfig, "q_diagonal", "q_diag"),
                                                    (PlantConfig, "Tss", "Ts"),
                                                    (HeliParams, "m_heil", "m_heli")])
def test_an_unknown_keyword_is_a_field_error_naming_it(cls: type, typo: str, meant: str) -> None:
    with pytest.raises(FieldError) as info:
        cls(horizon_length=3)
    assert info.value.field == "horizon_length"
    assert str(info.value).startswith(f"horizon_length: unknown {cls.__name__} field (known: ")
    with pytest.raises(FieldError) as info:
        cls(**{typo: 1.0})
    assert (info.value.field, info.value.value) == (typo, 1.0)
    assert str(info.value) == f"{typo}: unknown {cls.__name__} field (did you mean {meant!r}?)"


def test_a_refused_reconfigure_names_the_field_and_changes_nothing() -> None:
    for ctrl, bad in ((EpsacController(), {"N2": 0}), (LqrController(), {"u_min": [30, 0]})):
        before = ctrl.config
        with pytest.raises(FieldError) as info:
            ctrl.reconfigure(**bad)
        assert info.value.field == next(iter(bad))
        assert ctrl.config is before


# (type, measurement, sample measurement at rest at the origin)
CONTROLLERS = [("epsac", "outputs", [0.0, 0.0]), ("lqr", "state", [0.0, 0.0, 0.0, 0.0])]


@pytest.mark.parametrize(("kind", "measurement", "x"), CONTROLLERS)
def test_both_controllers_implement_the_interface(kind: str, measurement: str,
                                                   x: list[float]) -> None:
    ctrl = make_controller(kind, {})
    assert isinstance(ctrl, Controller)
    assert ctrl.measurement == type(ctrl).measurement == measurement
    assert type(ctrl) is {"epsac": EpsacController, "lqr": LqrController}[kind]
    v = ctrl.step(np.array(x), [0.1, 0.2])
    assert v.shape == (2,) and 0.0 <= v[0] <= 20.0 and -10.0 <= v[1] <= 10.0
    diag = ctrl.diagnostics.as_dict()
    assert diag["step"] == 1 and diag["controller"] == kind
    numbers = status_numbers(encode_status(diag, f"{kind}_controller").values)
    assert set(numbers) == set(DIAGNOSTIC_KEYS)
    assert [numbers["requested_v_mp"], numbers["requested_v_my"]] == [
        diag["requested_v_mp"], diag["requested_v_my"]]
    with pytest.raises(ValueError, match=r"^(y|x):"):
        ctrl.step(np.array(x[:-1]), [0.1, 0.2])  # the wrong measurement is refused
    ctrl.reset()
    assert ctrl.diagnostics.as_dict()["step"] == 0


@pytest.mark.parametrize(("kind", "measurement", "x"), CONTROLLERS)
def test_config_fields_round_trip_through_the_registry(kind: str, measurement: str,
                                                        x: list[float]) -> None:
    ctrl = make_controller(kind, {"u_max": [19.0, 9.0], "Ts": 0.01})
    again = make_controller(kind, ctrl.config.as_dict())
    assert again.config == ctrl.config
    assert again.config.as_parameters() == ctrl.config.as_parameters()
    ctrl.reconfigure(u_max=[12.0, 9.0])
    v = ctrl.step(np.array(x), [0.5, 0.0])  # a large pitch step saturates the pitch motor
    assert v[0] == 12.0
    assert math.isfinite(ctrl.diagnostics.as_dict()["solve_time_s"])
