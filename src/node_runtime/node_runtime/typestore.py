"""The ROS 2 Jazzy type store shared by the embedded runtime and the bag code.

One process-wide rosbags ``Typestore``: rosbags' Jazzy message definitions with one
correction, plus the services the runtime offers, registered from their ``.srv`` text. It
needs rosbags only (no middleware), so ``experiments`` writes its bags with it and a bag's
type hashes are the ones nodes put on the wire.

The correction: a ``.msg`` ``char`` is ``uint8`` in ROS 2's IDL (rosidl_adapter), and
rosbags keeps it as ``char`` (type id 13 instead of 3 in the REP 2011 hash input), which
changes the RIHS01 hash of ``std_msgs/msg/Char``, ``service_msgs/msg/ServiceEventInfo`` and
thereby of every service. With it, ``example_interfaces/srv/AddTwoInts`` hashes to the value
rmw_zenoh's design doc prints.

A service ``<pkg>/srv/<Name>`` is registered as ``<pkg>/srv/<Name>_Request``,
``_Response``, ``_Event`` (``info`` ServiceEventInfo, ``request``/``response`` sequences
bounded to 1) and the service type itself (``request_message``, ``response_message``,
``event_message``), which is what REP 2011 hashes to give the service's type hash.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "register_message_definition",
    "register_service_definition",
    "split_type_name",
    "type_hash",
    "typestore",
]

_lock = threading.RLock()
_store: Typestore | None = None
_hash_cache: dict[str, str] = {}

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


def typestore() -> Typestore:
    """The process-wide Jazzy type store (``char`` corrected, services registered)."""
    global _store
    with _lock:
        if _store is None:
            from rosbags.typesys import Stores, get_typestore

            store = get_typestore(Stores.ROS2_JAZZY)
            for name, (consts, fields) in list(store.fielddefs.items()):
                store.fielddefs[name] = (
                    [(c, "uint8" if t == "char" else t, v) for c, t, v in consts],
                    [(f, _fix_char(d)) for f, d in fields])
            for name, text in _SERVICE_DEFINITIONS.items():
                _register_service(store, name, text)
            _store = store
        return _store


def split_type_name(name: str, kind: str) -> tuple[str, str]:
    """``('pkg', 'Name')`` of ``pkg/<kind>/Name``; ValueError naming the expected form."""
    parts = name.split("/")
    if len(parts) != 3 or parts[1] != kind or not parts[0] or not parts[2]:
        raise ValueError(f"type name {name!r} must look like 'pkg/{kind}/Name'")
    return parts[0], parts[2]


def register_message_definition(name: str, text: str) -> None:
    """Add a message type from its ``.msg`` text (``pkg/msg/Name``)."""
    from rosbags.typesys import get_types_from_msg

    split_type_name(name, "msg")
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


def type_hash(name: str) -> str:
    """RIHS01 type hash of a message or service type (REP 2011)."""
    if name not in _hash_cache:
        store = typestore()
        if name not in store.fielddefs:
            raise LookupError(f"unknown type {name!r}")
        with _lock:
            _hash_cache[name] = store.hash_rihs01(name)
    return _hash_cache[name]


def _fix_char(desc: Any) -> Any:
    """A field description with ``char`` read as ``uint8`` (also inside arrays/sequences)."""
    from rosbags.typesys.base import Nodetype

    kind, rest = desc
    if kind == Nodetype.BASE and rest[0] == "char":
        return (kind, ("uint8", 0))
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return (kind, (_fix_char(rest[0]), rest[1]))
    return desc


def _register_service(store: Typestore, name: str, text: str) -> None:
    from rosbags.typesys import get_types_from_msg
    from rosbags.typesys.base import Nodetype

    pkg, base = split_type_name(name, "srv")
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
