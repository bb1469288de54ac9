"""ROS 2 name rules: validation, expansion and remapping (rmw/rcl semantics).

See https://design.ros2.org/articles/topic_and_service_names.html: node names are
``[A-Za-z_][A-Za-z0-9_]*``; namespaces are absolute; a relative topic ``x`` expands to
``<ns>/x``, a private one ``~/x`` to ``<ns>/<node>/x``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .exceptions import (
    InvalidNamespaceException,
    InvalidNodeNameException,
    InvalidServiceNameException,
    InvalidTopicNameException,
)

__all__ = [
    "RemapRule",
    "apply_remaps",
    "expand_topic_name",
    "fully_qualified_name",
    "normalize_namespace",
    "validate_namespace",
    "validate_node_name",
]

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_NAME_CHARS = re.compile(r"[A-Za-z0-9_/~{}]*\Z")
MAX_NODE_NAME = 255


def validate_node_name(name: str) -> None:
    """Raise InvalidNodeNameException unless ``name`` is a valid node base name."""
    if not isinstance(name, str) or not name:
        raise InvalidNodeNameException(str(name), "must be a non-empty string")
    if len(name) > MAX_NODE_NAME:
        raise InvalidNodeNameException(name, f"longer than {MAX_NODE_NAME} characters")
    if not _TOKEN.match(name):
        raise InvalidNodeNameException(
            name, "must contain only alphanumerics and '_', and not start with a digit")


def normalize_namespace(namespace: str | None) -> str:
    """rcl's rule: empty means ``/``; a relative namespace gets a leading ``/``."""
    if namespace is None or namespace == "":
        return "/"
    if not namespace.startswith("/"):
        namespace = "/" + namespace
    return namespace


def validate_namespace(namespace: str) -> None:
    """Raise InvalidNamespaceException unless ``namespace`` is an absolute, valid namespace."""
    if not namespace.startswith("/"):
        raise InvalidNamespaceException(namespace, "must be absolute (start with '/')")
    if namespace == "/":
        return
    if namespace.endswith("/"):
        raise InvalidNamespaceException(namespace, "must not end with '/'")
    for token in namespace[1:].split("/"):
        if not token:
            raise InvalidNamespaceException(namespace, "must not contain '//'")
        if not _TOKEN.match(token):
            raise InvalidNamespaceException(
                namespace, f"token {token!r} must be alphanumerics/'_' not starting with a digit")


def fully_qualified_name(namespace: str, name: str) -> str:
    """``/ns/name`` (``/name`` in the root namespace)."""
    return f"/{name}" if namespace == "/" else f"{namespace}/{name}"


def expand_topic_name(name: str, node_name: str, namespace: str, *,
                      service: bool = False) -> str:
    """Expand a topic or service name to its fully qualified form, validating it."""
    exc = InvalidServiceNameException if service else InvalidTopicNameException
    if not isinstance(name, str) or not name:
        raise exc(str(name), "must be a non-empty string")
    if not _NAME_CHARS.match(name):
        raise exc(name, "contains characters other than alphanumerics, '_', '/', '~', '{}'")
    node_fqn = fully_qualified_name(namespace, node_name)
    expanded = name.replace("{node}", node_name).replace("{ns}", namespace)
    expanded = expanded.replace("{namespace}", namespace)
    if "{" in expanded or "}" in expanded:
        raise exc(name, "unknown substitution")
    if expanded.startswith("~"):
        if expanded != "~" and not expanded.startswith("~/"):
            raise exc(name, "'~' must be followed by '/'")
        expanded = node_fqn + expanded[1:]
    elif not expanded.startswith("/"):
        expanded = ("" if namespace == "/" else namespace) + "/" + expanded
    if "~" in expanded:
        raise exc(name, "'~' is only allowed at the start")
    if expanded != "/" and expanded.endswith("/"):
        raise exc(name, "must not end with '/'")
    for token in expanded[1:].split("/"):
        if not token:
            raise exc(name, "must not contain '//'")
        if token[0].isdigit():
            raise exc(name, f"token {token!r} must not start with a digit")
    return expanded


@dataclass(frozen=True)
class RemapRule:
    """``[node:]from:=to`` from ``-r``; ``from`` is ``__node``/``__ns`` for the special rules."""

    match: str
    replacement: str
    node: str | None = None

    @classmethod
    def parse(cls, text: str) -> RemapRule:
        if ":=" not in text:
            raise ValueError(f"remap rule {text!r} must have the form [node:]from:=to")
        lhs, rhs = text.split(":=", 1)
        node = None
        if ":" in lhs:
            node, lhs = lhs.split(":", 1)
        if lhs in ("__name",):
            lhs = "__node"
        if not lhs or not rhs:
            raise ValueError(f"remap rule {text!r} has an empty side")
        return cls(lhs, rhs, node or None)

    def applies_to(self, node_name: str) -> bool:
        return self.node is None or self.node == node_name


def apply_remaps(expanded: str, rules: list[RemapRule], node_name: str, namespace: str,
                 *, service: bool = False) -> str:
    """First matching rule wins (rcl): both sides are expanded with the node's name/ns."""
    for rule in rules:
        if rule.match in ("__node", "__ns") or not rule.applies_to(node_name):
            continue
        try:
            match = expand_topic_name(rule.match, node_name, namespace, service=service)
        except ValueError:
            continue
        if match == expanded:
            return expand_topic_name(rule.replacement, node_name, namespace, service=service)
    return expanded
