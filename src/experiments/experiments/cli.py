"""``heli-experiments``: the paper reproduction, single scenarios, metrics and reports.

    heli-experiments reproduce [--out DIR]         both experiments, all controllers
    heli-experiments run SCENARIO [--out DIR]      one scenario (file, shipped name, bag dir)
    heli-experiments metrics BAG... [--window T0:T1] [--json FILE]
    heli-experiments report DIR                    figures and report.md from DIR/metrics.json

Errors print one line ``heli-experiments: error: ...`` on stderr and exit non-zero
(``--debug`` shows the traceback instead).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

PROG = "heli-experiments"


class CliError(Exception):
    """A refused command line or input (the message is the one-line reason)."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``heli-experiments: error: ...``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{PROG}: error: {message}" + (f" (in '{self.prog}'; see --help)"
                                              if self.prog != PROG else " (see --help)"),
              file=sys.stderr)
        raise SystemExit(2)


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = text.split(":")
        t0, t1 = float(a), float(b)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected T0:T1 in seconds (e.g. 10.5:12.5), got {text!r}") from None
    if not t1 > t0 or t0 < 0:
        raise argparse.ArgumentTypeError(f"expected 0 <= T0 < T1, got {text!r}")
    if not t1 * 1e9 < 2.0**63:  # inf, or past what a bag's int64 ns stamps can hold
        raise argparse.ArgumentTypeError(
            f"expected finite times below 9.2e9 s (bag stamps are int64 ns), got {text!r}")
    return t0, t1


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG, description="Scenarios, deterministic closed-loop runs recorded as"
        " rosbag2/MCAP bags, metrics, figures and the paper reproduction.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("reproduce", help="run both experiments of the paper, all controllers",
                       description="Run both experiments of the paper with all their"
                       " controllers (and experiment 2 on the Table I plant as an extra);"
                       " write DIR/bags/<run>/, DIR/metrics.json, DIR/report.md and"
                       " DIR/figures/*.png. Progress per run on stderr.")
    p.add_argument("--out", type=Path, default=Path("out/reproduction"), metavar="DIR",
                   help="output directory (default: out/reproduction); its bags/, figures/,"
                        " metrics.json and report.md are replaced")
    p.add_argument("--no-extra", action="store_true",
                   help="skip the extra run of experiment 2 on the Table I plant")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="runs in parallel (default: the cores, at most 2)")

    p = sub.add_parser("run", help="run one scenario", description="Run one scenario (a"
                       " YAML file, a shipped scenario's name, or a bag directory whose"
                       " run.yaml repeats that run); write DIR/bags/<run>/, DIR/metrics.json,"
                       " DIR/report.md and DIR/figures/.")
    p.add_argument("scenario", metavar="SCENARIO")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output directory (default: out/<scenario>)")
    p.add_argument("--controller", action="append", metavar="NAME",
                   help="run only this controller (repeatable)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="runs in parallel (default: the cores, at most 2)")

    p = sub.add_parser("metrics", help="metrics of recorded bags",
                       description="Compute the metrics of one or more bag directories from"
                       " the bags alone; print markdown tables (and write JSON with --json).")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG")
    p.add_argument("--window", type=_window, metavar="T0:T1",
                   help="one window [T0, T1) in s instead of the scenario's windows")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the metrics document here")

    p = sub.add_parser("report", help="figures and report.md of a results directory",
                       description="Regenerate DIR/figures/ and DIR/report.md from"
                       " DIR/metrics.json and the bags it names.")
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    return parser


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from experiments.reproduce import reproduce

    reproduce(args.out, extra_table_i=not args.no_extra, figures=not args.no_figures,
              jobs=args.jobs)
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from experiments.reproduce import run_pipeline
    from experiments.scenario_file import resolve_scenario

    scenario = resolve_scenario(args.scenario)
    out = args.out if args.out is not None else Path("out") / scenario.name
    command = f"{PROG} run {args.scenario} --out {out}"
    run_pipeline([scenario], out, command=command, controllers=args.controller,
                 figures=not args.no_figures, jobs=args.jobs)
    return 0


def _cmd_metrics(args: argparse.Namespace) -> int:
    from experiments.report import markdown_tables
    from experiments.reproduce import analyse_bags

    for bag in args.bags:
        if not bag.is_dir():
            raise CliError(f"{bag}: not a bag directory")
    windows = {"window": args.window} if args.window else None
    command = f"{PROG} metrics " + " ".join(str(b) for b in args.bags)
    # Bag paths in the document are relative to where it is written (so that
    # `report DIR` finds them from DIR/metrics.json), absolute when outside it.
    base = (args.json.parent if args.json is not None else Path.cwd()).resolve()
    bags = [bag.resolve() for bag in args.bags]
    doc, _ = analyse_bags(bags, base, windows=windows, command=command)
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    print(markdown_tables(doc))
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from experiments.bag import read_run_bag
    from experiments.reproduce import write_outputs

    path = args.dir / "metrics.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise CliError(f"{path}: cannot read: {err.strerror or err}") from None
    except json.JSONDecodeError as err:
        raise CliError(f"{path}: not valid JSON: {err}") from None
    if not isinstance(doc, dict) or "runs" not in doc:
        raise CliError(f"{path}: not a heli-experiments metrics document (no 'runs')")
    data = {}
    if not args.no_figures:
        for name, run in doc["runs"].items():
            bag = Path(run["bag"])
            data[name] = read_run_bag(bag if bag.is_absolute() else args.dir / bag)
    command = doc.get("command") or f"{PROG} report {args.dir}"
    write_outputs(args.dir, doc, data, command=command, figures=not args.no_figures)
    print(f"wrote {args.dir / 'report.md'}", file=sys.stderr)
    return 0


_COMMANDS = {"reproduce": _cmd_reproduce, "run": _cmd_run, "metrics": _cmd_metrics,
             "report": _cmd_report}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``heli-experiments``; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # every error becomes one line, unless --debug
        if args.debug:
            raise
        from experiments.bag_common import BagError
        from experiments.reproduce import PipelineError
        from experiments.scenario import ScenarioError

        known = (CliError, ScenarioError, BagError, PipelineError, OSError, ValueError)
        reason = str(err) if isinstance(err, known) else f"{type(err).__name__}: {err}"
        print(f"{PROG}: error: {reason.splitlines()[0] if reason else type(err).__name__}",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
