"""Speed (and accuracy) of one 10 ms plant step, against solve_ivp baselines.

Run:
    .venv/bin/python benchmarks/bench_plant.py [--set table_i|identified] [--steps N] [--json]

Prints, for ``HeliPlant.step`` (the fixed-step RK4 on Python floats) at the default and
other substep counts: median and p99 wall time of one step, the real-time factor
(``Ts / median``) and the maximum angle error over 10 s of random voltages and torques
against ``solve_ivp`` (DOP853, rtol = atol = 1e-12). Baselines measured in the same run
and reported as ratios: the same RK4 scheme on numpy arrays through
``heli_sim.dynamics``, and ``solve_ivp`` called once per step (DOP853 at the reference
tolerance, and RK45 at rtol 1e-6 / atol 1e-9). The machine is shared: compare the ratios
of one run rather than absolute times across runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from heli_sim import PARAMETER_SETS, HeliParams, HeliPlant, PlantConfig, dynamics, parameter_set
from heli_sim.plant import DEFAULT_SUBSTEPS

TS = 0.01
ROUNDS = 5  # round-robin chunks per method


def _inputs(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    volts = rng.uniform([0.0, -10.0], [20.0, 10.0], size=(n, 2))
    torques = rng.normal(0.0, 0.05, size=(n, 2))
    return volts, torques


def _time_steps(step: Callable[[np.ndarray, np.ndarray], object], volts, torques) -> np.ndarray:
    """Wall time of each call ``step(v, tau)``, in seconds."""
    out = np.empty(len(volts))
    clock = time.perf_counter_ns
    for k in range(len(volts)):
        v, tau = volts[k], torques[k]
        t0 = clock()
        step(v, tau)
        out[k] = clock() - t0
    return out * 1e-9


def _plant_stepper(params: HeliParams, substeps: int, x0: np.ndarray):
    plant = HeliPlant(params, PlantConfig(Ts=TS, substeps=substeps), x0=x0)
    return plant, plant.step


def _numpy_rk4_stepper(params: HeliParams, substeps: int, x0: np.ndarray):
    """The same RK4 on numpy arrays through :func:`heli_sim.dynamics` (a baseline)."""
    state = {"x": np.array(x0, dtype=float)}
    h = TS / substeps

    def step(v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        v = np.clip(v, (0.0, -10.0), (20.0, 10.0))
        x = state["x"]
        for _ in range(substeps):
            k1 = dynamics(x, v, tau, params)
            k2 = dynamics(x + 0.5 * h * k1, v, tau, params)
            k3 = dynamics(x + 0.5 * h * k2, v, tau, params)
            k4 = dynamics(x + h * k3, v, tau, params)
            x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        state["x"] = x
        return x

    return state, step


def _solve_ivp_stepper(params: HeliParams, x0: np.ndarray, method: str, rtol: float, atol: float):
    state = {"x": np.array(x0, dtype=float)}

    def step(v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        v = np.clip(v, (0.0, -10.0), (20.0, 10.0))
        sol = solve_ivp(lambda _t, y: dynamics(y, v, tau, params), (0.0, TS), state["x"],
                        method=method, rtol=rtol, atol=atol)
        state["x"] = sol.y[:, -1]
        return state["x"]

    return state, step


def _trajectory(step, volts, torques) -> np.ndarray:
    return np.array([np.array(step(v, tau), dtype=float) for v, tau in zip(volts, torques,
                                                                           strict=True)])


def run(set_name: str, steps: int, seed: int) -> dict:
    params = parameter_set(set_name)
    rng = np.random.default_rng(seed)
    x0 = np.array([0.3, -0.2, 0.0, 0.0])
    acc_volts, acc_torques = _inputs(rng, 1000)  # 10 s for the accuracy column
    volts, torques = _inputs(rng, steps)
    np.clip(volts, (0.0, -10.0), (20.0, 10.0), out=volts)

    _, ref_step = _solve_ivp_stepper(params, x0, "DOP853", 1e-12, 1e-12)
    reference = _trajectory(ref_step, acc_volts, acc_torques)

    # (label, factory, steps timed, accuracy column?)
    methods = []
    for n in sorted({1, 2, 3, 4, DEFAULT_SUBSTEPS}):
        label = f"HeliPlant.step, RK4 x{n}" + (" (default)" if n == DEFAULT_SUBSTEPS else "")
        methods.append((label, lambda n=n: _plant_stepper(params, n, x0), steps, True))
    methods += [
        (f"numpy RK4 x{DEFAULT_SUBSTEPS} via dynamics()",
         lambda: _numpy_rk4_stepper(params, DEFAULT_SUBSTEPS, x0), min(steps, 5000), True),
        ("solve_ivp per step, RK45 rtol 1e-6 atol 1e-9",
         lambda: _solve_ivp_stepper(params, x0, "RK45", 1e-6, 1e-9), min(steps, 2000), True),
        ("solve_ivp per step, DOP853 rtol=atol=1e-12",
         lambda: _solve_ivp_stepper(params, x0, "DOP853", 1e-12, 1e-12), min(steps, 2000),
         False),
    ]
    # Time the methods round-robin, in chunks, so that load from other processes on the
    # shared machine falls on all of them alike.
    steppers = []
    for _, make, _, _ in methods:
        _, warm = make()
        _time_steps(warm, volts[:200], torques[:200])  # warm-up
        steppers.append(make()[1])
    times: list[list[np.ndarray]] = [[] for _ in methods]
    for r in range(ROUNDS):
        for i, (_, _, n_steps, _) in enumerate(methods):
            lo, hi = r * n_steps // ROUNDS, (r + 1) * n_steps // ROUNDS
            times[i].append(_time_steps(steppers[i], volts[lo:hi], torques[lo:hi]))
    rows = []
    for (label, make, n_steps, accuracy), chunks in zip(methods, times, strict=True):
        t = np.concatenate(chunks)
        err = None
        if accuracy:
            traj = _trajectory(make()[1], acc_volts, acc_torques)
            err = float(np.max(np.abs(traj[:, :2] - reference[:, :2])))
        rows.append({
            "method": label,
            "steps_timed": int(n_steps),
            "median_us": float(np.median(t) * 1e6),
            "p99_us": float(np.percentile(t, 99) * 1e6),
            "real_time_factor": float(TS / np.median(t)),
            "max_angle_error_rad": err,
        })

    default = next(r for r in rows if "(default)" in r["method"])
    for r in rows:
        r["ratio_to_default"] = r["median_us"] / default["median_us"]
    return {
        "parameter_set": set_name,
        "Ts": TS,
        "seed": seed,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "default_substeps": DEFAULT_SUBSTEPS,
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--set", choices=PARAMETER_SETS, default="table_i", dest="name")
    parser.add_argument("--steps", type=int, default=20000, help="steps timed per method")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.steps < 200:
        parser.error("--steps must be at least 200")
    result = run(args.name, args.steps, args.seed)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"plant step benchmark: set {result['parameter_set']}, Ts = {TS} s, "
          f"python {result['python']}, numpy {result['numpy']}")
    header = (f"{'method':48s} {'median us':>10s} {'p99 us':>9s} {'x real time':>12s} "
              f"{'vs default':>11s} {'max err rad':>12s}")
    print(header)
    print("-" * len(header))
    for r in result["rows"]:
        err = "-" if r["max_angle_error_rad"] is None else f"{r['max_angle_error_rad']:.2e}"
        print(f"{r['method']:48s} {r['median_us']:10.2f} {r['p99_us']:9.2f} "
              f"{r['real_time_factor']:12.0f} {r['ratio_to_default']:10.1f}x {err:>12s}")
    print("max err: largest |angle| difference over 10 s of random inputs against "
          "solve_ivp DOP853 rtol=atol=1e-12 (ZOH per sample)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
