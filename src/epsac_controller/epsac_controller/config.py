"""Configuration of the MIMO EPSAC controller: :class:`EpsacConfig`.

Defaults are the paper's tuning (Section III), read from :mod:`heli_contract.paper`: the
internal model is the transfer matrix (15) around the operating point
``(θ, ψ) = (0, 0)``, ``(V_mp, V_my) = (18.05, −7.5) V``; ``N1 = 1``, ``N2 = 10``,
``Nu = 1``; noise filters ``1/(1−q⁻¹)²`` for pitch and ``1/(1−q⁻¹)`` for yaw; input
ranges ``[0, 20] V`` and ``[−10, 10] V``; ``Ts = 0.01 s``. Everything is general: any
``n_y × n_u`` transfer matrix of strictly proper continuous entries.

The dataclass is frozen and validated on construction: a refused value (or an unknown
field) raises :class:`~heli_contract.validation.FieldError` whose message starts with
the field's name and whose ``.field`` is that name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from heli_contract import paper
from heli_contract.validation import (
    FieldError,
    as_choice,
    as_float,
    as_float_tuple,
    as_int,
    as_int_tuple,
    as_names,
    as_nested_float,
    broadcast,
    plain,
    refuse_unknown_fields,
)

__all__ = ["CONSTRAINT_MODES", "STRATEGIES", "EpsacConfig"]

#: Ways to combine the outputs' costs (Section II-B).
STRATEGIES: tuple[str, ...] = ("solidary", "selfish")
#: Ways to respect the input limits (Section II-C).
CONSTRAINT_MODES: tuple[str, ...] = ("clipping", "constrained")

#: Fields whose change invalidates the internal model's state (see ``reconfigure``).
MODEL_FIELDS: tuple[str, ...] = ("Ts", "model_num", "model_den", "y_op", "u_op")


def _eq15_num() -> tuple[tuple[tuple[float, ...], ...], ...]:
    return tuple(tuple((float(b),) for b in row) for row in paper.EQ15_NUM)


def _eq15_den() -> tuple[tuple[tuple[float, ...], ...], ...]:
    # b / (s (s + a)) = b / (s² + a s + 0)
    return tuple(
        tuple((1.0, float(a), 0.0) for _ in row)
        for row, a in zip(paper.EQ15_NUM, paper.EQ15_POLE, strict=True)
    )


def _strip_leading_zeros(poly: tuple[float, ...]) -> tuple[float, ...]:
    k = 0
    while k < len(poly) - 1 and poly[k] == 0.0:
        k += 1
    return poly[k:]


@refuse_unknown_fields("EpsacConfig")
@dataclass(frozen=True)
class EpsacConfig:
    """Tuning and model of :class:`~epsac_controller.EpsacController` (paper defaults).

    Per-output fields have ``n_y`` entries (output order ``[θ, ψ]`` for the helicopter),
    per-input fields ``n_u`` entries (input order ``[V_mp, V_my]``). A scalar given for a
    per-output or per-input field applies to every channel (``EpsacConfig(N2=50)``).

    Attributes:
        strategy: ``"solidary"`` (one cost summed over all outputs, eqs 5-7) or
            ``"selfish"`` (a Nash game, output ``i`` served by input ``pairing[i]``,
            eqs 8-10; square models only).
        constraints: ``"clipping"`` (unconstrained optimum (11), then saturate) or
            ``"constrained"`` (QP (12) with OSQP; a Nash equilibrium of constrained QPs
            for the selfish strategy).
        Ts: Sampling time, s.
        model_num: ``model_num[i][j]``: numerator of the continuous transfer function
            from input ``j`` to output ``i``, coefficients of ``s`` highest power first
            (as :mod:`scipy.signal`). Default: eq (15).
        model_den: Denominators, same layout; each entry strictly proper
            (``deg num < deg den``). Default: ``s (s + a_i)`` of eq (15).
        y_op: Output operating point, rad (the model runs in deviation from it).
        u_op: Input operating point, V (default ``(18.05, −7.5)`` of eq 15).
        N1: Minimum prediction horizon per output, samples (``>= 1``).
        N2: Maximum prediction horizon per output, samples (``>= N1``).
        Nu: Control horizon per input, samples (``1 <= Nu <= max(N2)``).
        noise_c: Numerator ``C_i(q⁻¹)`` of the disturbance model ``n_i = C_i/D_i · e_i``,
            coefficients of ``q⁻¹`` ascending (``c0 + c1 q⁻¹ + ...``), roots strictly
            inside the unit circle. Default ``1``.
        noise_d: Denominator ``D_i(q⁻¹)``, same convention. Default ``(1−q⁻¹)²`` for
            pitch and ``(1−q⁻¹)`` for yaw (docs/paper-errata.md §4).
        u_min: Lower input limits, V.
        u_max: Upper input limits, V (each ``> u_min``).
        slew_rate: Input slew limits ``|du/dt| <= slew_rate``, V/s (``inf`` = none).
        y_min: Lower output bounds over the prediction horizon, rad (``-inf`` = none);
            used by ``constraints="constrained"`` only.
        y_max: Upper output bounds, rad (``inf`` = none). Output bounds are soft
            (always feasible): see ``output_bound_weight``.
        output_bound_weight: ``ρ_i > 0`` of the soft output bounds: output ``i``'s cost
            gains ``ρ_i (s_i + s_i²)`` for a violation ``s_i`` (rad) of its bounds over
            the horizon. An exact penalty: when the hard bounds can be met and ``ρ_i``
            exceeds the sum of their multipliers (cost units of eq 5), the bounds hold
            exactly (``docs/controllers.md``).
        move_weight: Move-suppression weights ``λ_j >= 0`` on the increments
            ``Δu_j(t+k)`` over the control horizon (not in the paper; default 0).
        pairing: ``pairing[i]`` is the input that serves output ``i`` in the selfish
            game: a permutation of ``0..n_u-1`` (default identity).
        nash_tol: Convergence tolerance of the constrained-selfish best-response
            iteration: the largest change of any move over one sweep, V.
        nash_max_iter: Best-response sweeps before the documented fallback applies.
        qp_eps: OSQP absolute and relative tolerance.
        qp_max_iter: OSQP iteration limit per solve.
        output_names: Names of the outputs (diagnostic keys, parameter names).
        input_names: Names of the inputs (diagnostic keys such as ``applied_v_mp``).
    """

    strategy: str = "solidary"
    constraints: str = "clipping"
    Ts: float = paper.TS
    model_num: tuple[tuple[tuple[float, ...], ...], ...] = _eq15_num()
    model_den: tuple[tuple[tuple[float, ...], ...], ...] = _eq15_den()
    y_op: tuple[float, ...] = paper.OPERATING_POINT_Y
    u_op: tuple[float, ...] = paper.OPERATING_POINT_U
    N1: tuple[int, ...] = paper.EPSAC_N1
    N2: tuple[int, ...] = paper.EPSAC_N2
    Nu: tuple[int, ...] = paper.EPSAC_NU
    noise_c: tuple[tuple[float, ...], ...] = ((1.0,), (1.0,))
    noise_d: tuple[tuple[float, ...], ...] = ((1.0, -2.0, 1.0), (1.0, -1.0))
    u_min: tuple[float, ...] = paper.V_MIN
    u_max: tuple[float, ...] = paper.V_MAX
    slew_rate: tuple[float, ...] = (math.inf, math.inf)
    y_min: tuple[float, ...] = (-math.inf, -math.inf)
    y_max: tuple[float, ...] = (math.inf, math.inf)
    output_bound_weight: tuple[float, ...] = (1e3, 1e3)
    move_weight: tuple[float, ...] = (0.0, 0.0)
    pairing: tuple[int, ...] = (0, 1)
    nash_tol: float = 1e-7
    nash_max_iter: int = 50
    qp_eps: float = 1e-6
    qp_max_iter: int = 10000
    output_names: tuple[str, ...] = ("theta", "psi")
    input_names: tuple[str, ...] = ("v_mp", "v_my")

    # ------------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        values = self._validated()
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def _validated(self) -> dict[str, Any]:
        v: dict[str, Any] = {}
        v["strategy"] = as_choice("strategy", self.strategy, STRATEGIES)
        v["constraints"] = as_choice("constraints", self.constraints, CONSTRAINT_MODES)
        v["Ts"] = as_float("Ts", self.Ts, positive=True)

        num = as_nested_float("model_num", self.model_num, 3)
        den = as_nested_float("model_den", self.model_den, 3)
        n_y = len(num)
        n_u = len(num[0])
        for i, row in enumerate(num):
            if len(row) != n_u:
                raise FieldError(
                    "model_num",
                    f"model_num[{i}]: expected {n_u} entries (one per input), got {len(row)}",
                    row,
                )
        if len(den) != n_y or any(len(row) != n_u for row in den):
            raise FieldError(
                "model_den", f"model_den: expected the shape of model_num ({n_y} x {n_u})", den
            )
        num = tuple(tuple(_strip_leading_zeros(p) for p in row) for row in num)
        den = tuple(tuple(_strip_leading_zeros(p) for p in row) for row in den)
        for i in range(n_y):
            for j in range(n_u):
                if den[i][j][0] == 0.0:
                    raise FieldError(
                        "model_den", f"model_den[{i}][{j}]: must not be zero", den[i][j]
                    )
                if any(c != 0.0 for c in num[i][j]) and len(num[i][j]) >= len(den[i][j]):
                    raise FieldError(
                        "model_num",
                        f"model_num[{i}][{j}]: the entry must be strictly proper "
                        f"(deg num < deg den), got degrees {len(num[i][j]) - 1} and "
                        f"{len(den[i][j]) - 1}",
                        num[i][j],
                    )
        v["model_num"], v["model_den"] = num, den

        v["y_op"] = as_float_tuple("y_op", broadcast(self.y_op, n_y), n_y)
        v["u_op"] = as_float_tuple("u_op", broadcast(self.u_op, n_u), n_u)
        v["N1"] = as_int_tuple("N1", broadcast(self.N1, n_y), n_y, minimum=1)
        v["N2"] = as_int_tuple("N2", broadcast(self.N2, n_y), n_y, minimum=1)
        for i, (n1, n2) in enumerate(zip(v["N1"], v["N2"], strict=True)):
            if n2 < n1:
                raise FieldError("N2", f"N2[{i}]: must be >= N1[{i}] = {n1}, got {n2}", n2)
        v["Nu"] = as_int_tuple("Nu", broadcast(self.Nu, n_u), n_u, minimum=1)
        longest = max(v["N2"])
        for j, nu in enumerate(v["Nu"]):
            if nu > longest:
                raise FieldError(
                    "Nu",
                    f"Nu[{j}]: must be <= N2 (the longest prediction horizon, {longest}), got {nu}",
                    nu,
                )

        v["noise_c"] = self._polynomials("noise_c", self.noise_c, n_y, stable=True)
        v["noise_d"] = self._polynomials("noise_d", self.noise_d, n_y, stable=False)

        v["u_min"] = as_float_tuple("u_min", broadcast(self.u_min, n_u), n_u)
        v["u_max"] = as_float_tuple("u_max", broadcast(self.u_max, n_u), n_u)
        for j, (lo, hi) in enumerate(zip(v["u_min"], v["u_max"], strict=True)):
            if lo >= hi:
                raise FieldError("u_min", f"u_min[{j}]: must be < u_max[{j}] = {hi}, got {lo}",
                                 lo)
        v["slew_rate"] = as_float_tuple(
            "slew_rate", broadcast(self.slew_rate, n_u), n_u, positive=True, allow_inf=True
        )
        v["y_min"] = as_float_tuple("y_min", broadcast(self.y_min, n_y), n_y, allow_inf=True)
        v["y_max"] = as_float_tuple("y_max", broadcast(self.y_max, n_y), n_y, allow_inf=True)
        for i, (lo, hi) in enumerate(zip(v["y_min"], v["y_max"], strict=True)):
            if lo >= hi or lo == math.inf or hi == -math.inf:
                raise FieldError("y_min", f"y_min[{i}]: must be < y_max[{i}] = {hi}, got {lo}",
                                 lo)
        v["output_bound_weight"] = as_float_tuple(
            "output_bound_weight", broadcast(self.output_bound_weight, n_y), n_y, positive=True
        )
        v["move_weight"] = as_float_tuple(
            "move_weight", broadcast(self.move_weight, n_u), n_u, nonneg=True
        )

        v["pairing"] = as_int_tuple("pairing", self.pairing, minimum=0)
        if v["strategy"] == "selfish":
            if n_y != n_u:
                raise FieldError(
                    "strategy",
                    f"strategy: 'selfish' needs a square model (one input per output), got "
                    f"{n_y} outputs x {n_u} inputs",
                    v["strategy"],
                )
        if n_y == n_u and sorted(v["pairing"]) != list(range(n_u)):
            raise FieldError(
                "pairing",
                f"pairing: must be a permutation of 0..{n_u - 1} (input serving each "
                f"output), got {v['pairing']}",
                v["pairing"],
            )
        if n_y != n_u and v["pairing"] != tuple(range(len(v["pairing"]))):
            raise FieldError(
                "pairing", "pairing: only used by the selfish strategy (square models)",
                v["pairing"],
            )
        if v["strategy"] == "selfish":
            for i, j in enumerate(v["pairing"]):
                if v["Nu"][j] > v["N2"][i]:
                    raise FieldError(
                        "Nu",
                        f"Nu[{j}]: must be <= N2[{i}] = {v['N2'][i]} (the horizon of the "
                        f"output its selfish player serves), got {v['Nu'][j]}",
                        v["Nu"][j],
                    )

        v["nash_tol"] = as_float("nash_tol", self.nash_tol, positive=True)
        v["nash_max_iter"] = as_int("nash_max_iter", self.nash_max_iter, minimum=1)
        v["qp_eps"] = as_float("qp_eps", self.qp_eps, positive=True)
        v["qp_max_iter"] = as_int("qp_max_iter", self.qp_max_iter, minimum=1)
        v["output_names"] = as_names("output_names", self.output_names, n_y)
        v["input_names"] = as_names("input_names", self.input_names, n_u)
        return v

    @staticmethod
    def _polynomials(
        name: str, value: object, n_y: int, *, stable: bool
    ) -> tuple[tuple[float, ...], ...]:
        polys = as_nested_float(name, value, 2)
        if len(polys) != n_y:
            raise FieldError(
                name,
                f"{name}: expected {n_y} polynomials (one per output), got {len(polys)}",
                value,
            )
        out = []
        for i, poly in enumerate(polys):
            if poly[0] == 0.0:
                raise FieldError(
                    name, f"{name}[{i}]: the q^0 coefficient must not be zero, got {poly}", poly
                )
            if stable and len(poly) > 1:
                # roots in z of c0 z^m + c1 z^(m-1) + ... + cm
                radius = float(np.max(np.abs(np.roots(poly))))
                if radius >= 1.0:
                    raise FieldError(
                        name,
                        f"{name}[{i}]: roots must lie strictly inside the unit circle (the "
                        f"noise estimate filters by D/C), got a root of modulus {radius:.6g}",
                        poly,
                    )
            out.append(tuple(poly))
        return tuple(out)

    # ------------------------------------------------------------------ accessors
    @property
    def n_y(self) -> int:
        """Number of outputs."""
        return len(self.model_num)

    @property
    def n_u(self) -> int:
        """Number of inputs."""
        return len(self.model_num[0])

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of every configuration field, in declaration order."""
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes: object) -> EpsacConfig:
        """A validated copy with ``changes`` applied (``FieldError`` naming the field)."""
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise FieldError(unknown[0], f"{unknown[0]}: not an EpsacConfig field",
                             changes[unknown[0]])
        values = {name: getattr(self, name) for name in self.field_names()}
        values.update(changes)
        return EpsacConfig(**values)

    def as_dict(self) -> dict[str, Any]:
        """Every field as plain Python (lists for tuples), for JSON records of a run.

        Unbounded limits are ``inf``/``-inf`` floats (``json.dumps`` writes ``Infinity``).
        """
        return {name: plain(getattr(self, name)) for name in self.field_names()}

    # ------------------------------------------------------------------ ROS parameters
    def as_parameters(self) -> dict[str, Any]:
        """The configuration as flat ROS 2 parameters (scalars and flat lists).

        Nested fields are keyed by channel name: ``model_num.<output>.<input>``,
        ``model_den.<output>.<input>``, ``noise_c.<output>``, ``noise_d.<output>``
        (in a ROS 2 YAML file, nested mappings under the field's name).
        """
        params: dict[str, Any] = {}
        for name in self.field_names():
            value = getattr(self, name)
            if name in ("model_num", "model_den"):
                for i, out in enumerate(self.output_names):
                    for j, inp in enumerate(self.input_names):
                        params[f"{name}.{out}.{inp}"] = list(value[i][j])
            elif name in ("noise_c", "noise_d"):
                for i, out in enumerate(self.output_names):
                    params[f"{name}.{out}"] = list(value[i])
            else:
                params[name] = plain(value)
        return params

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> EpsacConfig:
        """Inverse of :meth:`as_parameters`; absent parameters keep their defaults.

        Raises ``FieldError`` naming an unknown parameter, or an incomplete nested one.
        """
        base = cls()
        flat = {k: v for k, v in params.items() if "." not in k}
        unknown = sorted(set(flat) - set(cls.field_names()))
        if unknown:
            raise FieldError(unknown[0], f"{unknown[0]}: not an EpsacConfig parameter",
                             params[unknown[0]])
        values: dict[str, Any] = dict(flat)
        outs = tuple(values.get("output_names", base.output_names))
        ins = tuple(values.get("input_names", base.input_names))
        nested = {k: v for k, v in params.items() if "." in k}
        for name in ("model_num", "model_den", "noise_c", "noise_d"):
            keys = {k for k in nested if k.split(".", 1)[0] == name}
            if not keys:
                continue
            if name.startswith("model"):
                expected = {f"{name}.{o}.{i}" for o in outs for i in ins}
            else:
                expected = {f"{name}.{o}" for o in outs}
            if keys != expected:
                bad = sorted(keys ^ expected)[0]
                raise FieldError(
                    bad,
                    f"{bad}: {name} needs exactly one parameter per "
                    f"{'output and input' if name.startswith('model') else 'output'}",
                    nested.get(bad),
                )
            if name.startswith("model"):
                values[name] = [[nested[f"{name}.{o}.{i}"] for i in ins] for o in outs]
            else:
                values[name] = [nested[f"{name}.{o}"] for o in outs]
            for k in keys:
                del nested[k]
        if nested:
            bad = sorted(nested)[0]
            raise FieldError(bad, f"{bad}: not an EpsacConfig parameter", nested[bad])
        return cls(**values)

