"""CDR of the runtime's message classes: the generated codecs, rosbags' as the reference.

:func:`serialize` and :func:`deserialize` use the codecs :mod:`.cdr` generates per type,
byte-identical to rosbags' ``Typestore.serialize_cdr`` / ``deserialize_cdr``, which stay
here as the reference and the fallback (:func:`serialize_rosbags`,
:func:`deserialize_rosbags`) for big-endian payloads and field kinds :mod:`.cdr` does not
handle.

rosbags generates, per type, CDR functions that read fields by attribute and build
objects with ``cls(*values)``. Our classes have the same attribute names, and numeric and
bool sequences expose ``.view`` like numpy arrays, so for every type without ``byte``
fields ("direct" types) rosbags' serialiser runs on our messages as they are, and its
deserialiser builds our classes (its ``Msgdef.cls`` is replaced by a factory). Types with
``byte`` fields (rclpy's ``bytes`` of length 1, rosbags' ``int``) are converted to and
from rosbags' dataclasses instead. The factories live in a codec store of this module's
own, which shares the definitions of :func:`node_runtime.typestore.typestore` but not its
codec cache, so the shared store keeps decoding into rosbags' dataclasses for the bag code.
"""

from __future__ import annotations

import dataclasses
import struct
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..typestore import typestore
from .fields import (
    DTYPES,
    FLOAT_LIMITS,
    INT_RANGES,
    NUMERIC,
    TYPECODES,
    BoolList,
    Field,
    NumericSequence,
)
from .messages import Message, get_message

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "deserialize",
    "deserialize_rosbags",
    "is_direct",
    "prepare",
    "serialize",
    "serialize_rosbags",
]

_ENCAPSULATION_LE = b"\x00\x01"

_lock = threading.RLock()
_store: Typestore | None = None
_direct: dict[str, bool] = {}
_installed: set[str] = set()
_to_rb: dict[str, Callable[[Any], Any]] = {}
_from_rb: dict[str, Callable[[Any], Any]] = {}
_codecs: dict[str, tuple[Callable[[Any], bytes], Callable[[bytes], Any]] | None] = {}


def _codec_store() -> Typestore:
    """rosbags' codecs for our classes: the shared definitions, a codec cache of our own."""
    global _store
    with _lock:
        if _store is None:
            from rosbags.typesys.store import Typestore

            shared = typestore()
            store = Typestore(max_sequence_length=shared.max_sequence_length)
            store.fielddefs = shared.fielddefs  # the same dicts: registrations show here
            store.types = shared.types
            _store = store
        return _store


def is_direct(name: str) -> bool:
    """True when rosbags' codecs can run on our objects of this type (no ``byte`` field)."""
    if name not in _direct:
        from rosbags.typesys.base import Nodetype

        _direct[name] = True  # provisional, for recursive types
        ok = True
        fields: list[tuple[str, Any]] = typestore().fielddefs[name][1]
        for _fname, desc in fields:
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
        elif f.base in NUMERIC:
            if f.kind == "array":
                expr = f"np.array({v})"
            else:
                env[f"_c{i}"] = TYPECODES[f.base]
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
    factory: Callable[..., Any] = env["factory"]
    return factory


def _install(name: str) -> None:
    """Make rosbags' codecs of a direct type produce our class (once per type)."""
    if name in _installed:
        return
    with _lock:
        if name in _installed:
            return
        cls = get_message(name)
        store = _codec_store()
        for f in cls.__msgfields__:  # nested types first: their factories must be in place
            if f.nested is not None:
                _install(f.nested)
        if is_direct(name):
            msgdef = store.get_msgdef(name)
            factory: Any = _make_factory(cls, store.fielddefs[name][1])
            store.cache[name] = dataclasses.replace(msgdef, cls=factory)
        else:
            _converter_to(name)
            _converter_from(name)
        _installed.add(name)


def _converter(cache: dict[str, Callable[[Any], Any]], name: str,
               build: Callable[[type[Message]], Callable[[Any], Any]]) -> Callable[[Any], Any]:
    """The converter of type ``name`` in ``cache``, built (once) from its message class."""
    fn = cache.get(name)
    if fn is None:
        with _lock:
            fn = cache.get(name)
            if fn is None:
                fn = cache[name] = build(get_message(name))
    return fn


def _converter_to(name: str) -> Callable[[Any], Any]:
    """Our message -> rosbags' dataclass of type ``name``."""
    return _converter(_to_rb, name, _build_converter_to)


def _build_converter_to(cls: type[Message]) -> Callable[[Any], Any]:
    rb_cls: Any = typestore().types[cls.__msgtype__]  # a rosbags dataclass
    parts = [(f.name, _to_part(f)) for f in cls.__msgfields__]
    needs_dummy = "structure_needs_at_least_one_member" in rb_cls.__dataclass_fields__

    def convert(msg: Any) -> Any:
        kwargs = {n: conv(getattr(msg, "_" + n)) for n, conv in parts}
        if needs_dummy:
            kwargs["structure_needs_at_least_one_member"] = 0
        return rb_cls(**kwargs)
    return convert


def _to_part(f: Field) -> Callable[[Any], Any]:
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
    if f.base in NUMERIC:
        dtype = DTYPES[f.base]
        if f.kind == "array":
            return lambda v: np.ascontiguousarray(v, dtype=dtype)
        return lambda v: np.frombuffer(v, dtype=dtype) if len(v) else np.empty(0, dtype)
    if f.base == "bool":
        return lambda v: np.array(v, dtype=bool)
    if f.base == "byte":
        return lambda v: np.frombuffer(b"".join(v), dtype=np.uint8)
    return list


def _converter_from(name: str) -> Callable[[Any], Any]:
    """rosbags' dataclass -> our message of type ``name``."""
    return _converter(_from_rb, name, _build_converter_from)


def _build_converter_from(cls: type[Message]) -> Callable[[Any], Any]:
    parts = [("_" + f.name, f.name, _from_part(f)) for f in cls.__msgfields__]
    setattr_ = object.__setattr__

    def convert(rb: Any) -> Any:
        msg = cls.__new__(cls)
        for slot, fname, conv in parts:
            setattr_(msg, slot, conv(getattr(rb, fname)))
        return msg
    return convert


def _from_part(f: Field) -> Callable[[Any], Any]:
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
        if f.base in FLOAT_LIMITS:
            return float
        if f.base == "bool":
            return bool
        if f.base in INT_RANGES:
            return int
        return str
    if f.base in NUMERIC:
        dtype = DTYPES[f.base]
        if f.kind == "array":
            return lambda v: np.array(v, dtype=dtype)
        code = TYPECODES[f.base]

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
        msg: Message = codec[1](data)
    except (struct.error, ValueError) as exc:
        from .cdr import CdrError

        raise CdrError(f"could not deserialize {name!r}: {exc}") from exc
    return msg


def serialize_rosbags(msg: Message) -> bytes:
    """``Typestore.serialize_cdr`` of a message: rosbags' own serialiser (the reference)."""
    name = msg.__msgtype__
    _install(name)
    obj = msg if _direct[name] else _to_rb[name](msg)
    return bytes(_codec_store().serialize_cdr(obj, name, little_endian=True))


def deserialize_rosbags(cls: type[Message], data: bytes | memoryview) -> Message:
    """``Typestore.deserialize_cdr`` into our class: rosbags' own deserialiser."""
    name = cls.__msgtype__
    _install(name)
    obj = _codec_store().deserialize_cdr(data, name)
    return cast(Message, obj if _direct[name] else _from_rb[name](obj))


def prepare(cls: type[Message]) -> None:
    """Set up the codecs of ``cls`` now rather than on the first message."""
    _codec(cls.__msgtype__)
