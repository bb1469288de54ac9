"""Liveliness tokens: how rmw_zenoh (Jazzy) announces nodes and endpoints.

Layout (design doc "Graph Cache"; ``liveliness_utils.cpp``)::

    @ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<namespace>/<node>
        [/<topic>/<type>/<type hash>/<qos>]

``kind`` is NN, MP, MS, SS or SC; a node token repeats its id (``<nid>/<nid>``); every
``/`` inside enclave, namespace, node, topic and type is replaced by ``%`` (so the root
namespace ``/`` is ``%``); ``qos`` is :func:`qos.qos_to_keyexpr`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Container, Iterable
from dataclasses import dataclass, replace
from enum import StrEnum

from .keyexpr import ros_type_name
from .names import fully_qualified_name
from .qos import QoSProfile, qos_from_keyexpr, qos_to_keyexpr

__all__ = ["ADMIN_SPACE", "EntityKind", "Token", "demangle", "entity_gid", "mangle",
           "names_and_types", "subscription_keyexpr"]

ADMIN_SPACE = "@ros2_lv"


class EntityKind(StrEnum):
    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"
    SERVICE = "SS"
    CLIENT = "SC"


def mangle(name: str) -> str:
    return name.replace("/", "%")


def demangle(name: str) -> str:
    return name.replace("%", "/")


def subscription_keyexpr(domain_id: int) -> str:
    """What a context subscribes to for its graph cache: ``@ros2_lv/<domain>/**``."""
    return f"{ADMIN_SPACE}/{int(domain_id)}/**"


def entity_gid(keyexpr: str) -> bytes:
    """A 16-byte GID derived from the entity's token.

    rmw_zenoh hashes the token with XXH3-128; receivers treat the GID as an opaque id
    (message info, service reply matching), so we use BLAKE2b-128 from the standard
    library: deterministic and unique per token, but not bit-identical to rmw_zenoh's.
    """
    return hashlib.blake2b(keyexpr.encode(), digest_size=16).digest()


@dataclass(frozen=True)
class Token:
    """One entity of the ROS graph, as carried by its liveliness token."""

    domain_id: int
    zid: str
    node_id: int
    entity_id: int
    kind: EntityKind
    namespace: str
    node_name: str
    enclave: str = "/"
    topic: str | None = None
    type_name: str | None = None       # DDS type name, e.g. std_msgs::msg::dds_::String_
    type_hash: str | None = None
    qos: str | None = None             # the compact QoS chunk, verbatim

    @property
    def keyexpr(self) -> str:
        parts = [ADMIN_SPACE, str(self.domain_id), self.zid, str(self.node_id),
                 str(self.entity_id), self.kind.value, mangle(self.enclave),
                 mangle(self.namespace), mangle(self.node_name)]
        if self.kind is not EntityKind.NODE:
            topic, type_name, type_hash, qos = self.topic, self.type_name, self.type_hash, \
                self.qos
            if topic is None or type_name is None or type_hash is None or qos is None:
                raise ValueError(f"{self.kind.value} token needs topic, type, hash and qos")
            parts += [mangle(topic), mangle(type_name), mangle(type_hash), qos]
        return "/".join(parts)

    @property
    def node_fqn(self) -> str:
        return fully_qualified_name(self.namespace, self.node_name)

    @property
    def qos_profile(self) -> QoSProfile | None:
        return None if self.qos is None else qos_from_keyexpr(self.qos)

    @classmethod
    def parse(cls, keyexpr: str) -> Token:
        """Inverse of :attr:`keyexpr`; ValueError for a malformed token."""
        parts = keyexpr.split("/")
        if len(parts) < 9 or parts[0] != ADMIN_SPACE:
            raise ValueError(f"not an rmw_zenoh liveliness token: {keyexpr!r}")
        if any(p == "" for p in parts):
            raise ValueError(f"liveliness token with an empty chunk: {keyexpr!r}")
        try:
            kind = EntityKind(parts[5])
        except ValueError:
            raise ValueError(f"unknown entity kind {parts[5]!r} in {keyexpr!r}") from None
        if not (parts[1].isdigit() and parts[3].isdigit() and parts[4].isdigit()):
            raise ValueError(f"non-numeric domain or ids in {keyexpr!r}")
        node = cls(domain_id=int(parts[1]), zid=parts[2], node_id=int(parts[3]),
                   entity_id=int(parts[4]), kind=kind, enclave=demangle(parts[6]),
                   namespace=demangle(parts[7]), node_name=demangle(parts[8]))
        if kind is EntityKind.NODE:
            return node
        if len(parts) < 13:
            raise ValueError(f"{kind.value} token without topic/type/hash/qos: {keyexpr!r}")
        qos_from_keyexpr(parts[12])  # validate
        return replace(node, topic=demangle(parts[9]), type_name=demangle(parts[10]),
                       type_hash=demangle(parts[11]), qos=parts[12])

    @classmethod
    def for_endpoint(cls, *, domain_id: int, zid: str, node_id: int, entity_id: int,
                     kind: EntityKind, namespace: str, node_name: str, topic: str,
                     type_name: str, type_hash: str, qos: QoSProfile,
                     enclave: str = "/") -> Token:
        return cls(domain_id, zid, node_id, entity_id, kind, namespace, node_name, enclave,
                   topic, type_name, type_hash, qos_to_keyexpr(qos))

    def for_entity(self, *, entity_id: int, kind: EntityKind, topic: str, type_name: str,
                   type_hash: str, qos: QoSProfile) -> Token:
        """The token of an endpoint of the node this (``NN``) token announces."""
        return replace(self, entity_id=entity_id, kind=kind, topic=topic, type_name=type_name,
                       type_hash=type_hash, qos=qos_to_keyexpr(qos))


def names_and_types(tokens: Iterable[Token], kinds: Container[EntityKind]) -> dict[str, set[str]]:
    """Topic (or service) name -> the ROS type names of the endpoint tokens of ``kinds``; a
    type that is not a ROS 2 DDS type name is kept as the token spells it."""
    out: dict[str, set[str]] = {}
    for t in tokens:
        if t.kind in kinds and t.topic is not None and t.type_name is not None:
            try:
                out.setdefault(t.topic, set()).add(ros_type_name(t.type_name))
            except ValueError:
                out.setdefault(t.topic, set()).add(t.type_name)
    return out
