"""Deep copies of messages, generated per type: what intra-process delivery hands over.

rclpy has no intra-process path: every subscriber gets a message of its own, decoded from
the publisher's bytes, so nothing the publisher (or another subscriber) does to its object
afterwards shows. :func:`copy_message` gives the same isolation without the CDR round
trip: a new object of the same class whose mutable parts are new too -- numeric sequences
(``array.array``) and fixed numeric arrays (numpy) copied, lists rebuilt, nested messages
copied recursively -- while immutable values (numbers, strings, ``bytes``) are shared.
The copy function of each type is generated once from its fields (:mod:`.fields`), like
the codecs of :mod:`.cdr`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from .fields import NUMERIC, BoolList, NumericSequence
from .messages import Message

__all__ = ["copier", "copy_message"]

@functools.cache
def copier(cls: type[Message]) -> Callable[[Any], Any]:
    """The copy function of message class ``cls`` (generated on first use; two threads
    asking at once may both generate it, the same function)."""
    return _generate(cls)


def copy_message(msg: Message) -> Message:
    """A deep copy of ``msg``: equal to it, sharing no mutable part with it."""
    result: Message = copier(type(msg))(msg)
    return result


def _generate(cls: type[Message]) -> Callable[[Any], Any]:
    env: dict[str, Any] = {"cls": cls, "new": object.__new__, "Seq": NumericSequence,
                           "BoolList": BoolList}
    lines = ["def copy(m):", "    c = new(cls)"]
    for i, f in enumerate(cls.__msgfields__):
        slot = "_" + f.name
        src = f"m.{slot}"
        if f.nested is not None:
            env[f"_c{i}"] = copier(f.resolve(f.nested))  # ROS types are never recursive
            expr = f"_c{i}({src})" if f.kind == "msg" else f"[_c{i}(x) for x in {src}]"
        elif f.kind == "prim":
            expr = src                                   # int, float, bool, str, bytes
        elif f.base in NUMERIC:
            if f.kind == "array":
                expr = f"{src}.copy()"                   # numpy array
            else:
                expr = f"Seq({src}.typecode, {src})"        # array.array: a memcpy
        elif f.base == "bool":
            expr = f"BoolList({src})"
        else:
            expr = f"list({src})"                        # strings, byte values: immutable
        lines.append(f"    c.{slot} = {expr}")
    lines.append("    return c")
    exec("\n".join(lines), env)  # generated from the type's own field names
    fn: Callable[[Any], Any] = env["copy"]
    return fn
