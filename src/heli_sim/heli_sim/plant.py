"""The sampled plant: saturation, ZOH integration, end stops and measurement.

:class:`HeliPlant` advances eqs (13)-(14) one sample ``Ts`` at a time with the inputs
held (zero-order hold), after saturating the voltages to the actuator range. Optional,
all off by default: pitch end stops, encoder quantisation and Gaussian measurement
noise (seeded, reproducible). The model of each is documented in ``docs/model.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from heli_contract import paper
from heli_contract.validation import (
    FieldError,
    as_float,
    as_int,
    as_pair,
    as_vector,
    refuse_unknown_fields,
)
from heli_sim.integrator import make_rk4_step
from heli_sim.params import HeliParams

__all__ = ["DEFAULT_SUBSTEPS", "HeliPlant", "PlantConfig"]

FloatArray = NDArray[np.float64]

#: RK4 steps per sample by default: meets 1e-6 rad over 10 s against ``solve_ivp``
#: (``test/core/heli_sim/test_integrator.py``) at the lowest cost measured by
#: ``benchmarks/bench_plant.py``.
DEFAULT_SUBSTEPS = 2


@refuse_unknown_fields("PlantConfig")
@dataclass(frozen=True)
class PlantConfig:
    """Sampling, actuator and sensor configuration of :class:`HeliPlant`.

    Attributes:
        Ts: Sample time, s (> 0). Inputs are held over each sample.
        v_min: Lower voltage limits ``(V_mp, V_my)``, V.
        v_max: Upper voltage limits ``(V_mp, V_my)``, V; each ``>= v_min``.
        pitch_limits: Pitch end stops ``(θ_min, θ_max)`` in rad (``θ_min < θ_max``), or
            ``None`` for none.
        encoder_resolution: Encoder step ``(pitch, yaw)`` in rad/count (> 0), or ``None``
            for exact angles.
        noise_std: Standard deviation ``(pitch, yaw)`` of additive Gaussian measurement
            noise in rad (>= 0), or ``None`` for none.
        seed: Seed of the noise generator (``numpy.random.default_rng``), or ``None``.
        substeps: RK4 steps per sample (>= 1).
    """

    Ts: float = paper.TS
    v_min: tuple[float, float] = paper.V_MIN
    v_max: tuple[float, float] = paper.V_MAX
    pitch_limits: tuple[float, float] | None = None
    encoder_resolution: tuple[float, float] | None = None
    noise_std: tuple[float, float] | None = None
    seed: int | None = None
    substeps: int = DEFAULT_SUBSTEPS

    def __post_init__(self) -> None:
        ts = as_float("Ts", self.Ts, positive=True, unit="s")
        v_min = as_pair("v_min", self.v_min)
        v_max = as_pair("v_max", self.v_max)
        for i, axis in enumerate(("V_mp", "V_my")):
            if v_max[i] < v_min[i]:
                raise FieldError(
                    "v_max", f"v_max: {axis} upper limit {v_max[i]} V is below v_min {v_min[i]} V",
                    self.v_max,
                )
        pitch_limits = None
        if self.pitch_limits is not None:
            pitch_limits = as_pair("pitch_limits", self.pitch_limits)
            if not pitch_limits[0] < pitch_limits[1]:
                raise FieldError(
                    "pitch_limits",
                    f"pitch_limits: lower stop must be below upper stop, got {pitch_limits}",
                    self.pitch_limits,
                )
        resolution = None
        if self.encoder_resolution is not None:
            resolution = as_pair("encoder_resolution", self.encoder_resolution)
            if not min(resolution) > 0.0:
                raise FieldError("encoder_resolution",
                                 f"encoder_resolution: must be > 0 rad/count, got {resolution}",
                                 self.encoder_resolution)
        noise = None
        if self.noise_std is not None:
            noise = as_pair("noise_std", self.noise_std)
            if not min(noise) >= 0.0:
                raise FieldError("noise_std", f"noise_std: must be >= 0 rad, got {noise}",
                                 self.noise_std)
        seed = self.seed
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)
                                 or seed < 0):
            raise FieldError("seed",
                             f"seed: expected a non-negative integer or None, got {seed!r}", seed)
        substeps = as_int("substeps", self.substeps, minimum=1, strict=True)
        for name, value in (
            ("Ts", ts),
            ("v_min", v_min),
            ("v_max", v_max),
            ("pitch_limits", pitch_limits),
            ("encoder_resolution", resolution),
            ("noise_std", noise),
            ("seed", None if seed is None else int(seed)),
            ("substeps", int(substeps)),
        ):
            object.__setattr__(self, name, value)

    def replace(self, **changes: object) -> PlantConfig:
        """A validated copy with ``changes``; an unknown field is refused by name."""
        names = {f.name for f in fields(self)}
        for name in changes:
            if name not in names:
                raise FieldError(name, f"{name}: unknown plant configuration field",
                                 changes[name])
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return PlantConfig(**values)


class HeliPlant:
    """The nonlinear 2-DOF helicopter, sampled at ``config.Ts`` with ZOH inputs.

    Args:
        params: Physical parameters (e.g. ``parameter_set("table_i")``).
        config: Sampling, actuator and sensor configuration.
        x0: Initial state ``[θ, ψ, θ̇, ψ̇]``, default rest at zero.

    Example:
        >>> from heli_sim import HeliPlant, parameter_set, trim
        >>> p = parameter_set("identified")
        >>> plant = HeliPlant(p)
        >>> x = plant.step(trim(p))          # one 10 ms step at the trim: stays at rest
    """

    def __init__(
        self,
        params: HeliParams,
        config: PlantConfig | None = None,
        x0: ArrayLike | None = None,
    ) -> None:
        if not isinstance(params, HeliParams):
            raise TypeError(f"params: expected HeliParams, got {type(params).__name__}")
        config = PlantConfig() if config is None else config
        if not isinstance(config, PlantConfig):
            raise TypeError(f"config: expected PlantConfig, got {type(config).__name__}")
        self._params = params
        self._config = config
        self._step = make_rk4_step(params, config.Ts, config.substeps, config.pitch_limits)
        self._vmin0, self._vmin1 = config.v_min
        self._vmax0, self._vmax1 = config.v_max
        self._ts = config.Ts
        self._x = (0.0, 0.0, 0.0, 0.0)
        self._k = 0
        self._applied = (0.0, 0.0)
        self._rng = np.random.default_rng(config.seed)
        self.reset(x0)

    @property
    def params(self) -> HeliParams:
        """The physical parameters."""
        return self._params

    @property
    def config(self) -> PlantConfig:
        """The sampling, actuator and sensor configuration."""
        return self._config

    @property
    def state(self) -> FloatArray:
        """A copy of the true state ``[θ, ψ, θ̇, ψ̇]``."""
        return np.array(self._x)

    @property
    def t(self) -> float:
        """Simulation time ``k · Ts`` in s."""
        return self._k * self._ts

    @property
    def k(self) -> int:
        """Number of steps taken since the last reset."""
        return self._k

    @property
    def applied(self) -> FloatArray:
        """The saturated voltages ``[V_mp, V_my]`` applied during the last step."""
        return np.array(self._applied)

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Set the state to ``x0`` (default rest at zero) and the time to 0.

        The noise generator is not reseeded (a new run continues the noise stream);
        build a new plant to replay the same noise.
        """
        if x0 is None:
            x = (0.0, 0.0, 0.0, 0.0)
        else:
            arr = as_vector("x0", x0, 4)
            lim = self._config.pitch_limits
            if lim is not None and not lim[0] <= arr[0] <= lim[1]:
                raise FieldError("x0", f"x0: pitch {arr[0]} rad is outside pitch_limits {lim}",
                                 x0)
            x = (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]))
        self._x = x
        self._k = 0
        self._applied = (0.0, 0.0)

    def reconfigure(self, config: PlantConfig) -> None:
        """Use ``config`` from the next step and measurement on, keeping the state, the
        time and the noise stream.

        The limits, end stops and sensor options may change; ``Ts``, ``substeps`` and
        ``seed`` define the sampling grid and the noise stream of a run and may not. The
        check comes first: a refused configuration leaves the plant as it was.

        Raises:
            TypeError: ``config`` is not a :class:`PlantConfig`.
            FieldError: ``Ts``, ``substeps`` or ``seed`` differ from the current ones,
                or the current pitch lies outside the new ``pitch_limits``.
        """
        if not isinstance(config, PlantConfig):
            raise TypeError(f"config: expected PlantConfig, got {type(config).__name__}")
        for name in ("Ts", "substeps", "seed"):
            old, new = getattr(self._config, name), getattr(config, name)
            if new != old:
                raise FieldError(name, f"{name}: cannot change while the plant runs "
                                       f"(is {old!r}, asked {new!r})", new)
        lim = config.pitch_limits
        if lim is not None and not lim[0] <= self._x[0] <= lim[1]:
            raise FieldError("pitch_limits", f"pitch_limits: the pitch is {self._x[0]} rad, "
                                             f"outside the new stops {lim}", lim)
        self._step = make_rk4_step(self._params, config.Ts, config.substeps, lim)
        self._vmin0, self._vmin1 = config.v_min
        self._vmax0, self._vmax1 = config.v_max
        self._config = config

    def saturate(self, v: ArrayLike) -> FloatArray:
        """``v`` clipped to ``[v_min, v_max]`` (does not step)."""
        clipped: FloatArray = np.clip(
            np.asarray(v, dtype=float), self._config.v_min, self._config.v_max
        )
        return clipped

    def step(self, v: ArrayLike, tau: ArrayLike = (0.0, 0.0)) -> FloatArray:
        """Advance one sample with voltages ``v`` and disturbance torques ``tau`` held.

        ``v`` is saturated to ``[v_min, v_max]`` first (the result is :attr:`applied`).
        A non-finite or ill-shaped ``v`` or ``tau`` raises ``ValueError`` and leaves the
        plant unchanged.

        Returns:
            The new true state (a copy).
        """
        # Fast path on Python floats (``tolist`` is cheaper than unpacking numpy scalars);
        # anything but an array, list or tuple (a string unpacks too) goes through
        # ``as_vector``, which converts what it accepts and names what it refuses.
        volts: Any = v
        torques: Any = tau
        if type(volts) is np.ndarray:
            volts = volts.tolist()
        elif type(volts) is not tuple and type(volts) is not list:
            volts = as_vector("v", volts, 2).tolist()
        if type(torques) is np.ndarray:
            torques = torques.tolist()
        elif type(torques) is not tuple and type(torques) is not list:
            torques = as_vector("tau", torques, 2).tolist()
        try:
            v0, v1 = volts
            t0, t1 = torques
            v0 = float(v0)
            v1 = float(v1)
            t0 = float(t0)
            t1 = float(t1)
        except (TypeError, ValueError):
            self._check_inputs(volts, torques)
            raise
        if not (math.isfinite(v0 + v1) and math.isfinite(t0 + t1)):
            self._check_inputs(volts, torques)
        # Saturation (NaN-free here).
        v0 = self._vmin0 if v0 < self._vmin0 else self._vmax0 if v0 > self._vmax0 else v0
        v1 = self._vmin1 if v1 < self._vmin1 else self._vmax1 if v1 > self._vmax1 else v1
        x = self._step(*self._x, v0, v1, t0, t1)
        self._x = x
        self._applied = (v0, v1)
        self._k += 1
        return np.array(x)

    @staticmethod
    def _check_inputs(v: ArrayLike, tau: ArrayLike) -> None:
        """Raise a ``ValueError`` naming the bad input (the slow path of :meth:`step`)."""
        for name, value in (("v", v), ("tau", tau)):
            as_vector(name, value, 2)

    def measure(self) -> FloatArray:
        """Measured ``[θ, ψ]``: true angles, quantised then noisy if so configured.

        Quantisation rounds to the nearest encoder count, ``q · round(angle / q)``;
        noise is drawn from the plant's seeded generator on every call.
        """
        y = np.array(self._x[:2])
        res = self._config.encoder_resolution
        if res is not None:
            q = np.asarray(res)
            y = q * np.round(y / q)
        std = self._config.noise_std
        if std is not None:
            y = y + self._rng.normal(0.0, 1.0, 2) * np.asarray(std)
        return y
