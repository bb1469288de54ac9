"""Benchmark of the experiments pipeline: the paper reproduction, stepping, bags, metrics.

    .venv/bin/python benchmarks/bench_experiments.py [--skip-hour] [--hour-bag DIR]

Prints (targets of issue 4 on the project's 2-core machine in brackets):

1. the wall time of the whole reproduction (``heli-experiments reproduce``: 8 runs,
   bags, metrics, figures, report) in process and through the console script, with
   where the time goes [<= 10 s];
2. the real-time factor of each run's closed-loop stepping (plant + controller + the
   runner's recording; best of 3), and of the bare plant + controller loop [>= 100x];
3. bag writing per step: the fast encoders against ``rosbags``' serialiser (same bytes);
4. metrics over a 1-hour, 100 Hz bag (360 000 steps, ~1.8 M messages) [<= 5 s], and the
   bulk reader against ``rosbags``' reader and deserialiser on a 1-minute bag.

Numbers are noisy on a shared machine: compare ratios measured in one run.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def bench_reproduction(tmp: Path) -> None:
    from experiments.reproduce import reproduce

    print("== 1-2. the paper reproduction (in process)")
    # Warm-up (imports, type store, matplotlib), not timed.
    reproduce(tmp / "warm_up", progress=None, jobs=1, extra_table_i=False)
    for jobs in (2, 1):
        start = time.perf_counter()
        _, t = reproduce(tmp / f"reproduction_{jobs}", progress=None, jobs=jobs)
        wall = time.perf_counter() - start
        print(f"whole reproduction with --jobs {jobs}: {wall:.2f} s  [target <= 10 s]")
    stepping = sum(r.stepping_s for r in t.runs)
    bags = sum(r.bag_s for r in t.runs)
    print(f"  (--jobs 1) stepping {stepping:.2f} s, bags {bags:.2f} s, metrics from bags"
          f" {t.metrics_s:.2f} s, figures {t.figures_s:.2f} s, report {t.report_s:.3f} s,"
          f" other {wall - stepping - bags - t.metrics_s - t.figures_s - t.report_s:.2f} s")
    print("== 2. closed-loop stepping per run (best of 3, serial, apart from the pipeline)")
    print("  run                                             sim (s)  stepping (s)  real-time x"
          "  diagnostics (s)  bare loop x")
    worst = None
    for r in t.runs:
        best, diag, bare = _best_of_3(r.run)
        rtf = r.simulated_s / best
        print(f"  {r.run:<46} {r.simulated_s:7.1f}  {best:12.3f}  {rtf:11.0f}"
              f"  {diag:15.3f}  {r.simulated_s / bare:11.0f}")
        if worst is None or rtf < worst[1]:
            worst = (r.run, rtf)
    print("  (stepping = plant + controller + the runner's recording; diagnostics = collecting"
          " the controller's diagnostics dict each step, timed apart; bare loop = nothing but"
          " plant.step and controller.step)")
    print(f"  slowest stepping: {worst[0]} at {worst[1]:.0f}x real time  [target >= 100x]")
    cli = ROOT / ".venv" / "bin" / "heli-experiments"
    if cli.exists():  # cold: a new interpreter, its imports, default --jobs
        start = time.perf_counter()
        subprocess.run([str(cli), "reproduce", "--out", str(tmp / "cli")], check=True,
                       capture_output=True)
        print(f"console script `heli-experiments reproduce` (with interpreter start and"
              f" imports): {time.perf_counter() - start:.2f} s")


def _best_of_3(run: str) -> tuple[float, float, float]:
    """Best-of-3 stepping and diagnostics time of one run through the runner, and of the
    bare loop (``plant.step`` and ``controller.step`` only), s."""
    from experiments.reproduce import table_i_variant
    from experiments.runner import build_controller, build_plant, run_controller
    from experiments.scenario import scenario_signals
    from experiments.scenario_file import resolve_scenario

    scen_name, ctrl_name = run.split("__")
    base = scen_name.removesuffix("_table_i")
    sc = resolve_scenario(base)
    if scen_name != base:
        sc = table_i_variant(sc)
    spec = sc.controller(ctrl_name)
    _, r, tau = scenario_signals(sc)
    r_rows, tau_rows = [tuple(x) for x in r.tolist()], [tuple(x) for x in tau.tolist()]
    best = diag = bare = np.inf
    for _ in range(3):
        result = run_controller(sc, spec)
        if result.wall_s < best:
            best, diag = result.wall_s, result.diagnostics_s
        plant, _ = build_plant(sc)
        ctrl, _ = build_controller(spec, sc)
        start = time.perf_counter()
        if spec.type == "lqr":
            for k in range(sc.n_steps):
                x = plant.state
                plant.step(ctrl.step(x, r_rows[k]), tau_rows[k])
        else:
            for k in range(sc.n_steps):
                plant.step(ctrl.step(plant.measure(), r_rows[k]), tau_rows[k])
        bare = min(bare, time.perf_counter() - start)
    return best, diag, bare


def _tiled_run(copies: int):
    """exp2's selfish-constrained run repeated ``copies`` times end to end (15 s each)."""
    from experiments.rundata import RunData
    from experiments.runner import run_controller
    from experiments.scenario_file import resolve_scenario

    sc = resolve_scenario("exp2_constrained")
    res = run_controller(sc, sc.controller("selfish-constrained"))
    d = res.data
    n = d.command.shape[0]
    step = int(d.stamps_ns[1] - d.stamps_ns[0])
    total = n * copies
    stamps = np.arange(total + 1, dtype=np.int64) * step

    def tile(a: np.ndarray, rows: int) -> np.ndarray:
        return np.concatenate([np.tile(a[:n], (copies, 1)), a[n:n + 1]])[:rows]

    data = RunData(stamps_ns=stamps, position=tile(d.position, total + 1),
                   velocity=tile(d.velocity, total + 1), setpoint=tile(d.setpoint, total + 1),
                   disturbance=tile(d.disturbance, total + 1), command_stamps_ns=stamps[:-1],
                   command=np.tile(d.command, (copies, 1)),
                   requested=np.tile(d.requested, (copies, 1)),
                   solve_time_s=np.tile(d.solve_time_s, copies), name="tiled")
    return data, res.diagnostics * copies


def bench_bag_writing(tmp: Path) -> None:
    from experiments.bag import write_run_bag

    print("== 3. bag writing (exp2 selfish-constrained, 1500 steps, 6 topics)")
    data, diags = _tiled_run(1)
    times = {}
    for serializer in ("fast", "rosbags"):
        best = np.inf
        for i in range(3):
            path = tmp / f"w_{serializer}_{i}"
            start = time.perf_counter()
            write_run_bag(path, data, diags, serializer=serializer)
            best = min(best, time.perf_counter() - start)
            shutil.rmtree(path)
        times[serializer] = best
        print(f"  {serializer:<8} {best:.3f} s = {best / data.command.shape[0] * 1e6:.0f} us/step")
    print(f"  rosbags / fast: {times['rosbags'] / times['fast']:.1f}x")


def bench_hour(tmp: Path, hour_bag: Path | None) -> None:
    from experiments.analysis import analyse_bag
    from experiments.bag import read_run_bag, write_run_bag

    print("== 4. metrics over a 1-hour 100 Hz bag")
    windows = {"full": (0.0, 3600.0), "minute": (600.0, 660.0), "yaw_step": (10.5, 12.5)}
    if hour_bag is not None and (hour_bag / "metadata.yaml").exists():
        bag = hour_bag
        print(f"  reusing {bag}")
    else:
        bag = hour_bag if hour_bag is not None else tmp / "hour"
        data, diags = _tiled_run(240)
        start = time.perf_counter()
        write_run_bag(bag, data, diags)
        print(f"  wrote {data.stamps_ns.size - 1} steps in {time.perf_counter() - start:.1f} s")
    size = sum(p.stat().st_size for p in bag.iterdir())
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        count = reader.message_count
    print(f"  bag: {count} messages, {size / 1e6:.0f} MB")
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        _, entry = analyse_bag(bag, windows=windows)
        best = min(best, time.perf_counter() - start)
    start = time.perf_counter()
    read_run_bag(bag)
    read_s = time.perf_counter() - start
    print(f"  read + metrics (3 windows, both conventions): {best:.2f} s (best of 3; reading"
          f" alone {read_s:.2f} s)  [target <= 5 s]")
    assert entry["windows"]["full"]["samples"] == 360_000
    # Fast vs exact reader on one minute of it.
    minute = tmp / "minute"
    data, diags = _tiled_run(4)
    write_run_bag(minute, data, diags)
    t = {}
    for exact in (False, True):
        start = time.perf_counter()
        read_run_bag(minute, exact=exact)
        t[exact] = time.perf_counter() - start
    print(f"  1-minute bag: bulk reader {t[False]:.3f} s, rosbags reader + deserialiser"
          f" {t[True]:.3f} s: {t[True] / t[False]:.0f}x")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-hour", action="store_true", help="skip the 1-hour bag")
    parser.add_argument("--hour-bag", type=Path, help="keep (or reuse) the 1-hour bag here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        bench_reproduction(tmp)
        bench_bag_writing(tmp)
        if not args.skip_hour:
            bench_hour(tmp, args.hour_bag)
    return 0


if __name__ == "__main__":
    sys.exit(main())
