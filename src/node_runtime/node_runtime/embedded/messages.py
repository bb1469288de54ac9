"""ROS 2 message and service classes built from the shared Jazzy type store.

rclpy's generated messages are default-constructible and mutable, and check every
assignment (``msg.position = [0.1, 0.2]`` is fine, ``msg.position = [1, 2]`` is refused
because the values are not ``float``). rosbags' dataclasses want every field at
construction. :func:`get_message` builds, from the store's definitions
(:mod:`node_runtime.typestore`), classes that behave like rclpy's: same field names,
defaults, Python types and checks (:mod:`.fields`), and constants as class attributes.
:func:`get_service` gives a service's class with its ``Request``, ``Response`` and
``Event`` message classes. CDR lives in :mod:`.serialization`.
"""

from __future__ import annotations

import operator
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..typestore import split_type_name, typestore
from .fields import Field, FieldValueError

__all__ = [
    "FieldValueError",
    "Message",
    "ServiceType",
    "get_message",
    "get_service",
    "is_message_class",
]

_lock = threading.RLock()


def _field_eq(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return a == b


if TYPE_CHECKING:
    class _MessageType(type):
        """What the type checker knows of a message class: its constants are made at run
        time."""

        def __getattr__(cls, name: str) -> Any: ...
else:
    _MessageType = type


class Message(metaclass=_MessageType):
    """Base of the generated message classes (rclpy-like behaviour)."""

    __slots__ = ()
    __msgtype__: ClassVar[str] = ""
    __msgfields__: ClassVar[tuple[Field, ...]] = ()
    __msgfieldnames__: ClassVar[frozenset[str]] = frozenset()

    if TYPE_CHECKING:  # the fields are properties made per type at run time
        def __getattr__(self, name: str) -> Any: ...

        def __setattr__(self, name: str, value: Any) -> None: ...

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


class ServiceType:
    """Base of the generated service classes: ``Request``, ``Response``, ``Event``."""

    __msgtype__: ClassVar[str] = ""
    Request: ClassVar[type[Message]]
    Response: ClassVar[type[Message]]
    Event: ClassVar[type[Message]]


def _make_property(field: Field) -> property:
    slot = "_" + field.name
    check = field.check
    store = object.__setattr__

    def setter(self: Any, value: Any) -> None:
        store(self, slot, check(value))

    # attrgetter: a C-level getter, since rosbags' codecs read every field through it
    return property(operator.attrgetter(slot), setter,
                    doc=f"Message field '{field.name}' ({field.idl}).")


_classes: dict[str, type[Message]] = {}
_services: dict[str, type[ServiceType]] = {}


def _build_class(name: str) -> type[Message]:
    store = typestore()
    if name not in store.fielddefs:
        raise LookupError(f"unknown message type {name!r} (not in rosbags' Jazzy store; "
                          "register it with register_message_definition)")
    consts, fielddefs = store.fielddefs[name]
    fields = tuple(Field(f, d, get_message) for f, d in fielddefs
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
        namespace[cname] = bytes([int(cvalue)]) if ctype == "byte" else cvalue
    if not fields:  # rosbags' codecs read (and write) this placeholder of empty types
        namespace["structure_needs_at_least_one_member"] = 0
    namespace["__init__"] = _make_init(fields)
    cls = type(name.rsplit("/", 1)[1], (Message,), namespace)
    cls.__qualname__ = cls.__name__
    return cls


def _make_init(fields: tuple[Field, ...]) -> Callable[..., None]:
    """A generated ``__init__``: defaults assigned inline, keywords checked field by field
    (unknown keywords refused by :meth:`Message.__init__`, which names them)."""
    env: dict[str, Any] = {"_base_init": Message.__init__, "_missing": object(),
                           "_names": frozenset(f.name for f in fields)}
    lines = ["def __init__(self, **kwargs):",
             "    if kwargs:",
             "        if not _names.issuperset(kwargs):",
             "            _base_init(self, **kwargs)",
             "            return",
             "        get = kwargs.get"]
    for i, f in enumerate(fields):
        env[f"_k{i}"] = f.check
        default = f"_v{i}" if f.kind == "prim" else f"_d{i}()"
        lines.append(f"        v = get({f.name!r}, _missing)")
        lines.append(f"        self._{f.name} = {default} if v is _missing else _k{i}(v)")
    lines.append("        return")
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
    init: Callable[..., None] = env["__init__"]
    return init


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


def get_service(name: str) -> type[ServiceType]:
    """The service class of ``pkg/srv/Name``: ``.Request``, ``.Response``, ``.Event``."""
    srv = _services.get(name)
    if srv is None:
        split_type_name(name, "srv")
        with _lock:
            srv = _services.get(name)
            if srv is None:
                if name not in typestore().fielddefs:
                    raise LookupError(f"unknown service type {name!r} (register it with "
                                      "register_service_definition)")
                base = name.rsplit("/", 1)[1]
                srv = type(base, (ServiceType,), {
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
    """True for a message class of this runtime."""
    return isinstance(cls, type) and issubclass(cls, Message)
