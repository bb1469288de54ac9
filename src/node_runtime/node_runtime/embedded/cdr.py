"""CDR codecs generated, per type, for the runtime's message classes.

From the type store's field definitions (``Typestore.fielddefs``) this module writes, once
per type, a pair of Python functions specialised to our classes (:mod:`.messages`):
nested messages inlined, each run of consecutive fixed-size fields packed or unpacked by
one ``struct.Struct``, numeric sequences copied as ``array.array`` bytes, no numpy on the
way. (rosbags' general codecs, with a size pre-pass, one call per nested message and numpy
for every sequence, stay as the reference: :mod:`.serialization`.)

The encoding is plain CDR (XCDR1) little endian, as rosbags writes it: a 4-byte
encapsulation header ``00 01 00 00``; every primitive aligned to its size (at most 8),
counted from the end of the header; strings and sequence counts aligned to 4; strings as
uint32 length including the terminating NUL, the UTF-8 bytes, NUL; the padding before the
first element of a sequence written only when the sequence is not empty. Decoding accepts
what ``Typestore.deserialize_cdr`` accepts and refuses what it refuses (string lengths and
terminators, sequence counts that cannot fit, at most 3 trailing bytes), raising
:class:`CdrError`. Both directions are checked byte for byte against rosbags for every
type of the store (``test/integration/node_runtime/test_cdr.py``).

Big-endian payloads, and types with field kinds not handled here, go through rosbags
(:mod:`.serialization` falls back to it; :func:`codecs` raises ``NotImplementedError``).
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["CdrError", "codecs", "source"]

HEADER_LE = b"\x00\x01\x00\x00"

_SIZES = {"bool": 1, "byte": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
          "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
_CODES = {"bool": "?", "byte": "B", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
          "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f",
          "float64": "d"}
_TYPECODES = {"int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i",
              "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d"}
_U32 = struct.Struct("<I")
_BYTE = tuple(bytes((i,)) for i in range(256))  # int -> rclpy's ``byte`` value


class CdrError(ValueError):
    """A payload that is not valid CDR of the expected type."""


def _bad_string(pos: int, length: int) -> CdrError:
    return CdrError(f"invalid string (length {length}) at offset {pos - 4}")


def _bad_sequence(pos: int, count: int) -> CdrError:
    return CdrError(f"invalid sequence length {count} at offset {pos - 4}")


def _bad_length(field: str, length: int, expected: int) -> CdrError:
    return CdrError(f"field {field!r} has {length} elements, the array type {expected}")


class _Known:
    """What is known at generation time about the write/read position: ``pos % mod``."""

    __slots__ = ("mod", "res")

    def __init__(self, res: int = 0, mod: int = 1) -> None:
        self.res, self.mod = res % mod, mod

    def advance(self, nbytes: int) -> None:
        self.res = (self.res + nbytes) % self.mod

    def aligned(self, align: int) -> None:
        """After padding to ``align`` (what is known is at least that)."""
        if self.mod >= align:
            self.res = (self.res + (-self.res) % align) % self.mod
        else:
            self.res, self.mod = 0, align


class _Generator:
    """Writes the source of one type's encoder and decoder (and of the per-type helpers for
    message elements of sequences and arrays, each generated once)."""

    def __init__(self, store: Typestore, classes: Callable[[str], type], numeric_sequence: type,
                 bool_list: type) -> None:
        self.store = store
        self.classes = classes
        self.classes_numeric = numeric_sequence
        self.classes_bool = bool_list
        self.env: dict[str, Any] = {"_U32": _U32, "_BYTE": _BYTE, "_np": np,
                                    "_bad_string": _bad_string, "_bad_sequence": _bad_sequence,
                                    "_bad_length": _bad_length, "_new": object.__new__}
        self.functions: list[str] = []
        self.helpers: dict[tuple[str, str], str] = {}
        self.shared: dict[tuple[str, Any], str] = {}
        self.names = 0

    # -- helpers ------------------------------------------------------------------------
    def const(self, prefix: str, value: Any) -> str:
        key = (prefix, value) if isinstance(value, (tuple, type)) else None
        if key is not None and key in self.shared:
            return self.shared[key]
        self.names += 1
        name = f"_{prefix}{self.names}"
        self.env[name] = value
        if key is not None:
            self.shared[key] = name
        return name

    def var(self, prefix: str) -> str:
        self.names += 1
        return f"{prefix}{self.names}"

    def fields(self, type_name: str) -> list[tuple[str, Any]]:
        try:
            return self.store.fielddefs[type_name][1]
        except KeyError:
            raise LookupError(f"unknown type {type_name!r}") from None

    def flatten(self, type_name: str, path: str, ops: list[tuple], objs: list | None) -> None:
        """Ops for every field of ``type_name`` at attribute path ``path``, nested messages
        inlined; ``objs`` collects (variable, class name, parent path) for the decoder."""
        from rosbags.typesys.base import Nodetype

        for fname, (kind, rest) in self.fields(type_name):
            if fname == "structure_needs_at_least_one_member":
                ops.append(("pad_member", None))
                continue
            target = f"{path}._{fname}"
            if kind == Nodetype.NAME:
                if objs is not None:
                    var = self.var("o")
                    objs.append((var, rest, target))
                    target = var
                self.flatten(rest, target, ops, objs)
            elif kind == Nodetype.BASE:
                base = rest[0]
                if base == "string":
                    ops.append(("string", target))
                elif base in _SIZES:
                    ops.append(("scalar", target, base))
                else:
                    raise NotImplementedError(f"field {fname} of {type_name}: type {base}")
            elif kind in (Nodetype.SEQUENCE, Nodetype.ARRAY):
                (sub_kind, sub_rest), length = rest
                if sub_kind == Nodetype.NAME:
                    elem = ("msg", sub_rest)
                elif sub_rest[0] == "string" or sub_rest[0] in _SIZES:
                    elem = ("base", sub_rest[0])
                else:
                    raise NotImplementedError(f"field {fname} of {type_name}: {sub_rest[0]}")
                if kind == Nodetype.SEQUENCE:
                    ops.append(("seq", target, elem))
                else:
                    ops.append(("array", target, elem, length, fname))
            else:  # pragma: no cover - rosbags has no other node types in fielddefs
                raise NotImplementedError(f"field {fname} of {type_name}: node type {kind}")

    @staticmethod
    def runs(ops: list[tuple]) -> list[tuple]:
        """Group consecutive fixed-size scalars into ('run', [(target, base)...])."""
        out: list[tuple] = []
        for op in ops:
            if op[0] in ("scalar", "pad_member"):
                item = (op[1], op[2]) if op[0] == "scalar" else (None, "uint8")
                if out and out[-1][0] == "run":
                    out[-1][1].append(item)
                else:
                    out.append(("run", [item]))
            else:
                out.append(op)
        return out

    @staticmethod
    def layout(items: list[tuple[str | None, str]], start: int) -> struct.Struct:
        fmt, pos = "<", start
        for _target, base in items:
            size = _SIZES[base]
            pad = (-pos) % size
            fmt += "x" * pad + _CODES[base]
            pos += pad + size
        return struct.Struct(fmt)

    def run_struct(self, items: list[tuple[str | None, str]], known: _Known) -> tuple[str, str]:
        """(code selecting the Struct, name of the Struct or the variable holding it)."""
        align = max(_SIZES[base] for _t, base in items)
        if known.mod >= align:
            layout = self.layout(items, known.res)
            known.advance(layout.size)
            return "", self.const("S", layout)
        table = tuple(self.layout(items, start) for start in range(8))
        known.res, known.mod = 0, min(_SIZES[items[-1][1]], 8)
        return self.const("T", table), ""

    # -- encoder ------------------------------------------------------------------------
    def pad_enc(self, lines: list[str], ind: str, align: int, known: _Known) -> None:
        if align == 1:
            return
        if known.mod >= align:
            n = (-known.res) % align
            if n:
                lines.append(f"{ind}out += {bytes(n)!r}")
        else:
            table = self.const("P", tuple(bytes((-p) % align) for p in range(align)))
            # the body starts after the 4-byte header: body offset = len(out) - 4
            lines.append(f"{ind}out += {table}[(len(out) - 4) & {align - 1}]")
        known.aligned(align)

    def encode_ops(self, ops: list[tuple], lines: list[str], ind: str, known: _Known) -> None:
        for op in self.runs(ops):
            kind = op[0]
            if kind == "run":
                items = op[1]
                table, name = self.run_struct(items, known)
                values = ", ".join((f"{t}[0]" if b == "byte" else t) if t is not None else "0"
                                   for t, b in items)
                if table:
                    lines.append(f"{ind}out += {table}[(len(out) - 4) & 7].pack({values})")
                else:
                    lines.append(f"{ind}out += {name}.pack({values})")
            elif kind == "string":
                self.encode_string(op[1], lines, ind, known)
            elif kind == "seq":
                _, target, elem = op
                v = self.var("v")
                self.pad_enc(lines, ind, 4, known)
                lines.append(f"{ind}{v} = {target}")
                lines.append(f"{ind}out += _U32.pack(len({v}))")
                known.advance(4)
                self.encode_elements(v, elem, lines, ind, known, sequence=True)
            else:  # array
                _, target, elem, length, fname = op
                v = self.var("v")
                lines.append(f"{ind}{v} = {target}")
                if not (elem[0] == "base" and elem[1] in _TYPECODES):  # numpy: fixed size
                    lines.append(f"{ind}if len({v}) != {length}:")
                    lines.append(f"{ind}    raise _bad_length({fname!r}, len({v}), {length})")
                self.encode_elements(v, elem, lines, ind, known, sequence=False,
                                     length=length, field=fname)

    def encode_string(self, target: str, lines: list[str], ind: str, known: _Known) -> None:
        self.pad_enc(lines, ind, 4, known)
        s = self.var("s")
        lines.append(f"{ind}{s} = {target}.encode()")
        lines.append(f"{ind}out += _U32.pack(len({s}) + 1)")
        lines.append(f"{ind}out += {s}")
        lines.append(f'{ind}out += b"\\x00"')
        known.res, known.mod = 0, 1

    def encode_elements(self, v: str, elem: tuple[str, str], lines: list[str], ind: str,
                        known: _Known, *, sequence: bool, length: int = 0,
                        field: str = "") -> None:
        kind, name = elem
        if kind == "msg":
            helper = self.helper("enc", name)
            x = self.var("x")
            lines.append(f"{ind}for {x} in {v}:")
            lines.append(f"{ind}    {helper}({x}, out)")
            known.res, known.mod = 0, 1
        elif name == "string":
            x = self.var("x")
            lines.append(f"{ind}for {x} in {v}:")
            inner = _Known()
            self.encode_string(x, lines, ind + "    ", inner)
            known.res, known.mod = 0, 1
        else:
            size = _SIZES[name]
            data = (f"{v}.tobytes()" if name in _TYPECODES else
                    f"bytes({v})" if name == "bool" else f'b"".join({v})')
            if sequence and size > 1:
                lines.append(f"{ind}if {v}:")
                inner = _Known(known.res, known.mod)
                self.pad_enc(lines, ind + "    ", size, inner)
                lines.append(f"{ind}    out += {data}")
                known.res, known.mod = 0, min(size, 4)
            else:
                self.pad_enc(lines, ind, size, known)
                if name == "byte" and not sequence:
                    joined = self.var("j")
                    lines.append(f"{ind}{joined} = {data}")
                    lines.append(f"{ind}if len({joined}) != {length}:")
                    lines.append(f"{ind}    raise _bad_length({field!r}, len({joined}), {length})")
                    data = joined
                lines.append(f"{ind}out += {data}")
                if sequence:
                    known.res, known.mod = 0, size
                else:
                    known.advance(length * size)

    # -- decoder ------------------------------------------------------------------------
    def pad_dec(self, lines: list[str], ind: str, align: int, known: _Known) -> None:
        if align == 1:
            return
        if known.mod >= align:
            n = (-known.res) % align
            if n:
                lines.append(f"{ind}pos += {n}")
        else:
            table = self.const("Q", tuple((-p) % align for p in range(align)))
            lines.append(f"{ind}pos += {table}[(pos - 4) & {align - 1}]")
        known.aligned(align)

    def decode_ops(self, ops: list[tuple], lines: list[str], ind: str, known: _Known) -> None:
        for op in self.runs(ops):
            kind = op[0]
            if kind == "run":
                items = op[1]
                table, name = self.run_struct(items, known)
                if table:
                    name = self.var("t")
                    lines.append(f"{ind}{name} = {table}[(pos - 4) & 7]")
                temps = [self.var("u") for _ in items]
                lines.append(f"{ind}{', '.join(temps)}, = {name}.unpack_from(b, pos)")
                lines.append(f"{ind}pos += {name}.size")
                for tmp, (target, base) in zip(temps, items, strict=True):
                    if target is not None:
                        value = f"_BYTE[{tmp}]" if base == "byte" else tmp
                        lines.append(f"{ind}{target} = {value}")
            elif kind == "string":
                self.decode_string(op[1], lines, ind, known)
            elif kind == "seq":
                _, target, elem = op
                self.pad_dec(lines, ind, 4, known)
                k = self.var("k")
                lines.append(f"{ind}{k}, = _U32.unpack_from(b, pos)")
                lines.append(f"{ind}pos += 4")
                known.advance(4)
                self.decode_elements(target, k, elem, lines, ind, known, sequence=True)
            else:
                _, target, elem, length, _fname = op
                self.decode_elements(target, str(length), elem, lines, ind, known,
                                     sequence=False)

    def decode_string(self, target: str, lines: list[str], ind: str, known: _Known) -> None:
        self.pad_dec(lines, ind, 4, known)
        k, e = self.var("k"), self.var("e")
        lines.append(f"{ind}{k}, = _U32.unpack_from(b, pos)")
        lines.append(f"{ind}{e} = pos + 4 + {k}")
        lines.append(f"{ind}if {k} < 1 or {e} > n or b[{e} - 1]:")
        lines.append(f"{ind}    raise _bad_string(pos, {k})")
        lines.append(f"{ind}{target} = b[pos + 4:{e} - 1].decode()")
        lines.append(f"{ind}pos = {e}")
        known.res, known.mod = 0, 1

    def decode_elements(self, target: str, count: str, elem: tuple[str, str], lines: list[str],
                        ind: str, known: _Known, *, sequence: bool) -> None:
        kind, name = elem
        if kind == "msg" or name == "string":
            v, i = self.var("v"), self.var("i")
            if sequence:  # rosbags' check: every element needs at least 1 (string: 5) bytes
                minimum = 5 if name == "string" else 1
                lines.append(f"{ind}if pos + {count} * {minimum} > n:")
                lines.append(f"{ind}    raise _bad_sequence(pos, {count})")
            lines.append(f"{ind}{v} = []")
            lines.append(f"{ind}for {i} in range({count}):")
            if kind == "msg":
                helper = self.helper("dec", name)
                x = self.var("x")
                lines.append(f"{ind}    {x}, pos = {helper}(b, pos, n)")
                lines.append(f"{ind}    {v}.append({x})")
            else:
                x = self.var("x")
                self.decode_string(x, lines, ind + "    ", _Known())
                lines.append(f"{ind}    {v}.append({x})")
            lines.append(f"{ind}{target} = {v}")
            known.res, known.mod = 0, 1
            return
        size = _SIZES[name]
        e = self.var("e")
        chunk = f"b[pos:{e}]"
        if name in _TYPECODES:
            if sequence:
                make = (f"{self.const('A', self.classes_numeric)}({_TYPECODES[name]!r})")
                v = self.var("v")
                lines.append(f"{ind}{v} = {make}")
            else:
                dtype = self.const("D", np.dtype(name).newbyteorder("<"))
        if sequence:
            lines.append(f"{ind}if {count}:")
            body = ind + "    "
            inner = _Known(known.res, known.mod)
            self.pad_dec(lines, body, size, inner)
        else:
            body = ind
            self.pad_dec(lines, body, size, known)
        lines.append(f"{body}{e} = pos + {count} * {size}")
        lines.append(f"{body}if {e} > n:")
        lines.append(f"{body}    raise _bad_sequence(pos, {count})")
        if name in _TYPECODES:
            if sequence:
                lines.append(f"{body}{v}.frombytes({chunk})")
                value = v
            else:
                value = f"_np.frombuffer(b, {dtype}, {count}, pos).astype({dtype})"
        elif name == "bool":
            value = f"{self.const('L', self.classes_bool)}([x != 0 for x in {chunk}])"
        else:
            value = f"[_BYTE[x] for x in {chunk}]"
        if sequence and name in _TYPECODES:
            lines.append(f"{body}pos = {e}")
            lines.append(f"{ind}{target} = {v}")
        else:
            lines.append(f"{body}{target} = {value}")
            lines.append(f"{body}pos = {e}")
            if sequence:
                lines.append(f"{ind}else:")
                empty = "[]" if name == "byte" else f"{self.const('L', self.classes_bool)}()"
                lines.append(f"{ind}    {target} = {empty}")
        if sequence:
            known.res, known.mod = 0, min(size, 4)
        else:
            known.advance(int(count) * size)

    # -- functions ----------------------------------------------------------------------
    def helper(self, direction: str, type_name: str) -> str:
        """The per-type function for elements of sequences/arrays (generated once)."""
        key = (direction, type_name)
        if key not in self.helpers:
            name = self.const("h", None)
            self.helpers[key] = name
            ops: list[tuple] = []
            lines: list[str]
            if direction == "enc":
                self.flatten(type_name, "m", ops, None)
                lines = [f"def {name}(m, out):"]
                self.encode_ops(ops, lines, "    ", _Known())
                if len(lines) == 1:
                    lines.append("    pass")
            else:
                objs: list[tuple[str, str, str]] = []
                self.flatten(type_name, "m", ops, objs)
                lines = [f"def {name}(b, pos, n):",
                         f"    m = _new({self.const('C', self.classes(type_name))})"]
                lines += self.prologue(objs)
                self.decode_ops(ops, lines, "    ", _Known())
                lines.append("    return m, pos")
            self.functions.append("\n".join(lines))
        return self.helpers[key]

    def prologue(self, objs: list[tuple[str, str, str]]) -> list[str]:
        return [f"    {var} = _new({self.const('C', self.classes(cls))}); {parent} = {var}"
                for var, cls, parent in objs]

    def top(self, type_name: str) -> tuple[str, str]:
        ops: list[tuple] = []
        self.flatten(type_name, "m", ops, None)
        enc = ["def encode(m):", f"    out = bytearray({HEADER_LE!r})"]
        self.encode_ops(ops, enc, "    ", _Known(0, 8))
        enc.append("    return bytes(out)")
        ops = []
        objs: list[tuple[str, str, str]] = []
        self.flatten(type_name, "m", ops, objs)
        dec = ["def decode_le(b):", "    n = len(b)", "    pos = 4",
               f"    m = _new({self.const('C', self.classes(type_name))})"]
        dec += self.prologue(objs)
        self.decode_ops(ops, dec, "    ", _Known(0, 8))
        # rosbags: at most 3 bytes of padding may follow the message
        dec += ["    if pos + 3 < n:",
                "        raise CdrError(f'{n - pos} bytes left after the message')",
                "    return m"]
        return "\n".join(enc), "\n".join(dec)


def codecs(type_name: str, store: Typestore, classes: Callable[[str], type],
           numeric_sequence: type, bool_list: type) -> tuple[Callable[[Any], bytes],
                                                             Callable[[Any], Any], str]:
    """(encode(msg) -> bytes, decode_le(bytes) -> msg, source) for ``type_name``.

    ``decode_le`` takes the whole payload as ``bytes``, header included, known to be little
    endian;
    it raises :class:`CdrError`, ``struct.error`` or ``UnicodeDecodeError`` on bad data.
    Raises ``NotImplementedError`` for field kinds not handled (use rosbags then).
    """
    if sys.byteorder != "little":  # array.array and numpy write native order
        raise NotImplementedError("generated CDR codecs need a little-endian host")
    gen = _Generator(store, classes, numeric_sequence, bool_list)
    enc, dec = gen.top(type_name)
    text = "\n\n".join([*gen.functions, enc, dec])
    env = dict(gen.env, CdrError=CdrError)
    exec(compile(text, f"<cdr {type_name}>", "exec"), env)  # source from the type store
    return env["encode"], env["decode_le"], text


def source(type_name: str, store: Typestore, classes: Callable[[str], type],
           numeric_sequence: type, bool_list: type) -> str:
    """The generated Python source of ``type_name``'s codecs (for reading and debugging)."""
    return codecs(type_name, store, classes, numeric_sequence, bool_list)[2]
