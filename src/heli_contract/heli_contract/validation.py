"""Checks of user-given values, shared by every package of the workspace.

Each helper turns a user value (scalar, list, tuple, numpy array) into the plain form a
frozen dataclass stores (``float``, ``int``, tuples) or a numpy vector, or raises
:class:`FieldError` (a ``ValueError``) whose message starts with the field's name and
says why the value was refused (``"Ts: must be finite and > 0 (s), got nan"``), and
whose :attr:`FieldError.field` is that name. A helper never changes anything: callers
validate every field before they commit any (nothing half-applied).

Used by :mod:`heli_sim` (parameters, plant configuration, model functions) and by the
``epsac_controller`` and ``lqr_controller`` configurations.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "FieldError",
    "as_array",
    "as_choice",
    "as_float",
    "as_float_tuple",
    "as_int",
    "as_int_tuple",
    "as_names",
    "as_nested_float",
    "as_pair",
    "as_vector",
    "broadcast",
    "is_sequence",
    "plain",
    "refuse_unknown_fields",
    "unknown_field",
]

FloatArray = NDArray[np.float64]

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

_T = TypeVar("_T")


class FieldError(ValueError):
    """A value refused for a named field or parameter.

    ``str(error)`` is the message (it starts with the field's name, an element's index
    included: ``"N2[1]: must be >= N1[1] = 1, got 0"``).

    Attributes:
        field: The name of the field or parameter as its owner knows it (``"N2"``: an
            element's index is in the message, not here).
        value: The value refused (the element's, when the message names an element), or
            ``None`` when the refusal concerns a combination of fields.
    """

    def __init__(self, field: str, message: str, value: object = None) -> None:
        super().__init__(message)
        self.field = field
        self.value = value

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across worker processes
        return (type(self), (self.field, str(self), self.value))


def _base(name: str) -> str:
    """The field of an element's name: ``"N2[1]"`` -> ``"N2"``."""
    return name.split("[", 1)[0]


def _refuse(name: str, value: object, reason: str) -> FieldError:
    """``FieldError`` with the message ``"<name>: <reason>"``."""
    return FieldError(_base(name), f"{name}: {reason}", value)


def unknown_field(name: str, owner: str, known: Sequence[str], value: object = None
                  ) -> FieldError:
    """The refusal of a field ``owner`` does not have (given ``value``): names the
    closest known field, or lists them all when none is close."""
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(known)}"
    return FieldError(name, f"{name}: unknown {owner} field ({hint})", value)


def refuse_unknown_fields(owner: str) -> Callable[[type[_T]], type[_T]]:
    """Class decorator (outside ``@dataclass``): an unknown keyword argument of the
    constructor raises :func:`unknown_field` instead of Python's ``TypeError``."""

    def decorate(cls: type[_T]) -> type[_T]:
        init: Callable[..., None] = cls.__init__
        known: tuple[str, ...] = tuple(cls.__dataclass_fields__)  # type: ignore[attr-defined]

        def __init__(self: _T, *args: Any, **kwargs: Any) -> None:
            for name in kwargs:
                if name not in known:
                    raise unknown_field(name, owner, known, kwargs[name])
            init(self, *args, **kwargs)

        functools.update_wrapper(__init__, init)
        setattr(cls, "__init__", __init__)  # noqa: B010 (replacing a method of the class)
        return cls

    return decorate


def is_sequence(value: object) -> bool:
    """Whether ``value`` is iterable and not a string."""
    return not isinstance(value, str | bytes) and hasattr(value, "__iter__")


def _items(value: object) -> tuple[object, ...]:
    """The items of a value :func:`is_sequence` accepted."""
    return tuple(cast("Iterable[object]", value))


def _number(value: object) -> float | None:
    """``value`` as a float, or ``None`` when it is not a single real number."""
    if isinstance(value, bool) or is_sequence(value):
        return None
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None


def as_float(
    name: str,
    value: object,
    *,
    positive: bool = False,
    nonneg: bool = False,
    allow_inf: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a float: finite unless ``allow_inf`` (never NaN); ``positive`` or
    ``nonneg`` add a sign requirement; ``unit`` is quoted in the messages."""
    number = _number(value)
    if number is None:
        kind = "a bool " if isinstance(value, bool) else ""
        shown = f"({value!r})" if kind else repr(value)
        raise _refuse(name, value, f"expected a number, got {kind}{shown}")
    where = f" ({unit})" if unit else ""
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        if allow_inf:
            raise _refuse(name, value, f"must not be NaN, got {number!r}")
        need = f"finite and > 0{where}" if positive else "finite"
        raise _refuse(name, value, f"must be {need}, got {number!r}")
    if positive and not number > 0.0:
        raise _refuse(name, value, f"must be > 0{where}, got {number!r}")
    if nonneg and not number >= 0.0:
        raise _refuse(name, value, f"must be >= 0{where}, got {number!r}")
    return number


def as_int(name: str, value: object, *, minimum: int | None = None, strict: bool = False) -> int:
    """``value`` as an int, at least ``minimum``. Integral floats (``2.0``) are accepted
    unless ``strict``; bools never are."""
    wanted = "an integer" if minimum is None else f"an integer >= {minimum}"
    if isinstance(value, bool) or is_sequence(value):
        raise _refuse(name, value, f"expected {wanted}, got {value!r}")
    if strict:
        if not isinstance(value, int | np.integer):
            raise _refuse(name, value, f"expected {wanted}, got {value!r}")
        result = int(value)
    else:
        number = _number(value)
        if number is None or not math.isfinite(number) or number != int(number):
            raise _refuse(name, value, f"expected {wanted}, got {value!r}")
        result = int(number)
    if minimum is not None and result < minimum:
        raise _refuse(name, value, f"must be >= {minimum}, got {result}")
    return result


def _sequence(name: str, value: object, size: int | None, what: str) -> tuple[object, ...]:
    """The items of ``value``, a non-empty sequence (of ``size`` items when given)."""
    if not is_sequence(value):
        raise _refuse(name, value, f"expected {what}, got {value!r}")
    items = _items(value)
    if size is not None and len(items) != size:
        raise _refuse(name, value, f"expected {size} values, got {len(items)}")
    if not items:
        raise _refuse(name, value, "must not be empty")
    return items


def as_float_tuple(
    name: str,
    value: object,
    size: int | None = None,
    *,
    positive: bool = False,
    nonneg: bool = False,
    allow_inf: bool = False,
) -> tuple[float, ...]:
    """``value`` as a tuple of floats (each checked as :func:`as_float`, named
    ``name[k]``), of length ``size`` when given."""
    items = _sequence(name, value, size, "a sequence of numbers")
    return tuple(
        as_float(f"{name}[{k}]", item, positive=positive, nonneg=nonneg, allow_inf=allow_inf)
        for k, item in enumerate(items)
    )


def as_int_tuple(
    name: str, value: object, size: int | None = None, *, minimum: int | None = None
) -> tuple[int, ...]:
    """``value`` as a tuple of ints (:func:`as_int`), of length ``size`` when given."""
    items = _sequence(name, value, size, "a sequence of integers")
    return tuple(as_int(f"{name}[{k}]", item, minimum=minimum) for k, item in enumerate(items))


def as_nested_float(name: str, value: object, depth: int) -> tuple[Any, ...]:
    """``value`` as nested tuples of finite floats, ``depth`` levels deep (>= 1)."""
    if depth == 1:
        return as_float_tuple(name, value)
    items = _sequence(name, value, None, f"a nested sequence ({depth} levels)")
    return tuple(as_nested_float(f"{name}[{k}]", item, depth - 1) for k, item in enumerate(items))


def as_choice(name: str, value: object, choices: Sequence[str]) -> str:
    """``value`` as one of ``choices`` (exact, case-sensitive)."""
    if not isinstance(value, str) or value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise _refuse(name, value, f"must be one of {allowed}, got {value!r}")
    return value


def as_pair(name: str, value: object) -> tuple[float, float]:
    """``value`` as a pair of finite floats (one message names the whole pair)."""
    if not is_sequence(value):
        raise _refuse(name, value, f"expected a pair of numbers, got {value!r}")
    items = _items(value)
    if len(items) != 2:
        raise _refuse(name, value, f"expected a pair of numbers, got {len(items)} values")
    numbers = [_number(item) for item in items]
    if numbers[0] is None or numbers[1] is None:
        raise _refuse(name, value, f"expected a pair of numbers, got {value!r}")
    return as_float(name, numbers[0]), as_float(name, numbers[1])


_REAL = (int, float, np.integer, np.floating)  # bool is an int; complex is neither


def _float_array(value: ArrayLike) -> FloatArray | None:
    """``value`` as a float array, or None where it is not made of real numbers.

    numpy alone would read ``"12"`` as 12.0, ``["1", "2"]`` as numbers and a complex array
    as its real part (with only a warning); all three are refused here.
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value.astype(np.float64, copy=False)
    if isinstance(value, (list, tuple)) and all(isinstance(v, _REAL) for v in value):
        return np.array(value, dtype=np.float64)  # the common case: a flat list of reals
    if isinstance(value, (str, bytes)):
        return None
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
        if raw.dtype.kind not in "biuf" and (raw.dtype.kind != "O" or any(
                isinstance(v, (str, bytes, complex, np.complexfloating)) for v in raw.flat)):
            return None
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        return None


def as_array(name: str, value: ArrayLike) -> FloatArray:
    """``value`` as a float array (any shape), or :class:`FieldError` naming ``name``."""
    arr = _float_array(value)
    if arr is None:
        raise _refuse(name, value, f"expected numbers, got {value!r}")
    return arr


def as_vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    """``value`` as a finite float vector of ``size`` entries."""
    arr = _float_array(value)
    if arr is None:
        raise _refuse(name, value, f"expected {size} numbers, got {value!r}")
    if arr.shape != (size,):
        raise _refuse(name, value, f"expected shape ({size},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise _refuse(name, value, f"must be finite, got {arr.tolist()}")
    return arr


def as_names(name: str, value: object, size: int) -> tuple[str, ...]:
    """``value`` as ``size`` unique identifiers (channel names used in keys)."""
    if not is_sequence(value):
        raise _refuse(name, value, f"expected a sequence of names, got {value!r}")
    names = _items(value)
    if len(names) != size:
        raise _refuse(name, value, f"expected {size} names, got {len(names)}")
    for k, item in enumerate(names):
        if not isinstance(item, str) or not _IDENTIFIER.match(item):
            raise _refuse(f"{name}[{k}]", item, f"expected an identifier, got {item!r}")
    if len(set(names)) != size:
        raise _refuse(name, value, f"names must be unique, got {names}")
    return cast("tuple[str, ...]", names)  # every item checked to be a str above


def broadcast(value: object, size: int) -> object:
    """A scalar given for a per-channel field applies to every channel."""
    if isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool):
        return (value,) * size
    return value


def plain(value: Any) -> Any:
    """Tuples (nested) as lists: the JSON/ROS-parameter form of a stored field."""
    if isinstance(value, tuple):
        return [plain(v) for v in value]
    return value
