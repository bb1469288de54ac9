"""``heli-experiments``: the paper reproduction, single scenarios, metrics and reports.

    heli-experiments reproduce [--out DIR]         both experiments, all controllers
    heli-experiments run SCENARIO [--out DIR]      one scenario (file, shipped name, bag dir)
    heli-experiments metrics BAG... [--window T0:T1] [--json FILE]
    heli-experiments report DIR                    figures and report.md from DIR/metrics.json
    heli-experiments counterfactual BAG --controller SPEC   another controller, open loop
    heli-experiments rerun BAG --controller SPEC   the bag's scenario again, closed loop
    heli-experiments bag reindex BAG               make a bag whose writer died whole again

Errors print one line ``heli-experiments: error: ...`` on stderr, naming the argument
at fault, what was expected and, where there is one, the fix, and exit non-zero
(``--debug`` shows the traceback instead). Ctrl-C, SIGTERM and SIGHUP end a command the
same way: its partial output is removed and one line says so (exit code 128 + signal).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from experiments.paths import ArgumentError, check_bag, check_results

PROG = "heli-experiments"
METRICS_FORMAT_PREFIX = "heli-experiments/metrics/"


class CliError(Exception):
    """A refused command line or input (the message is the one-line reason)."""


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where the command is, so that it cleans up as on Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _raise_interrupted(signum: int, frame: Any) -> None:
    raise Interrupted(signum)


@contextmanager
def _signals_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Interrupted` while the command runs (the previous
    handlers come back afterwards); only in the main thread, where Python runs handlers."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _raise_interrupted)
                for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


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


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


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
                       " DIR/figures/ (PNG and PDF). Progress on stderr: an updating line"
                       " on a terminal, a line per run otherwise.")
    p.add_argument("--out", type=Path, default=Path("out/reproduction"), metavar="DIR",
                   help="output directory (default: out/reproduction); its bags/, figures/,"
                        " metrics.json and report.md are replaced")
    p.add_argument("--no-extra", action="store_true",
                   help="skip the extra run of experiment 2 on the Table I plant")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--jobs", type=_jobs, default=None, metavar="N",
                   help="runs in parallel (default: the cores, at most 2)")
    p.add_argument("-q", "--quiet", action="store_true", help="print no progress")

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
    p.add_argument("--jobs", type=_jobs, default=None, metavar="N",
                   help="runs in parallel (default: the cores, at most 2)")
    p.add_argument("-q", "--quiet", action="store_true", help="print no progress")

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
    _what_if_parsers(sub)
    _add_bag_parser(sub)
    return parser


_SPEC_HELP = ("the controller: the recorded one's name, a type (epsac, lqr), SCENARIO/CONTROLLER"
              " (e.g. exp2_constrained/selfish-constrained) or a controller FILE.yaml, then"
              " optionally :NAME=VALUE,... setting its ROS 2 parameters (e.g."
              " epsac:strategy=selfish,constraints=constrained, lqr:anti_windup=true)")


def _what_if_parsers(sub: Any) -> None:
    """The ``counterfactual`` and ``rerun`` subcommands."""
    counterfactual = sub.add_parser(
        "counterfactual", help="another controller fed a bag's measurements, open loop",
        description="What CONTROLLER would have commanded, fed BAG's recorded measurements"
        " and setpoints open loop (the plant never sees these commands: not how it would"
        " have performed; see `rerun`). Writes DIR/<bag>__counterfactual__<controller>/: the"
        " recorded joint_states, setpoint, disturbance and clock, the counterfactual"
        " motor_voltages and diagnostics, run.yaml and the figure of recorded against"
        " counterfactual voltages.")
    rerun = sub.add_parser(
        "rerun", help="a bag's scenario and plant again, with another controller, closed loop",
        description="Run the scenario and plant of BAG's run.yaml again in closed loop with"
        " CONTROLLER in place of the recorded controller (how it would have performed);"
        " writes DIR/bags/<run>/, DIR/metrics.json, DIR/report.md and DIR/figures/.")
    for p, out_help in ((counterfactual, "where to write it (default: the directory holding"
                                         " BAG)"),
                        (rerun, "output directory (default: out/<bag>__rerun__<controller>)")):
        p.add_argument("bag", type=Path, metavar="BAG")
        p.add_argument("--controller", required=True, metavar="SPEC", help=_SPEC_HELP)
        p.add_argument("--out", type=Path, default=None, metavar="DIR", help=out_help)
        p.add_argument("--name", default=None, metavar="NAME",
                       help="the controller's name (default: from SPEC)")
        p.add_argument("--no-parameter-changes", action="store_true",
                       help="leave out the recorded run's scheduled parameter changes")
        p.add_argument("--no-figures", action="store_true", help="skip the figures")
    rerun.add_argument("-q", "--quiet", action="store_true", help="print no progress")


_REINDEX = ("Rebuild metadata.yaml and the MCAP summary of a bag whose writer died (a killed"
            " recorder_node): its MCAP file is read up to the last complete record, rewritten"
            " with a summary and moved into place, with a new metadata.yaml; run.yaml is left"
            " as it is. A whole bag is rebuilt the same.")


def _add_bag_parser(sub: Any) -> None:
    """``bag COMMAND``: tools for bag directories (``reindex``, as ``ros2 bag reindex``)."""
    group = sub.add_parser("bag", help="tools for bag directories (reindex)",
                           description="Tools for rosbag2/MCAP bag directories.")
    commands = group.add_subparsers(dest="bag_command", required=True, metavar="COMMAND")
    reindex = commands.add_parser("reindex", description=_REINDEX,
                                  help="rebuild metadata.yaml and the MCAP summary")
    reindex.add_argument("bag", type=Path, metavar="BAG")


def _cmd_bag(args: argparse.Namespace) -> int:
    from experiments.bag_reindex import reindex_bag

    if not args.bag.is_dir():
        raise CliError(f"{args.bag}: not a bag directory (no such directory)")
    report = reindex_bag(args.bag)
    print(f"reindexed {args.bag}: {report.summary()}")
    return 0


def _reporter(args: argparse.Namespace) -> Any:
    from experiments.progress import reporter_for

    return reporter_for(sys.stderr, quiet=args.quiet)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from experiments.reproduce import reproduce

    reproduce(args.out, extra_table_i=not args.no_extra, figures=not args.no_figures,
              jobs=args.jobs, progress=_reporter(args))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from experiments.reproduce import run_pipeline
    from experiments.scenario_file import resolve_scenario

    scenario = resolve_scenario(args.scenario)
    out = args.out if args.out is not None else Path("out") / scenario.name
    command = shlex.join([PROG, "run", str(args.scenario), "--out", str(out)])
    run_pipeline([scenario], out, command=command, controllers=args.controller,
                 figures=not args.no_figures, jobs=args.jobs, progress=_reporter(args))
    return 0


def _check_json_target(path: Path) -> None:
    """Refuse a ``--json FILE`` that cannot be written, before any bag is read."""
    if path.is_dir():
        raise CliError(f"--json {path}: a directory; expected a file name, e.g."
                       f" {path / 'metrics.json'}")
    if not path.parent.is_dir():
        raise CliError(f"--json {path}: its directory {path.parent} does not exist")


def _cmd_metrics(args: argparse.Namespace) -> int:
    from experiments.metrics import EmptyWindowError
    from experiments.report import markdown_tables, portable_command
    from experiments.reproduce import analyse_bags

    for bag in args.bags:
        check_bag(bag)
    if args.json is not None:
        _check_json_target(args.json)
    windows = {"window": args.window} if args.window else None
    # Bag paths in the document are relative to where it is written (so that
    # `report DIR` finds them from DIR/metrics.json), absolute when outside it.
    base = (args.json.parent if args.json is not None else Path.cwd()).resolve()
    command = portable_command(shlex.join([PROG, "metrics", *(str(b) for b in args.bags)]),
                               base)
    bags = [bag.resolve() for bag in args.bags]
    try:
        doc, _ = analyse_bags(bags, base, windows=windows, command=command)
    except EmptyWindowError as err:
        if args.window is None:
            raise
        given = args.bags[bags.index(Path(err.source))] if Path(err.source) in bags else \
            err.source
        raise CliError(f"--window {err.t0:g}:{err.t1:g}: no sample of {given} in it (the bag"
                       f" covers [{err.covered[0]:g}, {err.covered[1]:g}] s)") from None
    if args.json is not None:
        try:
            from heli_contract.atomic_files import write_text_atomically

            write_text_atomically(args.json, json.dumps(doc, indent=1, allow_nan=False) + "\n")
        except OSError as err:
            raise CliError(f"--json {args.json}: cannot write: {err.strerror or err}") from None
    print(markdown_tables(doc))
    return 0


#: The longest metrics.json read, bytes (a reproduction's is about 100 kB).
MAX_METRICS_BYTES = 64 * 1024 * 1024


def _load_metrics(path: Path) -> dict[str, Any]:
    """The metrics document at ``path``, refused (naming the file) if it is not one (or is
    longer than :data:`MAX_METRICS_BYTES`, or nested too deeply to parse)."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_METRICS_BYTES + 1)
    except OSError as err:
        raise CliError(f"{path}: cannot read: {err.strerror or err}") from None
    if len(raw) > MAX_METRICS_BYTES:
        raise CliError(f"{path}: longer than {MAX_METRICS_BYTES} bytes; not a metrics document")
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CliError(f"{path}: not valid JSON: {err}") from None
    except RecursionError:
        raise CliError(f"{path}: not valid JSON: nested too deeply") from None
    if not isinstance(doc, dict) or "runs" not in doc:
        raise CliError(f"{path}: not a heli-experiments metrics document (no 'runs')")
    fmt = doc.get("format")
    if not isinstance(fmt, str) or not fmt.startswith(METRICS_FORMAT_PREFIX):
        raise CliError(f"{path}: format {fmt!r} is not a heli-experiments metrics document's"
                       f" ({METRICS_FORMAT_PREFIX}N)")
    if not isinstance(doc["runs"], dict) or not all(
            isinstance(r, dict) and isinstance(r.get("bag"), str) and "windows" in r
            for r in doc["runs"].values()):
        raise CliError(f"{path}: 'runs' must map run names to entries with 'bag' and"
                       " 'windows' (as `heli-experiments metrics --json` writes them)")
    return doc


def _cmd_report(args: argparse.Namespace) -> int:
    from experiments.bag import read_run_bag
    from experiments.report import portable_command
    from experiments.reproduce import write_outputs

    path = check_results(args.dir)
    doc = _load_metrics(path)
    data = {}
    if not args.no_figures:
        for name, run in doc["runs"].items():
            bag = Path(run["bag"])
            bag = bag if bag.is_absolute() else args.dir / bag
            if not (bag / "metadata.yaml").is_file():
                raise CliError(f"{path}: run {name!r} names the bag {run['bag']!r}, which is"
                               f" not there ({bag}): were the bags moved or deleted? "
                               "(--no-figures writes report.md without them)")
            data[name] = read_run_bag(bag)
    command = portable_command(doc.get("command") or shlex.join([PROG, "report", str(args.dir)]),
                               args.dir)
    write_outputs(args.dir, doc, data, command=command, figures=not args.no_figures)
    print(f"wrote {args.dir / 'report.md'}", file=sys.stderr)
    return 0


def _cmd_counterfactual(args: argparse.Namespace) -> int:
    from experiments.counterfactual import FIGURE, counterfactual, write_counterfactual

    check_bag(args.bag)
    out = args.out if args.out is not None else args.bag.parent
    cf = counterfactual(args.bag, args.controller, name=args.name,
                        parameter_changes=not args.no_parameter_changes, out=out)
    path = write_counterfactual(cf, out, figure=not args.no_figures)
    d_mp, d_my = cf.largest_difference()
    figure = f" and its figure {FIGURE}" if not args.no_figures else ""
    print(f"wrote {path}/{figure}: {len(cf.diagnostics)} commands of {cf.controller.name},"
          f" at most {d_mp:.4g} V (V_mp) and {d_my:.4g} V (V_my) from the recorded ones",
          file=sys.stderr)
    return 0


def _cmd_rerun(args: argparse.Namespace) -> int:
    from experiments.controller_spec import choose_controller, with_controller
    from experiments.reproduce import run_pipeline
    from experiments.scenario_file import resolve_scenario

    check_bag(args.bag)
    recorded = resolve_scenario(args.bag)
    spec = choose_controller(args.controller, Ts=recorded.Ts, recorded=recorded.controllers[0],
                             name=args.name)
    scenario = with_controller(
        recorded, spec, args.controller, parameter_changes=not args.no_parameter_changes,
        description=f"{recorded.description} (rerun of {args.bag.name} with --controller"
                    f" {args.controller})".lstrip())
    out = args.out if args.out is not None else Path("out") / f"{args.bag.name}__rerun__{spec.name}"
    argv = [PROG, "rerun", str(args.bag), "--controller", args.controller, "--out", str(out)]
    run_pipeline([scenario], out, command=shlex.join(argv), figures=not args.no_figures,
                 jobs=1, progress=_reporter(args))
    return 0


_COMMANDS = {"reproduce": _cmd_reproduce, "run": _cmd_run, "metrics": _cmd_metrics,
             "report": _cmd_report, "counterfactual": _cmd_counterfactual, "rerun": _cmd_rerun,
             "bag": _cmd_bag}


def _reason(err: BaseException) -> str:
    """The one-line reason of an error (an OSError names its file)."""
    from experiments.bag_common import BagError
    from experiments.reproduce import PipelineError
    from experiments.scenario import ScenarioError

    if isinstance(err, OSError) and err.strerror and err.filename:
        reason = f"{err.filename}: {err.strerror}"
    elif isinstance(err, CliError | ArgumentError | ScenarioError | BagError | PipelineError
                    | OSError | ValueError):
        reason = str(err)
    else:
        reason = f"{type(err).__name__}: {err}"
    return reason.splitlines()[0] if reason.strip() else type(err).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``heli-experiments``; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        with _signals_interrupt():
            return _COMMANDS[args.command](args)
    except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM / SIGHUP (Interrupted)
        signum = err.signum if isinstance(err, Interrupted) else signal.SIGINT
        print(f"{PROG}: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum
    except BrokenPipeError:  # the reader of stdout went away (`| head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except Exception as err:  # every error becomes one line, unless --debug
        if args.debug:
            raise
        print(f"{PROG}: error: {_reason(err)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
