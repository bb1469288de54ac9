"""One bounded YAML loader for every file the project reads (scenario files, parameter
files, ``run.yaml``, a bag's ``metadata.yaml``).

``yaml.safe_load`` builds no objects from tags, but it still takes whatever a file holds:
a document nested ten thousand levels deep (the composer recurses: ``RecursionError``),
aliases that expand to billions of nodes once walked ("billion laughs"), arrays of
millions of items, a file of gigabytes. :func:`load_yaml` and :func:`compose_yaml` refuse
those before building them, raising :class:`YamlLimitError`, which is a
``yaml.MarkedYAMLError`` (so every ``except yaml.YAMLError`` already handles it, and its
``problem_mark`` gives the line):

- text longer than ``max_bytes`` (:data:`MAX_BYTES`);
- collections nested deeper than ``max_depth`` (:data:`MAX_DEPTH`);
- a document whose nodes, counted with every alias expanded to what it stands for, are
  more than ``max_nodes`` (:data:`MAX_NODES`): this bounds one collection's length and
  alias expansion at once; aliases that stay within it are accepted;
- an alias inside the collection it refers to (``&a [*a]``: a structure containing
  itself, which every reader walking it would follow forever).

:func:`read_yaml_file` reads a file with the size checked before its text is read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "YamlLimitError", "compose_yaml",
           "load_yaml", "read_yaml_file"]

#: The longest YAML text read, bytes (the project's files are a few kB).
MAX_BYTES = 4 * 1024 * 1024
#: The deepest nesting of collections accepted.
MAX_DEPTH = 64
#: The most nodes a document may hold, aliases counted as what they expand to.
MAX_NODES = 50_000


class YamlLimitError(yaml.MarkedYAMLError):
    """A YAML input refused because it is too large, too deep or expands too far."""

    def __init__(self, problem: str, mark: yaml.Mark | None = None) -> None:
        super().__init__(problem=problem, problem_mark=mark)

    def __str__(self) -> str:
        if self.problem_mark is None:
            return str(self.problem)
        return f"{self.problem} (line {self.problem_mark.line + 1})"


_Parser: Any
try:  # libyaml's parser when PyYAML has it (twice as fast); the composer stays ours
    from yaml._yaml import CParser as _Parser
except ImportError:  # pragma: no cover - PyYAML built without libyaml
    _Parser = None


class _BoundedComposer(Composer):
    """PyYAML's composer, counting depth and (alias-expanded) nodes as it goes."""

    max_depth = MAX_DEPTH
    max_nodes = MAX_NODES
    check_event: Any  # the parser's (PyYAML's Parser or libyaml's CParser)
    peek_event: Any

    def _start_counts(self) -> None:
        self._depth = 0
        self._weight: dict[int, int] = {}  # id(node) -> its node count, aliases expanded
        self._total = 0
        self._open: list[str] = []  # anchors of the collections being composed

    def get_single_data(self) -> Any:
        node = self.get_single_node()
        return None if node is None else self.construct_document(node)  # type: ignore[attr-defined]

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            if event.anchor in self._open:  # the collection it stands in: endless
                raise YamlLimitError(f"the alias *{event.anchor} refers to a collection"
                                     " that contains it (a recursive structure)",
                                     event.start_mark)
            node = super().compose_node(parent, index)  # the anchored node (or an error)
            self._add(self._weight.get(id(node), 1), node)
            return node
        anchor = None
        if self.check_event(yaml.SequenceStartEvent, yaml.MappingStartEvent):
            self._depth += 1
            event = self.peek_event()
            if self._depth > self.max_depth:
                raise YamlLimitError(f"nested deeper than {self.max_depth} levels",
                                     event.start_mark)
            anchor = event.anchor
            if anchor is not None:
                self._open.append(anchor)
        before = self._total
        node = super().compose_node(parent, index)
        if isinstance(node, (yaml.SequenceNode, yaml.MappingNode)):
            self._depth -= 1
            if anchor is not None:
                self._open.pop()
        self._total += 1
        self._check(node)
        self._weight[id(node)] = self._total - before
        return node

    def _add(self, weight: int, node: Any) -> None:
        self._total += weight
        self._check(node)

    def _check(self, node: Any) -> None:
        if self._total > self.max_nodes:
            raise YamlLimitError(f"more than {self.max_nodes} nodes (aliases expanded)",
                                 node.start_mark)


class _PyLoader(_BoundedComposer, yaml.SafeLoader):
    def __init__(self, stream: str) -> None:
        yaml.SafeLoader.__init__(self, stream)
        self._start_counts()


if _Parser is not None:
    class _CLoader(_BoundedComposer, _Parser, SafeConstructor, Resolver):  # type: ignore[misc]
        def __init__(self, stream: str) -> None:
            _Parser.__init__(self, stream)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
            Composer.__init__(self)
            self._start_counts()

        def get_single_node(self) -> Any:
            return Composer.get_single_node(self)

_Loader: type[_BoundedComposer] = _PyLoader if _Parser is None else _CLoader


def _loader(text: str, max_depth: int, max_nodes: int, max_bytes: int) -> _BoundedComposer:
    if len(text) > max_bytes:  # characters >= bytes / 4: a cheap first bound
        raise YamlLimitError(f"longer than {max_bytes} bytes")
    if len(text.encode("utf-8", "surrogatepass")) > max_bytes:
        raise YamlLimitError(f"longer than {max_bytes} bytes")
    loader = _Loader(text)  # type: ignore[call-arg]
    loader.max_depth, loader.max_nodes = max_depth, max_nodes
    return loader


def load_yaml(text: str, *, max_depth: int = MAX_DEPTH, max_nodes: int = MAX_NODES,
              max_bytes: int = MAX_BYTES) -> Any:
    """The one YAML document in ``text``, as ``yaml.safe_load`` gives it, within the limits.

    Raises:
        YamlLimitError: Too long, too deep, or too many nodes with aliases expanded.
        yaml.YAMLError: Not YAML.
    """
    loader = _loader(text, max_depth, max_nodes, max_bytes)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()  # type: ignore[attr-defined]


def compose_yaml(text: str, *, max_depth: int = MAX_DEPTH, max_nodes: int = MAX_NODES,
                 max_bytes: int = MAX_BYTES) -> yaml.Node | None:
    """The node tree of the one document in ``text`` (``yaml.compose``), within the limits."""
    loader = _loader(text, max_depth, max_nodes, max_bytes)
    try:
        return loader.get_single_node()
    finally:
        loader.dispose()  # type: ignore[attr-defined]


def read_yaml_file(path: str | Path, *, max_bytes: int = MAX_BYTES) -> str:
    """The UTF-8 text of ``path``, refused unread when longer than ``max_bytes``.

    Raises:
        OSError: Cannot be read.
        UnicodeDecodeError: Not UTF-8.
        YamlLimitError: Longer than ``max_bytes``.
    """
    with open(path, "rb") as fh:
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise YamlLimitError(f"longer than {max_bytes} bytes")
    return data.decode("utf-8")
