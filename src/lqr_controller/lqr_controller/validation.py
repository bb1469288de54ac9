"""Field coercion helpers for the configuration dataclasses.

Each helper turns a user value (list, tuple, numpy array, scalar) into the immutable,
plain-Python form a frozen dataclass stores, or raises :class:`ValueError` whose message
starts with the field's name and says why the value was refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = [
    "as_choice",
    "as_float",
    "as_float_tuple",
    "as_int",
    "as_int_tuple",
    "as_nested_float",
]


def _is_sequence(value: object) -> bool:
    return not isinstance(value, str | bytes) and hasattr(value, "__iter__")


def as_float(
    name: str,
    value: object,
    *,
    positive: bool = False,
    nonneg: bool = False,
    allow_inf: bool = False,
) -> float:
    """``value`` as a float, finite unless ``allow_inf`` (NaN never); ``positive``/``nonneg``
    add a sign requirement."""
    if isinstance(value, bool) or _is_sequence(value):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        raise ValueError(f"{name}: must be finite, got {number!r}")
    if positive and number <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {number!r}")
    if nonneg and number < 0.0:
        raise ValueError(f"{name}: must be >= 0, got {number!r}")
    return number


def as_int(name: str, value: object, *, minimum: int | None = None) -> int:
    """``value`` as an int (integral floats accepted), at least ``minimum``."""
    if isinstance(value, bool) or _is_sequence(value):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected an integer, got {value!r}") from None
    if not math.isfinite(number) or number != int(number):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    result = int(number)
    if minimum is not None and result < minimum:
        raise ValueError(f"{name}: must be >= {minimum}, got {result}")
    return result


def as_float_tuple(
    name: str,
    value: object,
    size: int | None = None,
    *,
    positive: bool = False,
    nonneg: bool = False,
    allow_inf: bool = False,
    allow_empty: bool = False,
) -> tuple[float, ...]:
    """``value`` as a tuple of finite floats, of length ``size`` when given."""
    if not _is_sequence(value):
        raise ValueError(f"{name}: expected a sequence of numbers, got {value!r}")
    items = tuple(value)  # type: ignore[arg-type]
    if not items and allow_empty:
        return ()
    if size is not None and len(items) != size:
        raise ValueError(f"{name}: expected {size} values, got {len(items)}")
    if not items:
        raise ValueError(f"{name}: must not be empty")
    return tuple(
        as_float(f"{name}[{k}]", item, positive=positive, nonneg=nonneg, allow_inf=allow_inf)
        for k, item in enumerate(items)
    )


def as_int_tuple(
    name: str, value: object, size: int | None = None, *, minimum: int | None = None
) -> tuple[int, ...]:
    """``value`` as a tuple of ints, of length ``size`` when given."""
    if not _is_sequence(value):
        raise ValueError(f"{name}: expected a sequence of integers, got {value!r}")
    items = tuple(value)  # type: ignore[arg-type]
    if size is not None and len(items) != size:
        raise ValueError(f"{name}: expected {size} values, got {len(items)}")
    if not items:
        raise ValueError(f"{name}: must not be empty")
    return tuple(as_int(f"{name}[{k}]", item, minimum=minimum) for k, item in enumerate(items))


def as_nested_float(name: str, value: object, depth: int) -> tuple:
    """``value`` as nested tuples of finite floats, ``depth`` levels deep (>= 1)."""
    if depth == 1:
        return as_float_tuple(name, value)
    if not _is_sequence(value):
        raise ValueError(f"{name}: expected a nested sequence ({depth} levels), got {value!r}")
    items = tuple(value)  # type: ignore[arg-type]
    if not items:
        raise ValueError(f"{name}: must not be empty")
    return tuple(as_nested_float(f"{name}[{k}]", item, depth - 1) for k, item in enumerate(items))


def as_choice(name: str, value: object, choices: Sequence[str]) -> str:
    """``value`` as one of ``choices`` (exact, case-sensitive)."""
    if not isinstance(value, str) or value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ValueError(f"{name}: must be one of {allowed}, got {value!r}")
    return value
