"""Metrics on signals with known answers (first- and second-order step responses)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.metrics import (
    error_indices,
    input_metrics,
    step_response,
    window_metrics,
    window_slice,
)

TS = 0.01
TAU = 0.5
LIMITS = {"v_min": (0.0, -10.0), "v_max": (20.0, 10.0)}


def first_order_run(make_run, *, amplitude=0.4, t_step=1.0, duration=6.0):
    """Yaw follows ``A (1 - exp(-(t - t_step)/τ))`` after a setpoint step at ``t_step``."""
    t = np.arange(round(duration / TS) + 1) * TS
    r = np.zeros((t.size, 2))
    r[t >= t_step - 1e-12, 1] = amplitude
    y = np.zeros((t.size, 2))
    after = t >= t_step - 1e-12
    y[after, 1] = amplitude * (1.0 - np.exp(-(t[after] - t_step) / TAU))
    return make_run(t, y, r)


def test_window_is_half_open_and_exact():
    stamps = np.arange(0, 2001, dtype=np.int64) * 10_000_000
    sl = window_slice(stamps, 10.5, 12.5)
    assert (sl.start, sl.stop) == (1050, 1250)  # 200 samples, 10.50 .. 12.49 s


def test_first_order_indices_paper_convention_closed_form(make_run):
    """The paper's sums of a sampled exponential are geometric series."""
    A, t0 = 0.4, 1.0
    run = first_order_run(make_run, amplitude=A, t_step=t0)
    m = window_metrics(run, t0, 6.0, **LIMITS)
    q = math.exp(-TS / TAU)
    n = 500
    ks = np.arange(n)
    ise = A**2 * (1 - q ** (2 * n)) / (1 - q**2)
    iae = A * (1 - q**n) / (1 - q)
    itae = float(np.sum((t0 + ks * TS) * A * q**ks))
    paper = m["indices"]["paper"]["yaw"]
    assert paper["ISE"] == pytest.approx(ise, rel=1e-12)
    assert paper["IAE"] == pytest.approx(iae, rel=1e-12)
    assert paper["ITAE"] == pytest.approx(itae, rel=1e-12)
    assert m["indices"]["paper"]["pitch"] == {"ISE": 0.0, "IAE": 0.0, "ITAE": 0.0}
    assert m["indices"]["paper"]["total"]["IAE"] == pytest.approx(iae)


def test_first_order_indices_integral_convention_match_the_integrals(make_run):
    """∫A²e^{-2t/τ} = A²τ/2, ∫Ae^{-t/τ} = Aτ, ∫tAe^{-t/τ} = Aτ² (to O(Ts) for the sums)."""
    A = 0.4
    run = first_order_run(make_run, amplitude=A)
    integral = window_metrics(run, 1.0, 6.0, **LIMITS)["indices"]["integral"]["yaw"]
    assert integral["ISE"] == pytest.approx(A**2 * TAU / 2, rel=2 * TS / TAU)
    assert integral["IAE"] == pytest.approx(A * TAU, rel=TS / TAU)
    assert integral["ITAE"] == pytest.approx(A * TAU**2, rel=TS / TAU)
    # Same samples, the paper's sums without Ts:
    paper = window_metrics(run, 1.0, 6.0, **LIMITS)["indices"]["paper"]["yaw"]
    assert paper["ISE"] == pytest.approx(integral["ISE"] / TS)
    assert paper["IAE"] == pytest.approx(integral["IAE"] / TS)


def test_itae_time_weight_absolute_vs_from_window_start():
    t = 10.0 + np.arange(100) * TS
    e = np.full(100, 0.2)
    paper = error_indices(t, e, t0=10.0, Ts=TS, convention="paper")
    integral = error_indices(t, e, t0=10.0, Ts=TS, convention="integral")
    assert paper["ITAE"] == pytest.approx(0.2 * t.sum())
    assert integral["ITAE"] == pytest.approx(TS * 0.2 * (t - 10.0).sum())
    assert paper["ITAE"] / paper["IAE"] == pytest.approx(t.mean())
    with pytest.raises(ValueError, match="convention"):
        error_indices(t, e, t0=10.0, Ts=TS, convention="trapezoid")


def test_first_order_step_figures(make_run):
    """Rise 10-90 %: τ ln 9; 2 % settling: τ ln 50; no overshoot."""
    run = first_order_run(make_run)
    step = window_metrics(run, 0.5, 6.0, **LIMITS)["axes"]["yaw"]["step"]
    assert step["step_time_s"] == pytest.approx(1.0)
    assert step["overshoot_pct"] == 0.0
    assert step["rise_time_s"] == pytest.approx(TAU * math.log(9), abs=1e-4)
    assert step["settling_time_s"] == pytest.approx(TAU * math.log(50), abs=1e-4)
    assert window_metrics(run, 0.5, 6.0, **LIMITS)["axes"]["pitch"]["step"] is None


def test_unsettled_response_has_no_settling_time(make_run):
    run = first_order_run(make_run, duration=2.0)  # ends 1 s = 2τ after the step: 13.5 % off
    step = window_metrics(run, 0.0, 2.0, **LIMITS)["axes"]["yaw"]["step"]
    assert step["settling_time_s"] is None
    assert step["rise_time_s"] is None  # 86.5 % at the end: 90 % never reached


def test_second_order_overshoot_matches_closed_form():
    zeta, wn, ts = 0.3, 8.0, 1e-3
    t = np.arange(0, 4.0, ts)
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    res = step_response(t, 2.0 * y, np.full(t.size, 2.0), k_step=0, r_before=0.0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert res["overshoot_pct"] == pytest.approx(expected, abs=1e-3)
    assert res["overshoot_rad"] == pytest.approx(2.0 * expected / 100, abs=1e-5)


def test_negative_step_is_normalised(make_run):
    run = first_order_run(make_run, amplitude=-0.3)
    step = window_metrics(run, 0.5, 6.0, **LIMITS)["axes"]["yaw"]["step"]
    assert step["to_rad"] == -0.3
    assert step["rise_time_s"] == pytest.approx(TAU * math.log(9), abs=1e-4)


def test_steady_state_error_and_peak_error(make_run):
    t = np.arange(201) * TS
    r = np.zeros((201, 2))
    r[:, 0] = 0.3
    y = np.zeros((201, 2))
    y[:, 0] = 0.28
    y[50, 1] = -0.07
    m = window_metrics(make_run(t, y, r), 0.0, 2.0, **LIMITS)
    assert m["axes"]["pitch"]["steady_state_error_rad"] == pytest.approx(0.02)
    assert m["axes"]["yaw"]["max_abs_error_rad"] == pytest.approx(0.07)
    assert m["samples"] == 200


def test_input_metrics_saturation_clipping_and_peaks():
    v = np.array([18.0, 20.0, 20.0, 19.0, 11.0])
    req = np.array([18.0, 35.0, 20.0, 19.0, -120.0])
    out = input_metrics(v, req, Ts=TS, v_min=0.0, v_max=20.0)
    assert out["time_saturated_s"] == pytest.approx(2 * TS)
    assert out["time_clipped_s"] == pytest.approx(2 * TS)
    assert out["peak_requested_v"] == -120.0
    assert out["peak_applied_v"] == 20.0
    assert (out["min_applied_v"], out["max_applied_v"]) == (11.0, 20.0)
    assert out["total_variation_v"] == pytest.approx(2 + 0 + 1 + 8)
    assert out["rms_v"] == pytest.approx(math.sqrt(np.mean(v**2)))
    unknown = input_metrics(v, np.full(5, np.nan), Ts=TS, v_min=0.0, v_max=20.0)
    assert unknown["peak_requested_v"] is None and unknown["time_clipped_s"] is None


def test_empty_window_is_refused(make_run):
    run = first_order_run(make_run)
    with pytest.raises(ValueError, match="holds no joint_states sample"):
        window_metrics(run, 10.0, 11.0, **LIMITS)


def test_a_step_is_measured_until_the_next_setpoint_change_on_any_axis(make_run):
    """Pitch steps at 1 s and settles cleanly; at 3 s a yaw step bumps pitch by 10 % of its
    step through the coupling. Over the whole window the pitch step's figures stop at the
    yaw step: no overshoot, and settled, as in a window of its own."""
    t = np.arange(round(6.0 / TS) + 1) * TS
    r = np.zeros((t.size, 2))
    r[t >= 1.0 - 1e-12, 0] = 0.2
    r[t >= 3.0 - 1e-12, 1] = 0.3
    y = np.zeros((t.size, 2))
    after = t >= 1.0 - 1e-12
    y[after, 0] = 0.2 * (1.0 - np.exp(-(t[after] - 1.0) / 0.1))
    bump = (t >= 3.0 - 1e-12) & (t < 4.0)
    y[bump, 0] += 0.02 * np.sin(np.pi * (t[bump] - 3.0))
    late = t >= 3.0 - 1e-12
    y[late, 1] = 0.3 * (1.0 - np.exp(-(t[late] - 3.0) / 0.1))
    run = make_run(t, y, r)
    full = window_metrics(run, 0.0, 6.0, **LIMITS)["axes"]
    own = window_metrics(run, 1.0, 3.0, **LIMITS)["axes"]
    pitch, pitch_own = full["pitch"]["step"], own["pitch"]["step"]
    assert pitch["interval_s"] == [1.0, 3.0]
    assert pitch["ends_at"] == "yaw step"
    assert pitch["overshoot_pct"] == 0.0  # the bump (10 %) lies after the interval
    assert pitch["settling_time_s"] == pytest.approx(0.1 * math.log(50), abs=1e-3)
    for key in ("overshoot_pct", "rise_time_s", "settling_time_s"):
        assert pitch[key] == pitch_own[key], key
    assert pitch_own["ends_at"] == "window end" and pitch_own["interval_s"] == [1.0, 3.0]
    assert pitch["other_axis_max_abs_error_rad"] == 0.0  # yaw still at rest before 3 s
    yaw = full["yaw"]["step"]
    assert yaw["interval_s"] == [3.0, 6.0] and yaw["ends_at"] == "window end"
    assert yaw["other_axis_max_abs_error_rad"] == pytest.approx(0.02, abs=1e-3)
