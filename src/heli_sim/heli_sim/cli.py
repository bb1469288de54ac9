"""``heli_model``: print a parameter set, its trim and its linearisation against eq (15).

Examples::

    heli_model --set identified
    heli_model --set table_i --theta 0.3 --json

Every number in ``docs/model.md`` comes from this command. A refused argument prints one
line ``heli_model: error: ...`` naming it (exit code 2); an output pipe closed early (``|
head``) ends the command quietly.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from heli_contract import paper
from heli_sim.model import dynamics, linearize, trim
from heli_sim.params import PARAMETER_SETS, HeliParams, parameter_set

__all__ = ["main", "report"]


def report(
    params: HeliParams,
    theta: float = 0.0,
    psi: float = 0.0,
    v_op: Sequence[float] | None = None,
    name: str = "",
) -> dict[str, Any]:
    """The facts ``heli_model`` prints, as plain JSON-ready data.

    Includes the parameters, the trim at ``(θ, ψ)``, the linearisation there (about
    ``v_op``, default the trim), its transfer coefficients and, per entry, their ratio
    to eq (15).
    """
    v_trim = trim(params, theta, psi)
    lin = linearize(params, theta, psi, v_op)
    tf = lin.transfer()
    num15 = np.array(paper.EQ15_NUM)
    pole15 = np.array(paper.EQ15_POLE)
    out: dict[str, Any] = {
        "parameter_set": name,
        "params": params.as_dict(),
        "units": dict(HeliParams.UNITS),
        "J_pitch": params.J_pitch,
        "J_yaw": params.J_yaw(theta),
        "operating_point": {"theta": theta, "psi": psi, "v_op": lin.v_op.tolist()},
        "trim": v_trim.tolist(),
        "trim_within_limits": bool(
            all(lo <= v <= hi for v, lo, hi in zip(v_trim, paper.V_MIN, paper.V_MAX, strict=True))
        ),
        "A": lin.A.tolist(),
        "B": lin.B.tolist(),
        "transfer": {
            "decoupled": tf.decoupled,
            "num": [[n.tolist() for n in row] for row in tf.num],
            "den": [[d.tolist() for d in row] for row in tf.den],
        },
    }
    # The paper's operating point: residual accelerations at rest at θ = 0
    # (docs/paper-errata.md §3).
    xdot = dynamics([0.0, 0.0, 0.0, 0.0], paper.OPERATING_POINT_U, [0.0, 0.0], params)
    out["eq15_operating_point_residual"] = {
        "v": list(paper.OPERATING_POINT_U),
        "theta_ddot": float(xdot[2]),
        "psi_ddot": float(xdot[3]),
    }
    if tf.decoupled:
        b = np.array([[tf.num[i][j][-1] for j in range(2)] for i in range(2)])
        a = np.array([tf.den[i][0][1] for i in range(2)])
        c = np.array([tf.den[i][0][2] for i in range(2)])
        out["eq15_comparison"] = {
            "form": "b_ij / (s^2 + a_i s + c_i); eq (15) has c_i = 0",
            "b": b.tolist(),
            "b_eq15": num15.tolist(),
            "b_ratio": (b / num15).tolist(),
            "a": a.tolist(),
            "a_eq15": pole15.tolist(),
            "a_ratio": (a / pole15).tolist(),
            "c": c.tolist(),
        }
    else:
        out["eq15_comparison"] = None
    return out


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _text(rep: dict[str, Any]) -> str:
    lines = [f"parameter set: {rep['parameter_set']}", "parameters (SI):"]
    for key, value in rep["params"].items():
        lines.append(f"  {key:7s} = {value:.6g} {rep['units'][key]}")
    op = rep["operating_point"]
    lines.append(f"  J_pitch = J_eqp + m l^2 = {_fmt(rep['J_pitch'])} kg·m²")
    lines.append(
        f"  J_yaw   = J_eqy + m l^2 cos^2(theta) = {_fmt(rep['J_yaw'])} kg·m² at theta = "
        f"{_fmt(op['theta'])} rad"
    )
    vt = rep["trim"]
    lines.append(
        f"trim at theta = {_fmt(op['theta'])} rad, psi = {_fmt(op['psi'])} rad: "
        f"V_mp = {vt[0]:.4f} V, V_my = {vt[1]:.4f} V "
        f"({'within' if rep['trim_within_limits'] else 'OUTSIDE'} the actuator range)"
    )
    res = rep["eq15_operating_point_residual"]
    lines.append(
        f"at eq (15)'s operating point V = ({res['v'][0]}, {res['v'][1]}) V, rest at theta = 0: "
        f"theta_ddot = {res['theta_ddot']:.4f} rad/s², psi_ddot = {res['psi_ddot']:.4f} rad/s²"
    )
    vop = op["v_op"]
    lines.append(f"linearisation about rest, v_op = ({vop[0]:.4f}, {vop[1]:.4f}) V:")
    lines.append("  A =")
    lines += ["    [" + ", ".join(f"{x:11.6g}" for x in row) + "]" for row in rep["A"]]
    lines.append("  B =")
    lines += ["    [" + ", ".join(f"{x:11.6g}" for x in row) + "]" for row in rep["B"]]
    cmp_ = rep["eq15_comparison"]
    if cmp_ is None:
        lines.append("  rows are coupled: no eq (15) comparison; transfer entries (num / den):")
        for i, out_name in enumerate(("theta", "psi")):
            for j, in_name in enumerate(("V_mp", "V_my")):
                lines.append(
                    f"    {out_name}/{in_name}: {rep['transfer']['num'][i][j]} / "
                    f"{rep['transfer']['den'][i][j]}"
                )
        return "\n".join(lines)
    lines.append(f"  transfer entries: {cmp_['form']}")
    lines.append("  entry          this model    eq (15)      ratio")
    for i, out_name in enumerate(("theta", "psi")):
        for j, in_name in enumerate(("V_mp", "V_my")):
            b, b15, ratio = (cmp_[k][i][j] for k in ("b", "b_eq15", "b_ratio"))
            lines.append(f"  b {out_name:5s}/{in_name}  {b:11.6g}  {b15:11.6g}  {ratio:9.4f}")
    for i, out_name in enumerate(("theta", "psi")):
        lines.append(
            f"  a {out_name:10s}  {cmp_['a'][i]:11.6g}  {cmp_['a_eq15'][i]:11.6g}"
            f"  {cmp_['a_ratio'][i]:9.4f}"
        )
    for i, out_name in enumerate(("theta", "psi")):
        lines.append(f"  c {out_name:10s}  {cmp_['c'][i]:11.6g}  {0.0:11.6g}")
    return "\n".join(lines)


def _finite(unit: str) -> Any:
    """An argument type: a finite number in ``unit``, refused naming what was expected."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number in {unit},"
                                             f" got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite (a number in {unit}),"
                                             f" got {text!r}")
        return value

    return parse


class _Parser(argparse.ArgumentParser):
    """Refusals in one line, ``heli_model: error: ... (see --help)``, exit code 2."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``heli_model``."""
    parser = _Parser(
        prog="heli_model",
        description=(
            "Print a parameter set of the 2-DOF helicopter (eqs 13-14), its trim and its "
            "linearisation compared with eq (15)."
        ),
    )
    parser.add_argument("--set", choices=PARAMETER_SETS, default="identified", dest="name",
                        help="parameter set (default: identified)")
    parser.add_argument("--theta", type=_finite("rad"), default=0.0,
                        help="pitch, rad (default 0)")
    parser.add_argument("--psi", type=_finite("rad"), default=0.0, help="yaw, rad (default 0)")
    parser.add_argument("--v-op", type=_finite("V"), nargs=2, metavar=("V_MP", "V_MY"),
                        default=None, help="linearise about these volts instead of the trim")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``heli_model``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        rep = report(parameter_set(args.name), args.theta, args.psi, args.v_op, name=args.name)
    except ValueError as exc:
        print(f"heli_model: error: --set {args.name} at --theta {args.theta:g}, --psi"
              f" {args.psi:g}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    try:
        print(json.dumps(rep, indent=2) if args.json else _text(rep), flush=True)
    except BrokenPipeError:  # the reader went away (`| head`): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    return 0


if __name__ == "__main__":
    sys.exit(main())
