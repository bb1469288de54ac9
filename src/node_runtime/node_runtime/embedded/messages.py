"""ROS 2 message and service classes built from rosbags' Jazzy type store.

rclpy's generated messages are default-constructible and mutable, and check every
assignment (``msg.position = [0.1, 0.2]`` is fine, ``msg.position = [1, 2]`` is refused
because the values are not ``float``). rosbags' dataclasses want every field at
construction. This module builds, from the type store's definitions, classes that behave
like rclpy's -- same field names, defaults (zero, empty, nested defaults), Python types
(``array.array`` for numeric sequences, numpy arrays for fixed-size numeric arrays, lists
otherwise, ``bytes`` of length 1 for ``byte``) and constants. CDR comes from codecs generated
from the same definitions (:mod:`.cdr`), byte-identical to rosbags'
``Typestore.serialize_cdr`` / ``deserialize_cdr``, which stay here as the reference and the
fallback (:func:`serialize_rosbags`, :func:`deserialize_rosbags`).

Services are registered from their ``.srv`` definitions (the store has only messages) as
``<pkg>/srv/<Name>_Request``/``_Response``/``_Event`` plus the service type itself
(fields ``request_message``, ``response_message``, ``event_message``), which is what
REP 2011 hashes to give the service's RIHS01 type hash.

One correction to the store: a ``.msg`` ``char`` is ``uint8`` in ROS 2's IDL (rosidl_adapter),
and rosbags keeps it as ``char`` (type id 13 instead of 3), which changes the RIHS01 hash of
``service_msgs/msg/ServiceEventInfo`` and thereby of every service. With the correction
the hash of ``example_interfaces/srv/AddTwoInts`` equals the value printed in rmw_zenoh's
design doc (``RIHS01_e118de6b...``); see the tests.
"""

from __future__ import annotations

import array
import math
import operator
import struct
import threading
from collections.abc import Callable, Set
from typing import Any

import numpy as np

__all__ = [
    "FieldValueError",
    "Message",
    "deserialize",
    "deserialize_rosbags",
    "get_message",
    "get_service",
    "is_message_class",
    "register_message_definition",
    "register_service_definition",
    "serialize",
    "serialize_rosbags",
    "type_hash",
    "typestore",
]


class FieldValueError(AssertionError, TypeError):
    """A value refused by a message field setter.

    rclpy's setters raise ``AssertionError`` with a message naming the field; this is an
    ``AssertionError`` too (so code written for rclpy behaves the same) and a ``TypeError``.
    """


# ---------------------------------------------------------------------------------------
# The type store
# ---------------------------------------------------------------------------------------

_lock = threading.RLock()
_store: Any = None

# rcl_interfaces services (Jazzy definitions, comments dropped) and the demo service whose
# hash rmw_zenoh's design doc prints.
_SERVICE_DEFINITIONS = {
    "rcl_interfaces/srv/GetParameters": "string[] names\n---\nParameterValue[] values\n",
    "rcl_interfaces/srv/SetParameters":
        "Parameter[] parameters\n---\nSetParametersResult[] results\n",
    "rcl_interfaces/srv/SetParametersAtomically":
        "Parameter[] parameters\n---\nSetParametersResult result\n",
    "rcl_interfaces/srv/ListParameters":
        "uint64 DEPTH_RECURSIVE=0\nstring[] prefixes\nuint64 depth\n---\n"
        "ListParametersResult result\n",
    "rcl_interfaces/srv/DescribeParameters":
        "string[] names\n---\nParameterDescriptor[] descriptors\n",
    "rcl_interfaces/srv/GetParameterTypes": "string[] names\n---\nuint8[] types\n",
    "example_interfaces/srv/AddTwoInts": "int64 a\nint64 b\n---\nint64 sum\n",
}


def _fix_char(desc: Any) -> Any:
    from rosbags.typesys.base import Nodetype

    kind, rest = desc
    if kind == Nodetype.BASE and rest[0] == "char":
        return (kind, ("uint8", 0))
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return (kind, (_fix_char(rest[0]), rest[1]))
    return desc


def typestore() -> Any:
    """The process-wide rosbags Jazzy type store (with services registered)."""
    global _store
    with _lock:
        if _store is None:
            from rosbags.typesys import Stores, get_typestore

            store = get_typestore(Stores.ROS2_JAZZY)
            for name, (consts, fields) in list(store.fielddefs.items()):
                store.fielddefs[name] = (
                    [(c, "uint8" if t == "char" else t, v) for c, t, v in consts],
                    [(f, _fix_char(d)) for f, d in fields])
            _store = store
            for name, text in _SERVICE_DEFINITIONS.items():
                _register_service(store, name, text)
        return _store


def _split_name(name: str, kind: str) -> tuple[str, str]:
    parts = name.split("/")
    if len(parts) != 3 or parts[1] != kind or not parts[0] or not parts[2]:
        raise ValueError(f"type name {name!r} must look like 'pkg/{kind}/Name'")
    return parts[0], parts[2]


def _register_service(store: Any, name: str, text: str) -> None:
    from rosbags.typesys import get_types_from_msg
    from rosbags.typesys.base import Nodetype

    pkg, base = _split_name(name, "srv")
    chunks = text.split("\n---\n") if not text.startswith("---") else ["", text[4:]]
    if len(chunks) != 2:
        raise ValueError(f"service definition of {name} must have one '---' separator")
    request, response = chunks
    # Parse as if the parts were messages of the package (so that unqualified references
    # resolve to <pkg>/msg/X), then move the service's own types to <pkg>/srv/.
    own = {f"{pkg}/msg/{base}{s}": f"{pkg}/srv/{base}{s}"
           for s in ("_Request", "_Response", "_Event", "")}
    raw: dict[str, Any] = {}
    raw.update(get_types_from_msg(request, f"{pkg}/msg/{base}_Request"))
    raw.update(get_types_from_msg(response, f"{pkg}/msg/{base}_Response"))
    raw.update(get_types_from_msg(
        f"service_msgs/ServiceEventInfo info\n{base}_Request[<=1] request\n"
        f"{base}_Response[<=1] response\n", f"{pkg}/msg/{base}_Event"))
    raw.update(get_types_from_msg(
        f"{base}_Request request_message\n{base}_Response response_message\n"
        f"{base}_Event event_message\n", f"{pkg}/msg/{base}"))

    def fix(desc: Any) -> Any:
        kind, rest = desc
        if kind == Nodetype.NAME:
            return (kind, own.get(rest, rest))
        if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            return (kind, (fix(rest[0]), rest[1]))
        return _fix_char(desc)

    store.register({own.get(k, k): (consts, [(f, fix(d)) for f, d in fields])
                    for k, (consts, fields) in raw.items()})


def register_message_definition(name: str, text: str) -> None:
    """Add a message type from its ``.msg`` text (``pkg/msg/Name``)."""
    from rosbags.typesys import get_types_from_msg

    _split_name(name, "msg")
    store = typestore()
    with _lock:
        types = get_types_from_msg(text, name)
        store.register({k: (c, [(f, _fix_char(d)) for f, d in fs])
                        for k, (c, fs) in types.items()})


def register_service_definition(name: str, text: str) -> None:
    """Add a service type from its ``.srv`` text (``pkg/srv/Name``)."""
    store = typestore()
    with _lock:
        _register_service(store, name, text)


_hash_cache: dict[str, str] = {}


def type_hash(name: str) -> str:
    """RIHS01 type hash of a message or service type (REP 2011)."""
    if name not in _hash_cache:
        store = typestore()
        if name not in store.fielddefs:
            raise LookupError(f"unknown type {name!r}")
        with _lock:
            _hash_cache[name] = store.hash_rihs01(name)
    return _hash_cache[name]


# ---------------------------------------------------------------------------------------
# Field validation, as rclpy's generated setters do it
# ---------------------------------------------------------------------------------------

_INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1), "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1), "uint64": (0, 2**64 - 1),
}
_FLOAT_LIMITS = {"float32": 3.402823466e38, "float64": 1.7976931348623157e308}
_TYPECODES = {"int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i",
              "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d"}
_DTYPES = {k: np.dtype(k) for k in _TYPECODES}
_IDL_NAMES = {"bool": "boolean", "byte": "octet", "float32": "float", "float64": "double",
              "string": "string", **{k: k for k in _INT_RANGES}}
_NUMERIC = set(_TYPECODES)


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
    elif base in _INT_RANGES:
        lo, hi = _INT_RANGES[base]

        def check(v: Any) -> Any:
            if not isinstance(v, int):
                raise _fail(field, "of type 'int'")
            if not lo <= v <= hi:
                raise _fail(field, f"an integer in [{lo}, {hi}]")
            return int(v)
    elif base in _FLOAT_LIMITS:
        limit = _FLOAT_LIMITS[base]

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


class _Field:
    """One field's description: how to default, check and convert it."""

    __slots__ = ("base", "bound", "check", "default", "idl", "kind", "length", "name",
                 "nested")

    def __init__(self, name: str, desc: Any) -> None:
        from rosbags.typesys.base import Nodetype

        self.name = name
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
        if self.kind == "msg":
            nested = self.nested
            return lambda: get_message(nested)()
        if self.kind == "prim":
            value = {"bool": False, "byte": b"\x00", "string": ""}.get(
                self.base, 0.0 if self.base in _FLOAT_LIMITS else 0)
            return lambda: value
        if self.kind == "array":
            n = self.length
            if self.nested is not None:
                nested = self.nested
                return lambda: [get_message(nested)() for _ in range(n)]
            if self.base in _NUMERIC:
                dtype = _DTYPES[self.base]
                return lambda: np.zeros(n, dtype=dtype)
            if self.base == "bool":
                return lambda: BoolList([False] * n)
            value = {"byte": b"\x00", "string": ""}[self.base]
            return lambda: [value] * n
        if self.base in _NUMERIC:
            code = _TYPECODES[self.base]
            return lambda: NumericSequence(code)
        if self.base == "bool":
            return BoolList
        return list

    def _validator(self) -> Callable[[Any], Any]:
        name = self.name
        if self.kind == "msg":
            nested = self.nested

            def check_msg(v: Any) -> Any:
                cls = get_message(nested)
                if not isinstance(v, cls):
                    raise _fail(name, f"a sub message of type '{cls.__name__}'")
                return v
            return check_msg
        if self.kind == "prim":
            return _scalar_check(name, self.base, self.bound)
        elem_check: Callable[[Any], Any]
        if self.nested is not None:
            nested = self.nested

            def elem_check(v: Any) -> Any:
                cls = get_message(nested)
                if not isinstance(v, cls):
                    raise _fail(name, f"a set or sequence of '{cls.__name__}' messages")
                return v
        else:
            elem_check = _scalar_check(name, self.base, self.bound)
        length, fixed = self.length, self.kind == "array"
        what = (f"a set or sequence with length {length}" if fixed else
                f"a set or sequence with length <= {length}" if length else
                "a set or sequence")

        if self.base in _NUMERIC and self.nested is None:
            if fixed:
                dtype = _DTYPES[self.base]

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
            code = _TYPECODES[self.base]
            is_float = self.base in _FLOAT_LIMITS
            elem_type = float if is_float else int
            lo, hi = _INT_RANGES.get(self.base, (0, 0))
            float32 = self.base == "float32"

            def check_seq(v: Any) -> Any:
                if isinstance(v, array.array):
                    if v.typecode != code:
                        raise _fail(name, f"an array.array of type code '{code}'")
                    if length and len(v) > length:
                        raise _fail(name, what)
                    return v if type(v) is NumericSequence else NumericSequence(code, v)
                if not _is_sequence(v):
                    raise _fail(name, f"{what} of '{_IDL_NAMES[self.base]}' values "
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


def _field_eq(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return a == b


class Message:
    """Base of the generated message classes (rclpy-like behaviour)."""

    __slots__ = ()
    __msgtype__: str = ""
    __msgfields__: tuple[_Field, ...] = ()
    __msgfieldnames__: frozenset[str] = frozenset()

    def __init__(self, **kwargs: Any) -> None:
        if kwargs and not self.__msgfieldnames__.issuperset(kwargs):
            bad = sorted(set(kwargs) - self.__msgfieldnames__)
            raise FieldValueError(
                f"Invalid arguments passed to constructor of {self.__msgtype__}: "
                f"{', '.join(bad)}")
        for f in self.__msgfields__:
            if f.name in kwargs:
                object.__setattr__(self, "_" + f.name, f.check(kwargs[f.name]))
            else:
                object.__setattr__(self, "_" + f.name, f.default())

    @classmethod
    def get_fields_and_field_types(cls) -> dict[str, str]:
        """Field name -> IDL type, as rclpy's classmethod of the same name."""
        return {f.name: f.idl for f in cls.__msgfields__}

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return False
        return all(_field_eq(getattr(self, "_" + f.name), getattr(other, "_" + f.name))
                   for f in self.__msgfields__)

    __hash__ = None  # type: ignore[assignment]  # mutable, like rclpy's messages

    def __repr__(self) -> str:
        pkg, kind, name = self.__msgtype__.split("/")
        args = ", ".join(f"{f.name}={getattr(self, '_' + f.name)!r}" for f in self.__msgfields__)
        return f"{pkg}.{kind}.{name}({args})"

    def __copy__(self) -> Message:
        new = type(self).__new__(type(self))
        for f in self.__msgfields__:
            object.__setattr__(new, "_" + f.name, getattr(self, "_" + f.name))
        return new


def _make_property(field: _Field) -> property:
    slot = "_" + field.name
    check = field.check
    store = object.__setattr__

    def setter(self: Any, value: Any) -> None:
        store(self, slot, check(value))

    # attrgetter: a C-level getter, since rosbags' codecs read every field through it
    return property(operator.attrgetter(slot), setter,
                    doc=f"Message field '{field.name}' ({field.idl}).")


_classes: dict[str, type[Message]] = {}
_services: dict[str, type] = {}


def _build_class(name: str) -> type[Message]:
    store = typestore()
    if name not in store.fielddefs:
        raise LookupError(f"unknown message type {name!r} (not in rosbags' Jazzy store; "
                          "register it with register_message_definition)")
    consts, fielddefs = store.fielddefs[name]
    fields = tuple(_Field(f, d) for f, d in fielddefs
                   if f != "structure_needs_at_least_one_member")
    namespace: dict[str, Any] = {
        "__slots__": tuple("_" + f.name for f in fields),
        "__msgtype__": name,
        "__msgfields__": fields,
        "__msgfieldnames__": frozenset(f.name for f in fields),
        "__doc__": f"Message class '{name.rsplit('/', 1)[1]}' ({name}).",
        "__module__": __name__,
    }
    for f in fields:
        namespace[f.name] = _make_property(f)
    for cname, ctype, cvalue in consts:
        namespace[cname] = bytes([cvalue]) if ctype == "byte" else cvalue
    if not fields:  # rosbags' codecs read (and write) this placeholder of empty types
        namespace["structure_needs_at_least_one_member"] = 0
    namespace["__init__"] = _make_init(fields)
    cls = type(name.rsplit("/", 1)[1], (Message,), namespace)
    cls.__qualname__ = cls.__name__
    return cls


def _make_init(fields: tuple[_Field, ...]) -> Callable[..., None]:
    """A generated ``__init__``: defaults assigned inline when no keyword is given."""
    env: dict[str, Any] = {"_base_init": Message.__init__}
    lines = ["def __init__(self, **kwargs):",
             "    if kwargs:",
             "        _base_init(self, **kwargs)",
             "        return"]
    for i, f in enumerate(fields):
        if f.kind == "prim":
            env[f"_v{i}"] = f.default()
            lines.append(f"    self._{f.name} = _v{i}")
        else:
            env[f"_d{i}"] = f.default
            lines.append(f"    self._{f.name} = _d{i}()")
    if not fields:
        lines.append("    pass")
    exec("\n".join(lines), env)  # generated from the type store's field names
    return env["__init__"]


def get_message(name: str) -> type[Message]:
    """The message class of ``pkg/msg/Name`` (also ``pkg/srv/Name_Request`` etc.)."""
    cls = _classes.get(name)
    if cls is None:
        with _lock:
            cls = _classes.get(name)
            if cls is None:
                cls = _build_class(name)
                _classes[name] = cls
    return cls


def get_service(name: str) -> type:
    """The service class of ``pkg/srv/Name``: ``.Request``, ``.Response``, ``.Event``."""
    srv = _services.get(name)
    if srv is None:
        _split_name(name, "srv")
        with _lock:
            srv = _services.get(name)
            if srv is None:
                if name not in typestore().fielddefs:
                    raise LookupError(f"unknown service type {name!r} (register it with "
                                      "register_service_definition)")
                base = name.rsplit("/", 1)[1]
                srv = type(base, (), {
                    "Request": get_message(f"{name}_Request"),
                    "Response": get_message(f"{name}_Response"),
                    "Event": get_message(f"{name}_Event"),
                    "__msgtype__": name,
                    "__doc__": f"Service class '{base}' ({name}).",
                    "__module__": __name__,
                })
                _services[name] = srv
    return srv


def is_message_class(cls: Any) -> bool:
    return isinstance(cls, type) and issubclass(cls, Message)


# ---------------------------------------------------------------------------------------
# CDR: rosbags' generated codecs, on our objects where possible (the reference/fallback)
# ---------------------------------------------------------------------------------------
#
# rosbags generates, per type, CDR functions that read fields by attribute and build
# objects with ``cls(*values)``. Our classes have the same attribute names, and numeric and
# bool sequences expose ``.view`` like numpy arrays, so for every type without ``byte``
# fields ("direct" types) rosbags' serialiser runs on our messages as they are, and its
# deserialiser builds our classes (its Msgdef's ``cls`` is replaced by a factory). Types with
# ``byte`` fields (rclpy's ``bytes`` of length 1, rosbags' ``int``) are converted to and
# from rosbags' dataclasses instead. Either way the bytes are rosbags' (see the tests).

_direct: dict[str, bool] = {}
_installed: set[str] = set()
_to_rb: dict[str, Callable[[Any], Any]] = {}
_from_rb: dict[str, Callable[[Any], Any]] = {}


def is_direct(name: str) -> bool:
    """True when rosbags' codecs can run on our objects of this type (no ``byte`` field)."""
    if name not in _direct:
        from rosbags.typesys.base import Nodetype

        _direct[name] = True  # provisional, for recursive types
        ok = True
        for _fname, desc in typestore().fielddefs[name][1]:
            kind, rest = desc
            if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                kind, rest = rest[0]
            if kind == Nodetype.NAME:
                ok = ok and is_direct(rest)
            elif rest[0] == "byte":
                ok = False
        _direct[name] = ok
    return _direct[name]


def _make_factory(cls: type[Message], fielddefs: list[tuple[str, Any]]) -> Callable[..., Any]:
    """``factory(*values)`` -> our message, from the values rosbags' deserialiser decodes."""
    env: dict[str, Any] = {"cls": cls, "np": np, "NumericSequence": NumericSequence,
                           "BoolList": BoolList}
    lines = ["def factory(*values):", "    msg = cls.__new__(cls)"]
    by_name = {f.name: f for f in cls.__msgfields__}
    for i, (fname, _desc) in enumerate(fielddefs):
        f = by_name.get(fname)
        if f is None:
            continue  # structure_needs_at_least_one_member
        v = f"values[{i}]"
        if f.nested is not None or f.kind == "prim" or f.base == "string":
            expr = v if f.kind != "array" or f.nested is None else f"list({v})"
        elif f.base in _NUMERIC:
            if f.kind == "array":
                expr = f"np.array({v})"
            else:
                env[f"_c{i}"] = _TYPECODES[f.base]
                lines.append(f"    a{i} = NumericSequence(_c{i})")
                lines.append(f"    a{i}.frombytes({v}.view(np.uint8))")
                expr = f"a{i}"
        elif f.base == "bool":
            expr = f"BoolList({v}.tolist())"
        else:  # pragma: no cover - byte types are never direct
            raise TypeError(f"field {fname} of {cls.__msgtype__} cannot be decoded directly")
        lines.append(f"    msg._{f.name} = {expr}")
    lines.append("    return msg")
    exec("\n".join(lines), env)  # generated from the type store's field names
    return env["factory"]


def _install(name: str) -> None:
    """Make rosbags' codecs of a direct type produce our class (once per type)."""
    if name in _installed:
        return
    import dataclasses

    with _lock:
        if name in _installed:
            return
        cls = get_message(name)
        store = typestore()
        for f in cls.__msgfields__:  # nested types first: their factories must be in place
            if f.nested is not None:
                _install(f.nested)
        if is_direct(name):
            msgdef = store.get_msgdef(name)
            store.cache[name] = dataclasses.replace(
                msgdef, cls=_make_factory(cls, store.fielddefs[name][1]))
        else:
            _converter_to(name)
            _converter_from(name)
        _installed.add(name)


def _converter_to(name: str) -> Callable[[Any], Any]:
    fn = _to_rb.get(name)
    if fn is not None:
        return fn
    with _lock:
        cls = get_message(name)
        rb_cls = typestore().types[name]
        parts = [(f.name, _to_part(f)) for f in cls.__msgfields__]
        needs_dummy = "structure_needs_at_least_one_member" in rb_cls.__dataclass_fields__

        def convert(msg: Any) -> Any:
            kwargs = {n: conv(getattr(msg, "_" + n)) for n, conv in parts}
            if needs_dummy:
                kwargs["structure_needs_at_least_one_member"] = 0
            return rb_cls(**kwargs)

        _to_rb[name] = convert
        return convert


def _to_part(f: _Field) -> Callable[[Any], Any]:
    if f.nested is not None:
        nested = f.nested
        if is_direct(nested):  # rosbags serialises our object as it is
            return (lambda v: v) if f.kind == "msg" else list
        if f.kind == "msg":
            return lambda v: _converter_to(nested)(v)
        return lambda v: [_converter_to(nested)(x) for x in v]
    if f.kind == "prim":
        if f.base == "byte":  # rosbags holds a byte as a signed int8
            return lambda v: int.from_bytes(v, "little", signed=True)
        return lambda v: v
    if f.base in _NUMERIC:
        dtype = _DTYPES[f.base]
        if f.kind == "array":
            return lambda v: np.ascontiguousarray(v, dtype=dtype)
        return lambda v: np.frombuffer(v, dtype=dtype) if len(v) else np.empty(0, dtype)
    if f.base == "bool":
        return lambda v: np.array(v, dtype=bool)
    if f.base == "byte":
        return lambda v: np.frombuffer(b"".join(v), dtype=np.uint8)
    return list


def _converter_from(name: str) -> Callable[[Any], Any]:
    fn = _from_rb.get(name)
    if fn is not None:
        return fn
    with _lock:
        cls = get_message(name)
        parts = [("_" + f.name, f.name, _from_part(f)) for f in cls.__msgfields__]
        setattr_ = object.__setattr__

        def convert(rb: Any) -> Any:
            msg = cls.__new__(cls)
            for slot, fname, conv in parts:
                setattr_(msg, slot, conv(getattr(rb, fname)))
            return msg

        _from_rb[name] = convert
        return convert


def _from_part(f: _Field) -> Callable[[Any], Any]:
    if f.nested is not None:
        nested = f.nested
        if is_direct(nested):  # rosbags already built our object
            return (lambda v: v) if f.kind == "msg" else list
        if f.kind == "msg":
            return lambda v: _converter_from(nested)(v)
        return lambda v: [_converter_from(nested)(x) for x in v]
    if f.kind == "prim":
        if f.base == "byte":
            return lambda v: bytes([v & 0xFF])
        if f.base in _FLOAT_LIMITS:
            return float
        if f.base == "bool":
            return bool
        if f.base in _INT_RANGES:
            return int
        return str
    if f.base in _NUMERIC:
        dtype = _DTYPES[f.base]
        if f.kind == "array":
            return lambda v: np.array(v, dtype=dtype)
        code = _TYPECODES[f.base]

        def to_array(v: Any) -> NumericSequence:
            out = NumericSequence(code)
            out.frombytes(np.ascontiguousarray(v, dtype=dtype).tobytes())
            return out
        return to_array
    if f.base == "bool":
        return lambda v: BoolList(bool(x) for x in v)
    if f.base == "byte":
        return lambda v: [bytes([b]) for b in np.asarray(v).view(np.uint8).tobytes()]
    return list


_ENCAPSULATION_LE = b"\x00\x01"
_codecs: dict[str, tuple[Callable[[Any], bytes], Callable[[bytes], Any]] | None] = {}


def _codec(name: str) -> tuple[Callable[[Any], bytes], Callable[[bytes], Any]] | None:
    """The generated codecs of a type (:mod:`.cdr`), None if it needs rosbags' own."""
    try:
        return _codecs[name]
    except KeyError:
        pass
    from . import cdr

    with _lock:
        if name not in _codecs:
            _install(name)
            try:
                enc, dec, _src = cdr.codecs(name, typestore(), get_message, NumericSequence,
                                            BoolList)
                _codecs[name] = (enc, dec)
            except NotImplementedError:
                _codecs[name] = None
        return _codecs[name]


def serialize(msg: Message) -> bytes:
    """CDR (little endian, with the 4-byte encapsulation header) of a message.

    Generated code (:mod:`.cdr`), byte-identical to ``Typestore.serialize_cdr``
    (:func:`serialize_rosbags`), which it falls back to for field kinds it does not handle.
    """
    codec = _codecs.get(msg.__msgtype__) or _codec(msg.__msgtype__)
    if codec is None:
        return serialize_rosbags(msg)
    return codec[0](msg)


def deserialize(cls: type[Message], data: bytes | bytearray | memoryview) -> Message:
    """Message of class ``cls`` from CDR bytes; raises ``ValueError`` on malformed data.

    Accepts what ``Typestore.deserialize_cdr`` (:func:`deserialize_rosbags`) accepts;
    big-endian payloads go through rosbags.
    """
    name = cls.__msgtype__
    codec = _codecs.get(name) or _codec(name)
    if type(data) is not bytes:
        data = bytes(data)
    if codec is None or not data.startswith(_ENCAPSULATION_LE):
        return deserialize_rosbags(cls, data)
    try:
        return codec[1](data)
    except (struct.error, ValueError) as exc:
        from .cdr import CdrError

        raise CdrError(f"could not deserialize {name!r}: {exc}") from exc


def serialize_rosbags(msg: Message) -> bytes:
    """``Typestore.serialize_cdr`` of a message: rosbags' own serialiser (the reference)."""
    name = msg.__msgtype__
    _install(name)
    obj = msg if _direct[name] else _to_rb[name](msg)
    return bytes(typestore().serialize_cdr(obj, name, little_endian=True))


def deserialize_rosbags(cls: type[Message], data: bytes | memoryview) -> Message:
    """``Typestore.deserialize_cdr`` into our class: rosbags' own deserialiser."""
    name = cls.__msgtype__
    _install(name)
    obj = typestore().deserialize_cdr(data, name)
    return obj if _direct[name] else _from_rb[name](obj)


def prepare(cls: type[Message]) -> None:
    """Set up the codecs of ``cls`` now rather than on the first message."""
    _codec(cls.__msgtype__)
