"""Closed loop with the heli_sim plant: steady state, offsets and remedies, strategies."""

from __future__ import annotations

import numpy as np
import pytest

from epsac_controller import EpsacConfig, EpsacController
from heli_sim import parameter_set, trim

VARIANTS = [(s, c) for s in ("solidary", "selfish") for c in ("clipping", "constrained")]
STEPS = 2000  # 20 s: pitch step at 0, yaw step at 8 s


def _reference(k):
    return [0.2, 0.0] if k < 800 else [0.2, 0.4]


@pytest.mark.parametrize(("strategy", "constraints"), VARIANTS)
def test_identified_plant_reaches_zero_steady_state_error(strategy, constraints, closed_loop):
    ctrl = EpsacController(EpsacConfig(strategy=strategy, constraints=constraints))
    y, _, _ = closed_loop(ctrl, "identified", _reference, STEPS)
    err = np.array(_reference(STEPS - 1)) - y[-100:]
    assert np.max(np.abs(err)) < 2e-4, np.max(np.abs(err), axis=0)
    assert ctrl.fallbacks == 0


@pytest.mark.parametrize(("strategy", "constraints"), [VARIANTS[0], VARIANTS[3]])
def test_table_i_plant_keeps_a_yaw_offset_with_the_defaults(strategy, constraints, closed_loop):
    """u_op is not Table I's trim; the yaw filter 1/(1-q⁻¹) leaves an offset
    (docs/paper-errata.md §12)."""
    ctrl = EpsacController(EpsacConfig(strategy=strategy, constraints=constraints))
    y, _, _ = closed_loop(ctrl, "table_i", _reference, STEPS)
    yaw_err = 0.4 - y[-100:, 1]
    assert np.min(np.abs(yaw_err)) > 5e-3  # a real, persistent offset
    assert np.ptp(yaw_err) < 1e-3  # constant, not a transient
    assert np.max(np.abs(0.2 - y[-100:, 0])) < 2e-4  # pitch has (1-q⁻¹)²: no offset


@pytest.mark.parametrize(
    "remedy",
    ["yaw_filter", "u_op_at_trim"],
)
def test_table_i_offset_remedies(remedy, closed_loop):
    cfg = EpsacConfig(strategy="selfish", constraints="constrained")
    if remedy == "yaw_filter":
        cfg = cfg.replace(noise_d=((1.0, -2.0, 1.0), (1.0, -2.0, 1.0)))
    else:
        cfg = cfg.replace(u_op=tuple(trim(parameter_set("table_i"))))
    ctrl = EpsacController(cfg)
    y, _, _ = closed_loop(ctrl, "table_i", _reference, 2500)
    err = np.array([0.2, 0.4]) - y[-100:]
    assert np.max(np.abs(err)) < 5e-4, np.max(np.abs(err), axis=0)


def test_large_yaw_step_selfish_keeps_pitch_stiller_and_clipping_overreaches(closed_loop):
    def ref(k):
        return [0.2, 0.0] if k < 300 else [0.2, 1.0]

    runs = {}
    for name, cfg in {
        "solidary-constrained": EpsacConfig(constraints="constrained"),
        "selfish-constrained": EpsacConfig(strategy="selfish", constraints="constrained"),
        "solidary-clipping": EpsacConfig(),
    }.items():
        runs[name] = closed_loop(EpsacController(cfg), "identified", ref, 700)
    window = slice(300, 700)
    dev = {n: np.max(np.abs(y[window, 0] - 0.2)) for n, (y, _, _) in runs.items()}
    assert dev["selfish-constrained"] < 0.5 * dev["solidary-constrained"], dev
    _, v_clip, req_clip = runs["solidary-clipping"]
    assert np.max(np.abs(req_clip[window, 1])) > 50.0  # asks far outside ±10 V
    assert np.max(np.abs(v_clip[:, 1])) <= 10.0
    for name in ("solidary-constrained", "selfish-constrained"):
        _, _, req = runs[name]
        assert np.all(req[:, 1] <= 10.0 + 1e-6) and np.all(req[:, 1] >= -10.0 - 1e-6)
