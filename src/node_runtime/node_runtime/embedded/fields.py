"""Message fields as rclpy's generated classes treat them: defaults, checks, Python types.

A :class:`Field` is built from one rosbags field description and knows the field's IDL
type (what ``get_fields_and_field_types`` reports), how to make its default (zero, empty,
nested defaults) and how to check and convert an assigned value with rclpy's rules: a
refused value raises :class:`FieldValueError` naming the field. Python types are rclpy's:
``array.array`` (:class:`NumericSequence`) for numeric sequences, numpy arrays for
fixed-size numeric arrays, lists otherwise (:class:`BoolList` for ``bool[]``), ``bytes`` of
length 1 for ``byte``.
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable, Set
from typing import Any

import numpy as np

__all__ = [
    "DTYPES",
    "FLOAT_LIMITS",
    "INT_RANGES",
    "NUMERIC",
    "TYPECODES",
    "BoolList",
    "Field",
    "FieldValueError",
    "NumericSequence",
]

#: Inclusive value range of each ROS integer type.
INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1), "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1), "uint64": (0, 2**64 - 1),
}
#: Largest finite magnitude of each ROS float type.
FLOAT_LIMITS = {"float32": 3.402823466e38, "float64": 1.7976931348623157e308}
#: ``array.array`` type code of each numeric ROS type.
TYPECODES = {"int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i",
             "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d"}
#: numpy dtype of each numeric ROS type.
DTYPES = {k: np.dtype(k) for k in TYPECODES}
#: The numeric ROS base types.
NUMERIC = frozenset(TYPECODES)
_IDL_NAMES = {"bool": "boolean", "byte": "octet", "float32": "float", "float64": "double",
              "string": "string", **{k: k for k in INT_RANGES}}


class FieldValueError(AssertionError, TypeError):
    """A value refused by a message field setter.

    rclpy's setters raise ``AssertionError`` with a message naming the field; this is an
    ``AssertionError`` too (so code written for rclpy behaves the same) and a ``TypeError``.
    """


class NumericSequence(array.array):
    """``array.array`` (what rclpy gives for numeric sequences) that rosbags' generated CDR
    code can also read directly (``.view(numpy.uint8)``), so no copy is needed to
    serialise. It is an ``array.array`` in every other respect."""

    def view(self, dtype: Any) -> np.ndarray:
        return np.frombuffer(self, dtype=dtype) if len(self) else np.empty(0, dtype=dtype)

    def __repr__(self) -> str:
        return f"array({self.typecode!r}, {self.tolist()!r})" if len(self) else \
            f"array({self.typecode!r})"

    def __reduce_ex__(self, protocol: Any) -> Any:
        return (_numeric_sequence, (self.typecode, self.tobytes()))


def _numeric_sequence(code: str, data: bytes) -> NumericSequence:
    out = NumericSequence(code)
    out.frombytes(data)
    return out


class BoolList(list):
    """A ``list`` of bools (rclpy's type for ``bool[]``) readable by rosbags' CDR code."""

    __slots__ = ()

    def view(self, dtype: Any) -> np.ndarray:
        return np.array(self, dtype=bool).view(dtype)


def _fail(field: str, what: str) -> FieldValueError:
    return FieldValueError(f"The '{field}' field must be {what}")


def _is_sequence(value: Any) -> bool:
    return (isinstance(value, (list, tuple, Set, array.array, range))
            or (hasattr(value, "__len__") and hasattr(value, "__getitem__")
                and not isinstance(value, (str, bytes, bytearray, np.ndarray))))


def _scalar_check(field: str, base: str, bound: int) -> Callable[[Any], Any]:
    """Validator of one scalar value of ROS base type ``base``."""
    check: Callable[[Any], Any]
    if base == "bool":
        def check(v: Any) -> Any:
            if not isinstance(v, bool):
                raise _fail(field, "of type 'bool'")
            return v
    elif base == "byte":
        def check(v: Any) -> Any:
            if not (isinstance(v, bytes) and len(v) == 1):
                raise _fail(field, "of type 'bytes' with length 1")
            return v
    elif base in INT_RANGES:
        lo, hi = INT_RANGES[base]

        def check(v: Any) -> Any:
            if not isinstance(v, int):
                raise _fail(field, "of type 'int'")
            if not lo <= v <= hi:
                raise _fail(field, f"an integer in [{lo}, {hi}]")
            return int(v)
    elif base in FLOAT_LIMITS:
        limit = FLOAT_LIMITS[base]

        def check(v: Any) -> Any:
            if not isinstance(v, float):
                raise _fail(field, "of type 'float'")
            if (v < -limit or v > limit) and not math.isinf(v):
                raise _fail(field, f"a {base} in [{-limit}, {limit}]")
            return float(v)
    elif base == "string":
        def check(v: Any) -> Any:
            if not isinstance(v, str):
                raise _fail(field, "of type 'str'")
            if bound and len(v) > bound:
                raise _fail(field, f"a string of length <= {bound}")
            return v
    else:  # pragma: no cover - the store has no other base types
        raise TypeError(f"unsupported base type {base!r} for field {field!r}")
    return check


class Field:
    """One field of a message type: its kind, how to default it and how to check it.

    ``kind`` is ``"msg"`` (a nested message), ``"prim"`` (a scalar), ``"array"`` (fixed
    length ``length``) or ``"seq"`` (unbounded, or bounded by ``length``); ``nested`` is
    the element's message type name, else ``base`` its ROS base type (``bound``: a string's
    maximum length). ``resolve`` gives the message class of a type name.
    """

    __slots__ = ("base", "bound", "check", "default", "idl", "kind", "length", "name",
                 "nested", "resolve")

    def __init__(self, name: str, desc: Any, resolve: Callable[[str], type]) -> None:
        from rosbags.typesys.base import Nodetype

        self.name = name
        self.resolve = resolve
        self.nested: str | None = None
        self.base = ""
        self.bound = 0
        self.length = 0
        kind, rest = desc
        if kind == Nodetype.NAME:
            self.kind = "msg"
            self.nested = rest
        elif kind == Nodetype.BASE:
            self.kind = "prim"
            self.base, self.bound = rest[0], rest[1]
        else:
            self.kind = "array" if kind == Nodetype.ARRAY else "seq"
            (sub_kind, sub_rest), n = rest
            self.length = n
            if sub_kind == Nodetype.NAME:
                self.nested = sub_rest
            else:
                self.base, self.bound = sub_rest[0], sub_rest[1]
        self.idl = self._idl()
        self.default = self._default_factory()
        self.check = self._validator()

    def _idl(self) -> str:
        if self.nested is not None:
            pkg, _, name = self.nested.split("/")
            elem = f"{pkg}/{name}"
        else:
            elem = _IDL_NAMES[self.base]
            if self.base == "string" and self.bound:
                elem = f"string<{self.bound}>"
        if self.kind in ("msg", "prim"):
            return elem
        if self.kind == "array":
            return f"{elem}[{self.length}]"
        return f"sequence<{elem}, {self.length}>" if self.length else f"sequence<{elem}>"

    def _default_factory(self) -> Callable[[], Any]:
        resolve, nested, n = self.resolve, self.nested, self.length
        if nested is not None:
            if self.kind == "msg":
                return lambda: resolve(nested)()
            if self.kind == "array":
                return lambda: [resolve(nested)() for _ in range(n)]
            return list
        if self.kind == "prim":
            value = {"bool": False, "byte": b"\x00", "string": ""}.get(
                self.base, 0.0 if self.base in FLOAT_LIMITS else 0)
            return lambda: value
        if self.kind == "array":
            if self.base in NUMERIC:
                dtype = DTYPES[self.base]
                return lambda: np.zeros(n, dtype=dtype)
            if self.base == "bool":
                return lambda: BoolList([False] * n)
            item = {"byte": b"\x00", "string": ""}[self.base]
            return lambda: [item] * n
        if self.base in NUMERIC:
            code = TYPECODES[self.base]
            return lambda: NumericSequence(code)
        if self.base == "bool":
            return BoolList
        return list

    def _message_check(self, nested: str, what: str) -> Callable[[Any], Any]:
        """Validator of one nested message of type ``nested`` (``what`` names the field's
        expected value in the refusal, with ``{}`` for the class name)."""
        name, resolve = self.name, self.resolve

        def check(v: Any) -> Any:
            cls = resolve(nested)
            if not isinstance(v, cls):
                raise _fail(name, what.format(cls.__name__))
            return v
        return check

    def _validator(self) -> Callable[[Any], Any]:
        name = self.name
        if self.kind == "msg" and self.nested is not None:
            return self._message_check(self.nested, "a sub message of type '{}'")
        if self.kind == "prim":
            return _scalar_check(name, self.base, self.bound)
        elem_check = (self._message_check(self.nested, "a set or sequence of '{}' messages")
                      if self.nested is not None else
                      _scalar_check(name, self.base, self.bound))
        length, fixed = self.length, self.kind == "array"
        what = (f"a set or sequence with length {length}" if fixed else
                f"a set or sequence with length <= {length}" if length else
                "a set or sequence")

        if self.base in NUMERIC and self.nested is None:
            if fixed:
                return self._array_check(elem_check, what)
            return self._sequence_check(elem_check, what)

        if self.base == "byte" and self.nested is None:
            def check_bytes(v: Any) -> Any:
                if isinstance(v, (bytes, bytearray)):
                    items = [bytes([b]) for b in v]
                elif _is_sequence(v):
                    items = [bytes([x]) if isinstance(x, int) and not isinstance(x, bool)
                             else elem_check(x) for x in v]
                else:
                    raise _fail(name, f"{what} of bytes")
                if (fixed and len(items) != length) or (not fixed and length
                                                        and len(items) > length):
                    raise _fail(name, what)
                return items
            return check_bytes

        make = BoolList if self.base == "bool" and self.nested is None else list

        def check_list(v: Any) -> Any:
            if not _is_sequence(v):
                raise _fail(name, what)
            if (fixed and len(v) != length) or (not fixed and length and len(v) > length):
                raise _fail(name, what)
            return make([elem_check(x) for x in v])
        return check_list

    def _array_check(self, elem_check: Callable[[Any], Any],
                     what: str) -> Callable[[Any], Any]:
        """Validator of a fixed-size numeric array (a numpy array, as in rclpy)."""
        name, length, dtype = self.name, self.length, DTYPES[self.base]

        def check_array(v: Any) -> Any:
            if isinstance(v, np.ndarray):
                if v.dtype != dtype:
                    raise _fail(name, f"a numpy.ndarray of dtype '{dtype}'")
                if v.size != length:
                    raise _fail(name, f"a numpy.ndarray of size {length}")
                return v
            if not _is_sequence(v) or len(v) != length:
                raise _fail(name, what)
            return np.array([elem_check(x) for x in v], dtype=dtype)
        return check_array

    def _sequence_check(self, elem_check: Callable[[Any], Any],
                        what: str) -> Callable[[Any], Any]:
        """Validator of a numeric sequence (an ``array.array``, as in rclpy)."""
        name, length, base = self.name, self.length, self.base
        code = TYPECODES[base]
        is_float = base in FLOAT_LIMITS
        elem_type = float if is_float else int
        lo, hi = INT_RANGES.get(base, (0, 0))
        float32 = base == "float32"

        def check_seq(v: Any) -> Any:
            if isinstance(v, array.array):
                if v.typecode != code:
                    raise _fail(name, f"an array.array of type code '{code}'")
                if length and len(v) > length:
                    raise _fail(name, what)
                return v if type(v) is NumericSequence else NumericSequence(code, v)
            if not _is_sequence(v):
                raise _fail(name, f"{what} of '{_IDL_NAMES[base]}' values "
                                  "(a numpy array is not accepted, as in rclpy: "
                                  "use .tolist())")
            if length and len(v) > length:
                raise _fail(name, what)
            # fast path: exact floats (a double holds any of them) / ints in range
            if all(type(x) is elem_type for x in v) and not float32 and (
                    is_float or not v or (lo <= min(v) and max(v) <= hi)):
                return NumericSequence(code, v)
            return NumericSequence(code, [elem_check(x) for x in v])
        return check_seq
