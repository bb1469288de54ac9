"""A controller's diagnostics as ``diagnostic_msgs`` field values, and back.

A controller's ``diagnostics.as_dict()`` (flat keys, numbers and text) is published on
``diagnostics`` as a ``DiagnosticArray`` holding one ``DiagnosticStatus``:

- ``level``: WARN (1) when the controller has fallen back since its reset
  (``fallbacks > 0``), else OK (0);
- ``name``: the controller node's name;
- ``message``: the step's ``solver_status``;
- ``hardware_id``: :data:`HARDWARE_ID`;
- ``values``: one ``KeyValue`` per key, the value as text (:func:`value_text`: floats by
  ``repr``, so the text reads back to the same float).

Everything here works on plain data (ints, strings, tuples): a node or a bag writer
builds its messages from :class:`StatusFields`, a reader turns the key/value strings
back into numbers with :func:`status_numbers`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from operator import itemgetter
from typing import cast

import numpy as np

__all__ = [
    "DIAGNOSTIC_KEYS",
    "HARDWARE_ID",
    "LEVEL_OK",
    "LEVEL_WARN",
    "StatusFields",
    "encode_status",
    "status_header",
    "status_level",
    "status_message",
    "status_numbers",
    "value_columns",
    "value_text",
    "value_texts",
]

#: Keys the analysis reads back (``requested_*``: the voltage before clipping).
DIAGNOSTIC_KEYS: tuple[str, ...] = ("requested_v_mp", "requested_v_my", "solve_time_s")
#: ``DiagnosticStatus.hardware_id`` of every status the graph publishes.
HARDWARE_ID = "heli"
#: ``DiagnosticStatus`` levels used (``OK`` and ``WARN`` of the message definition).
LEVEL_OK = 0
LEVEL_WARN = 1


@dataclass(frozen=True)
class StatusFields:
    """The field values of one ``DiagnosticStatus``."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


def value_text(value: object) -> str:
    """A diagnostics value as text: floats by ``repr`` (exact round trip), bools as
    ``true``/``false``, ``None`` as empty, sequences as ``[a, b]``, the rest by ``str``."""
    cls = type(value)
    if cls is float:
        return repr(value)
    if cls is str:
        return value  # type: ignore[return-value]
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if value is None:
        return ""
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    return str(value)


def status_level(diagnostics: Mapping[str, object]) -> int:
    """:data:`LEVEL_WARN` when ``fallbacks > 0``, else :data:`LEVEL_OK` (also when
    ``fallbacks`` is absent or not a number)."""
    try:
        fallbacks = int(diagnostics.get("fallbacks", 0) or 0)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return LEVEL_OK
    return LEVEL_WARN if fallbacks > 0 else LEVEL_OK


def status_message(diagnostics: Mapping[str, object]) -> str:
    """``DiagnosticStatus.message``: the step's ``solver_status`` (empty if absent)."""
    return str(diagnostics.get("solver_status", ""))


def status_header(diagnostics: Mapping[str, object], warning: str = "") -> tuple[int, str]:
    """``DiagnosticStatus.level`` and ``message`` of a step: :func:`status_level` and
    :func:`status_message`, or with a ``warning`` (why the node warns, e.g. a dropped
    message), :data:`LEVEL_WARN` and ``"<message>; <warning>"``."""
    message = status_message(diagnostics)
    if warning:
        return LEVEL_WARN, f"{message}; {warning}"
    return status_level(diagnostics), message


def value_texts(values: Iterable[object]) -> list[str]:
    """:func:`value_text` of each value, the commonest types (every step's) dispatched
    inline."""
    return [cast(str, val) if (kind := type(val)) is str else repr(val) if kind is float
            else str(val) if kind is int else value_text(val) for val in values]


def encode_status(diagnostics: Mapping[str, object], node: str,
                  warning: str = "") -> StatusFields:
    """The ``DiagnosticStatus`` of one step's ``diagnostics.as_dict()``, published by
    the node named ``node`` (level and message by :func:`status_header`)."""
    level, message = status_header(diagnostics, warning)
    return StatusFields(
        level=level,
        name=node,
        message=message,
        hardware_id=HARDWARE_ID,
        values=tuple(zip(map(str, diagnostics), value_texts(diagnostics.values()),
                         strict=True)),
    )


def value_columns(
    diagnostics: Sequence[Mapping[str, object]],
) -> tuple[list[str], list[list[str]]] | None:
    """The keys and, per key, the value texts of many steps at once, when every dict has
    the same keys in the same order (what a controller's ``as_dict()`` gives); ``None``
    otherwise. The same texts as :func:`value_text`, formatted a column at a time."""
    if not diagnostics:
        return None
    keys = list(diagnostics[0])
    if not keys or any(list(d) != keys for d in diagnostics):  # same keys, same order
        return None
    getter = itemgetter(*keys)
    rows = [getter(d) for d in diagnostics]
    if len(keys) == 1:
        rows = [(value,) for value in rows]
    texts = []
    for column in zip(*rows, strict=True):
        kinds = set(map(type, column))
        if kinds == {float}:
            texts.append(list(map(repr, column)))
        elif kinds == {str}:
            texts.append(list(column))
        elif kinds == {int}:
            texts.append(list(map(str, column)))
        else:
            texts.append([value_text(v) for v in column])
    return [str(k) for k in keys], texts


def status_numbers(
    values: Iterable[tuple[str, str]], keys: Sequence[str] = DIAGNOSTIC_KEYS
) -> dict[str, float]:
    """The values of ``keys`` among a status's ``(key, value)`` strings, read back as
    floats (the inverse of :func:`value_text` for numbers); a key that is absent or
    whose text is not a number is left out."""
    wanted = set(keys)
    out: dict[str, float] = {}
    for key, text in values:
        if key in wanted:
            try:
                out[key] = float(text)
            except ValueError:
                pass
    return out
