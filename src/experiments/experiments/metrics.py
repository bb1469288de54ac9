"""Performance metrics of a run over a time window: pure functions on arrays.

Error indices (Table II of the paper) come in two labelled conventions
(``docs/experiments.md``, docs/paper-errata.md §8):

``paper``
    Sums over the window's samples, errors in rad, time weight = absolute sim time
    ``t_k``:  ``ISE = Σ e_k²``, ``IAE = Σ |e_k|``, ``ITAE = Σ t_k |e_k|``. This is the
    convention Table II's magnitudes fit (ITAE/IAE ≈ 11 s for a window starting at 10.5 s).
``integral``
    Left-rectangle integrals with time measured from the window start ``t0``:
    ``ISE = Ts Σ e_k²``, ``IAE = Ts Σ |e_k|``, ``ITAE = Ts Σ (t_k - t0) |e_k|``.

Per axis ``e = r - y``; ``total = pitch + yaw``. Times are the run's sim time, from its
first ``joint_states`` stamp. A window ``[t0, t1)`` holds the samples with
``t0 <= t_k < t1`` (compared in integer nanoseconds, so exact).

Step-response figures (overshoot, 10-90 % rise time, 2 % settling time) are taken on the
first setpoint change of an axis inside the window, over the interval from that change up
to the next setpoint change on *any* axis or the window's end, whichever comes first (a
later step of the other axis disturbs this one through the coupling, and that is not
this step's response); the step records that interval (``interval_s``), what ends it
(``ends_at``) and the other axis' largest error over it (the coupling,
``other_axis_max_abs_error_rad``). Crossing times are linearly interpolated between samples.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from experiments.rundata import RunData

__all__ = [
    "CONVENTIONS",
    "INPUTS",
    "SATURATION_TOL_V",
    "EmptyWindowError",
    "error_indices",
    "input_metrics",
    "run_metrics",
    "step_response",
    "step_segments",
    "window_metrics",
    "window_slice",
]

CONVENTIONS: tuple[str, str] = ("paper", "integral")
AXES: tuple[str, str] = ("pitch", "yaw")
INPUTS: tuple[str, str] = ("V_mp", "V_my")
#: A voltage within this of a limit counts as saturated; requested and applied voltages
#: further apart than this count as clipped, V.
SATURATION_TOL_V: float = 1e-3
#: Fraction of a window (its end) over which the steady-state error is averaged.
STEADY_STATE_FRACTION: float = 0.1


class EmptyWindowError(ValueError):
    """A window ``[t0, t1)`` that holds no ``joint_states`` sample of the run.

    Attributes:
        t0, t1: The window, s.
        covered: First and last sample time of the run, s.
        name: The window's name, where known.
        source: The run's bag, where known.
    """

    def __init__(self, t0: float, t1: float, covered: tuple[float, float], name: str = "",
                 source: str = "") -> None:
        self.t0, self.t1, self.covered, self.name, self.source = t0, t1, covered, name, source
        where = f"{source}: " if source else ""
        what = f"window {name!r}" if name else "window"
        super().__init__(f"{where}{what} [{t0:g}, {t1:g}) s holds no joint_states sample"
                         f" (the run covers [{covered[0]:g}, {covered[1]:g}] s)")

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.t0, self.t1, self.covered, self.name, self.source))


def seconds_to_ns(t: float) -> int:
    """``t`` seconds as integer nanoseconds (rounded to the nearest ns)."""
    return round(t * 1e9)


def window_slice(stamps_ns: np.ndarray, t0: float, t1: float) -> slice:
    """Index range of the samples with ``t0 <= t_k < t1`` (stamps sorted, in ns)."""
    lo = int(np.searchsorted(stamps_ns, seconds_to_ns(t0), side="left"))
    hi = int(np.searchsorted(stamps_ns, seconds_to_ns(t1), side="left"))
    return slice(lo, hi)


def error_indices(t: np.ndarray, e: np.ndarray, *, t0: float, Ts: float,
                  convention: str) -> dict[str, float]:
    """ISE, IAE and ITAE of the error samples ``e`` taken at times ``t`` (s).

    ``paper``: ``Σe²``, ``Σ|e|``, ``Σ t|e|`` (absolute time; Table II's convention).
    ``integral``: ``Ts·Σe²``, ``Ts·Σ|e|``, ``Ts·Σ (t - t0)|e|``.
    """
    e = np.asarray(e, dtype=float)
    t = np.asarray(t, dtype=float)
    abs_e = np.abs(e)
    if convention == "paper":
        return {"ISE": float(np.sum(e * e)), "IAE": float(np.sum(abs_e)),
                "ITAE": float(np.sum(t * abs_e))}
    if convention == "integral":
        return {"ISE": float(Ts * np.sum(e * e)), "IAE": float(Ts * np.sum(abs_e)),
                "ITAE": float(Ts * np.sum((t - t0) * abs_e))}
    raise ValueError(f"convention: {convention!r} is not one of {', '.join(CONVENTIONS)}")


def _crossing(t: np.ndarray, s: np.ndarray, level: float) -> float | None:
    """First time the normalised response ``s`` reaches ``level`` (interpolated)."""
    above = np.nonzero(s >= level)[0]
    if above.size == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    s0, s1 = s[k - 1], s[k]
    return float(t[k - 1] + (level - s0) / (s1 - s0) * (t[k] - t[k - 1]))


def step_response(t: np.ndarray, y: np.ndarray, r: np.ndarray, *, k_step: int,
                  r_before: float, band: float = 0.02) -> dict[str, Any]:
    """Overshoot, rise and settling time of ``y`` after a setpoint step.

    Args:
        t: Sample times of the response segment, s (``t[0]`` is the step's sample; the
            segment ends where the step's figures stop being measured).
        y: Output over the segment, rad.
        r: Setpoint over the segment (constant: the value after the step), rad.
        k_step: Index of the step's sample in the run (reported only).
        r_before: Setpoint just before the step, rad.
        band: Settling band as a fraction of the step size (2 % by default).

    Returns:
        ``step_time_s``, ``from_rad``, ``to_rad``, ``overshoot_pct`` (of the step size),
        ``overshoot_rad``, ``rise_time_s`` (10 % to 90 %, ``None`` if 90 % is never
        reached), ``settling_time_s`` (from the step to the last entry into the band,
        ``None`` if the response ends outside it).
    """
    r_after = float(r[0])
    delta = r_after - r_before
    s = (np.asarray(y, dtype=float) - r_before) / delta
    peak = float(np.max(s))
    overshoot = max(0.0, peak - 1.0)
    t10 = _crossing(t, s, 0.1)
    t90 = _crossing(t, s, 0.9)
    rise = None if (t10 is None or t90 is None) else t90 - t10
    outside = np.nonzero(np.abs(s - 1.0) > band)[0]
    settling: float | None
    if outside.size == 0:
        settling = 0.0
    elif int(outside[-1]) == s.size - 1:
        settling = None
    else:
        k = int(outside[-1])
        d0, d1 = abs(s[k] - 1.0), abs(s[k + 1] - 1.0)
        frac = (d0 - band) / (d0 - d1) if d0 != d1 else 1.0
        settling = float(t[k] + frac * (t[k + 1] - t[k]) - t[0])
    return dict(
        step_time_s=float(t[0]), step_index=int(k_step), from_rad=float(r_before),
        to_rad=r_after, overshoot_pct=100.0 * overshoot, overshoot_rad=overshoot * abs(delta),
        rise_time_s=rise, settling_time_s=settling,
    )


def _changes(r: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Samples ``k`` in ``[lo, hi)`` (``k >= 1``) where the setpoint ``r`` (one axis)
    differs from sample ``k - 1``."""
    start = max(lo, 1)
    if start >= hi:
        return np.zeros(0, dtype=np.int64)
    return start + np.nonzero(r[start:hi] != r[start - 1:hi - 1])[0]


def step_segments(setpoint: np.ndarray, lo: int, hi: int) -> list[tuple[int, int, str] | None]:
    """Per axis, the first setpoint change in ``[lo, hi)`` and the segment its figures are
    measured over: ``(k, end, ends_at)`` with ``end`` the next change on any axis after
    ``k`` or ``hi``, and ``ends_at`` naming it (``"pitch step"``, ``"yaw step"``,
    ``"window end"``); ``None`` for an axis without a change.

    ``setpoint`` is ``(n, 2)``, columns in :data:`AXES` order.
    """
    changes = [_changes(setpoint[:, i], lo, hi) for i in range(len(AXES))]
    out: list[tuple[int, int, str] | None] = []
    for ch in changes:
        if ch.size == 0:
            out.append(None)
            continue
        k = int(ch[0])
        end, ends_at = hi, "window end"
        for axis, other in zip(AXES, changes, strict=True):
            later = other[other > k]
            if later.size and int(later[0]) < end:
                end, ends_at = int(later[0]), f"{axis} step"
        out.append((k, end, ends_at))
    return out


def input_metrics(command: np.ndarray, requested: np.ndarray, *, Ts: float,
                  v_min: float, v_max: float) -> dict[str, float | None]:
    """Control-effort figures of one input over a window.

    ``rms_v``: RMS of the applied voltage; ``total_variation_v``: ``Σ|V_k - V_k-1|``
    (control activity); ``min_applied_v`` / ``max_applied_v``; ``peak_applied_v`` /
    ``peak_requested_v``: the signed value of largest magnitude; ``time_saturated_s``:
    time at a limit (within :data:`SATURATION_TOL_V`); ``time_clipped_s``: time the
    requested voltage differs from the applied one (clipping active).
    """
    v = np.asarray(command, dtype=float)
    req = np.asarray(requested, dtype=float)
    if v.size == 0:
        return {"rms_v": None, "total_variation_v": None, "min_applied_v": None,
                "max_applied_v": None, "peak_applied_v": None, "peak_requested_v": None,
                "time_saturated_s": None, "time_clipped_s": None}
    at_limit = (np.abs(v - v_min) <= SATURATION_TOL_V) | (np.abs(v - v_max) <= SATURATION_TOL_V)
    known = np.isfinite(req)
    out: dict[str, float | None] = {
        "rms_v": float(np.sqrt(np.mean(v * v))),
        "total_variation_v": float(np.sum(np.abs(np.diff(v)))),
        "min_applied_v": float(np.min(v)),
        "max_applied_v": float(np.max(v)),
        "peak_applied_v": float(v[int(np.argmax(np.abs(v)))]),
        "time_saturated_s": float(Ts * np.count_nonzero(at_limit)),
    }
    if np.any(known):
        rk = req[known]
        out["peak_requested_v"] = float(rk[int(np.argmax(np.abs(rk)))])
        out["time_clipped_s"] = float(
            Ts * np.count_nonzero(np.abs(rk - v[known]) > SATURATION_TOL_V))
    else:
        out["peak_requested_v"] = None
        out["time_clipped_s"] = None
    return out


def window_metrics(run: RunData, t0: float, t1: float, *,
                   v_min: tuple[float, float], v_max: tuple[float, float]) -> dict[str, Any]:
    """Every metric of ``run`` over the window ``[t0, t1)`` (see the module docstring)."""
    Ts = run.Ts
    sl = window_slice(run.rel_stamps_ns, t0, t1)
    if sl.stop <= sl.start:
        raise EmptyWindowError(t0, t1, (float(run.t[0]), float(run.t[-1])))
    t = run.t[sl]
    err = run.error[sl]
    indices: dict[str, Any] = {}
    for conv in CONVENTIONS:
        per_axis = {axis: error_indices(t, err[:, i], t0=t0, Ts=Ts, convention=conv)
                    for i, axis in enumerate(AXES)}
        per_axis["total"] = {k: per_axis["pitch"][k] + per_axis["yaw"][k]
                             for k in ("ISE", "IAE", "ITAE")}
        indices[conv] = per_axis
    n = sl.stop - sl.start
    n_ss = max(1, math.ceil(STEADY_STATE_FRACTION * n))
    axes: dict[str, Any] = {}
    segments = step_segments(run.setpoint, sl.start, sl.stop)
    for i, axis in enumerate(AXES):
        r_axis = run.setpoint[:, i]
        response = None
        segment = segments[i]
        if segment is not None:
            k, end, ends_at = segment
            response = step_response(run.t[k:end], run.position[k:end, i], r_axis[k:end],
                                     k_step=k, r_before=float(r_axis[k - 1]))
            t_end = t1 if ends_at == "window end" else float(run.t[end])
            response["interval_s"] = [float(run.t[k]), t_end]
            response["ends_at"] = ends_at
            response["other_axis_max_abs_error_rad"] = float(
                np.max(np.abs(run.error[k:end, 1 - i])))
        axes[axis] = {
            "max_abs_error_rad": float(np.max(np.abs(err[:, i]))),
            "steady_state_error_rad": float(np.mean(err[-n_ss:, i])),
            "step": response,
        }
    csl = window_slice(run.rel_command_stamps_ns, t0, t1)
    inputs = {
        name: input_metrics(run.command[csl, j], run.requested[csl, j], Ts=Ts,
                            v_min=v_min[j], v_max=v_max[j])
        for j, name in enumerate(INPUTS)
    }
    return {"t0": t0, "t1": t1, "samples": n, "Ts": Ts, "indices": indices, "axes": axes,
            "inputs": inputs}


def run_metrics(run: RunData, windows: Mapping[str, tuple[float, float]], *,
                v_min: tuple[float, float], v_max: tuple[float, float]) -> dict[str, Any]:
    """:func:`window_metrics` for every named window of a run.

    Raises:
        EmptyWindowError: A window holds no sample (it names the window).
    """
    out = {}
    for name, (t0, t1) in windows.items():
        try:
            out[name] = window_metrics(run, t0, t1, v_min=v_min, v_max=v_max)
        except EmptyWindowError as err:
            raise EmptyWindowError(t0, t1, err.covered, name=name) from None
    return out
