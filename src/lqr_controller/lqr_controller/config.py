"""Configuration of the LQR with integral action: :class:`LqrConfig`.

Defaults: the paper's weights (17), ``Q = 1000·diag(100, 100, 1, 1, 400, 500)``,
``R = diag(0.05, 0.05)``, on the linear model of eq (15) in state space
(``x = [θ, ψ, θ̇, ψ̇]``, ``θ̈ = −a_p θ̇ + b₁₁ V_mp + b₁₂ V_my``, ``ψ̈ = −a_y ψ̇ + b₂₁ V_mp +
b₂₂ V_my``), around ``u_op = (18.05, −7.5) V``, at ``Ts = 0.01 s``, with the discrete
design (docs/paper-errata.md §11: the continuous gains are unstable at that rate). Everything is
general: any ``(A, B, C)``.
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
    as_names,
    as_nested_float,
    broadcast,
    is_sequence,
    plain,
    refuse_unknown_fields,
)

__all__ = ["DESIGNS", "LqrConfig"]

#: Riccati designs: the sampled-cost discrete one (default) and the paper's continuous.
DESIGNS: tuple[str, ...] = ("discrete", "continuous")

_MATRICES = ("a_matrix", "b_matrix", "c_matrix")


Matrix = tuple[tuple[float, ...], ...]


def _eq15_state_space() -> tuple[Matrix, Matrix, Matrix]:
    (b11, b12), (b21, b22) = paper.EQ15_NUM
    a_p, a_y = paper.EQ15_POLE
    A = ((0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, -a_p, 0.0), (0.0, 0.0, 0.0, -a_y))
    B = ((0.0, 0.0), (0.0, 0.0), (b11, b12), (b21, b22))
    C = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0))
    return A, B, C


_A, _B, _C = _eq15_state_space()


@refuse_unknown_fields("LqrConfig")
@dataclass(frozen=True)
class LqrConfig:
    """Tuning and model of :class:`~lqr_controller.LqrController` (paper defaults).

    Attributes:
        design: ``"discrete"`` (default: discrete Riccati on the sampled model with
            ``Q·Ts``, ``R·Ts``) or ``"continuous"`` (the paper's eq 16 as printed).
        Ts: Sampling time, s.
        a_matrix: ``A`` of the linear model ``ẋ = A x + B (u − u_op)`` (``n_x × n_x``);
            default eq (15) with ``x = [θ, ψ, θ̇, ψ̇]``.
        b_matrix: ``B`` (``n_x × n_u``).
        c_matrix: ``C`` of the tracked outputs ``y = C x`` (``n_y × n_x``), one
            integrator each.
        q_diag: Diagonal of ``Q`` over ``[x, ∫e]`` (``n_x + n_y`` entries, ``>= 0``).
        r_diag: Diagonal of ``R`` (``n_u`` entries, ``> 0``).
        u_op: Input operating point, V.
        u_min, u_max: Input range, V (each ``u_min < u_max``).
        anti_windup: Freeze the integrators during samples in which an input saturates
            (off by default, as in the paper).
        input_names: Input names (diagnostic keys such as ``applied_v_mp``).
        output_names: Names of the tracked outputs (diagnostic keys).
    """

    design: str = "discrete"
    Ts: float = paper.TS
    a_matrix: tuple[tuple[float, ...], ...] = _A
    b_matrix: tuple[tuple[float, ...], ...] = _B
    c_matrix: tuple[tuple[float, ...], ...] = _C
    q_diag: tuple[float, ...] = paper.LQR_Q_DIAG
    r_diag: tuple[float, ...] = paper.LQR_R_DIAG
    u_op: tuple[float, ...] = paper.OPERATING_POINT_U
    u_min: tuple[float, ...] = paper.V_MIN
    u_max: tuple[float, ...] = paper.V_MAX
    anti_windup: bool = False
    input_names: tuple[str, ...] = ("v_mp", "v_my")
    output_names: tuple[str, ...] = ("theta", "psi")

    def __post_init__(self) -> None:
        for name, value in self._validated().items():
            object.__setattr__(self, name, value)

    def _validated(self) -> dict[str, Any]:
        v: dict[str, Any] = {}
        v["design"] = as_choice("design", self.design, DESIGNS)
        v["Ts"] = as_float("Ts", self.Ts, positive=True)
        A = as_nested_float("a_matrix", self.a_matrix, 2)
        n_x = len(A)
        if any(len(row) != n_x for row in A):
            raise FieldError(
                "a_matrix",
                f"a_matrix: must be square, got {n_x} rows of lengths {[len(row) for row in A]}",
                self.a_matrix,
            )
        B = as_nested_float("b_matrix", self.b_matrix, 2)
        if len(B) != n_x:
            raise FieldError("b_matrix",
                             f"b_matrix: expected {n_x} rows (one per state), got {len(B)}",
                             self.b_matrix)
        n_u = len(B[0])
        if any(len(row) != n_u for row in B):
            raise FieldError("b_matrix", "b_matrix: rows must have equal lengths", self.b_matrix)
        C = as_nested_float("c_matrix", self.c_matrix, 2)
        n_y = len(C)
        if any(len(row) != n_x for row in C):
            raise FieldError("c_matrix", f"c_matrix: rows must have {n_x} entries (one per state)",
                             self.c_matrix)
        v["a_matrix"], v["b_matrix"], v["c_matrix"] = A, B, C
        v["q_diag"] = as_float_tuple("q_diag", self.q_diag, n_x + n_y, nonneg=True)
        v["r_diag"] = as_float_tuple("r_diag", broadcast(self.r_diag, n_u), n_u, positive=True)
        v["u_op"] = as_float_tuple("u_op", broadcast(self.u_op, n_u), n_u)
        v["u_min"] = as_float_tuple("u_min", broadcast(self.u_min, n_u), n_u)
        v["u_max"] = as_float_tuple("u_max", broadcast(self.u_max, n_u), n_u)
        for j, (lo, hi) in enumerate(zip(v["u_min"], v["u_max"], strict=True)):
            if lo >= hi:
                raise FieldError("u_min", f"u_min[{j}]: must be < u_max[{j}] = {hi}, got {lo}",
                                 lo)
        if not isinstance(self.anti_windup, bool | np.bool_):
            raise FieldError("anti_windup",
                             f"anti_windup: expected a bool, got {self.anti_windup!r}",
                             self.anti_windup)
        v["anti_windup"] = bool(self.anti_windup)
        v["input_names"] = as_names("input_names", self.input_names, n_u)
        v["output_names"] = as_names("output_names", self.output_names, n_y)
        return v

    @property
    def n_x(self) -> int:
        return len(self.a_matrix)

    @property
    def n_u(self) -> int:
        return len(self.b_matrix[0])

    @property
    def n_y(self) -> int:
        return len(self.c_matrix)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, Q, R)`` as arrays."""
        return (
            np.array(self.a_matrix, dtype=float),
            np.array(self.b_matrix, dtype=float),
            np.array(self.c_matrix, dtype=float),
            np.diag(np.array(self.q_diag, dtype=float)),
            np.diag(np.array(self.r_diag, dtype=float)),
        )

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes: object) -> LqrConfig:
        """A validated copy with ``changes`` applied (``FieldError`` naming the field)."""
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise FieldError(unknown[0], f"{unknown[0]}: not an LqrConfig field",
                             changes[unknown[0]])
        values = {name: getattr(self, name) for name in self.field_names()}
        values.update(changes)
        return LqrConfig(**values)

    def as_dict(self) -> dict[str, Any]:
        """Every field as plain Python (lists for tuples), for JSON records of a run."""
        return {name: plain(getattr(self, name)) for name in self.field_names()}

    def as_parameters(self) -> dict[str, Any]:
        """Flat ROS 2 parameters: matrices as row-major flat lists, the rest as is."""
        params = self.as_dict()
        for name in _MATRICES:
            params[name] = [float(x) for row in getattr(self, name) for x in row]
        return params

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> LqrConfig:
        """Inverse of :meth:`as_parameters` (absent parameters keep their defaults).

        The flat matrices are reshaped with ``n_x = √len(a_matrix)``,
        ``n_u = len(b_matrix) / n_x``, ``n_y = len(c_matrix) / n_x``.
        """
        unknown = sorted(set(params) - set(cls.field_names()))
        if unknown:
            raise FieldError(unknown[0], f"{unknown[0]}: not an LqrConfig parameter",
                             params[unknown[0]])
        values = dict(params)
        flats = {}
        for name in _MATRICES:
            if name in values:
                if not is_sequence(values[name]):
                    raise FieldError(
                        name,
                        f"{name}: expected a row-major flat list of numbers, got {values[name]!r}",
                        values[name],
                    )
                flats[name] = list(values[name])
        flat_a = flats.get("a_matrix", [x for row in _A for x in row])
        n_x = math.isqrt(len(flat_a))
        if n_x * n_x != len(flat_a) or n_x == 0:
            raise FieldError("a_matrix",
                             f"a_matrix: expected n_x² values (row-major), got {len(flat_a)}",
                             flat_a)
        for name, flat in flats.items():
            if not flat or len(flat) % n_x:
                raise FieldError(
                    name,
                    f"{name}: {len(flat)} values do not fill rows of {n_x}"
                    if name == "c_matrix"
                    else f"{name}: {len(flat)} values do not make {n_x} rows",
                    flat,
                )
            width = n_x if name == "c_matrix" else len(flat) // n_x
            values[name] = [flat[k : k + width] for k in range(0, len(flat), width)]
        return cls(**values)

