"""Parse YAML into plain Python data while remembering the line of every key and item.

PyYAML's ``safe_load`` forgets where things came from and silently keeps the last of two
duplicate keys. Mission errors must name the line, and a duplicated key is almost always a
mistake, so we compose the node graph ourselves and build the data from it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import yaml

from gcs_swarm.errors import MissionError

KeyPath = tuple[str | int, ...]

_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"
_MAX_NODES = 200_000  # alias expansion ("billion laughs") guard


class _MissionYamlLoader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e3`` and ``2.5E-3`` as floats (YAML 1.1 wants a dot)."""


_MissionYamlLoader.yaml_implicit_resolvers = {
    key: list(resolvers) for key, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_MissionYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def dotted(path: KeyPath) -> str:
    """Render a key path as users write it: ``vehicles.initial_positions[3]``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else part
    return out


@dataclass(frozen=True)
class LineMap:
    """1-based line of every mapping key and sequence item, keyed by path from the root."""

    lines: dict[KeyPath, int] = field(default_factory=dict)

    def line_of(self, path: KeyPath) -> int | None:
        """Line of ``path``, or of its nearest ancestor that exists in the file."""
        probe = tuple(path)
        while True:
            if probe in self.lines:
                return self.lines[probe]
            if not probe:
                return None
            probe = probe[:-1]


@dataclass
class _Builder:
    file: str
    constructor: yaml.SafeLoader
    lines: dict[KeyPath, int] = field(default_factory=dict)
    nodes_seen: int = 0
    active: set[int] = field(default_factory=set)

    def error(self, node: yaml.Node, path: KeyPath, message: str) -> MissionError:
        return MissionError(self.file, node.start_mark.line + 1, dotted(path), message)

    def build(self, node: yaml.Node, path: KeyPath) -> object:
        self.nodes_seen += 1
        if self.nodes_seen > _MAX_NODES:
            raise self.error(node, path, "the file expands to too many values (alias bomb?)")
        if id(node) in self.active:
            raise self.error(node, path, "recursive YAML alias")
        if isinstance(node, yaml.ScalarNode):
            return self.constructor.construct_object(node, deep=True)
        self.active.add(id(node))
        try:
            if isinstance(node, yaml.MappingNode):
                return self._mapping(node, path)
            if isinstance(node, yaml.SequenceNode):
                return self._sequence(node, path)
        finally:
            self.active.discard(id(node))
        raise self.error(node, path, f"unsupported YAML node {type(node).__name__}")

    def _mapping(self, node: yaml.MappingNode, path: KeyPath) -> dict[str, object]:
        if node.tag != _MAP_TAG:
            raise self.error(node, path, f"unsupported YAML tag {node.tag!r}")
        out: dict[str, object] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise self.error(key_node, path, "keys must be plain names")
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise self.error(key_node, path, "YAML merge keys ('<<') are not supported")
            key = str(key_node.value)
            key_path = (*path, key)
            if key in out:
                first = self.lines[key_path]
                raise self.error(key_node, key_path, f"duplicate key (first given on line {first})")
            self.lines[key_path] = key_node.start_mark.line + 1
            out[key] = self.build(value_node, key_path)
        return out

    def _sequence(self, node: yaml.SequenceNode, path: KeyPath) -> list[object]:
        if node.tag != _SEQ_TAG:
            raise self.error(node, path, f"unsupported YAML tag {node.tag!r}")
        out: list[object] = []
        for index, item in enumerate(node.value):
            item_path = (*path, index)
            self.lines[item_path] = item.start_mark.line + 1
            out.append(self.build(item, item_path))
        return out


def _syntax_error(file: str, exc: yaml.YAMLError) -> MissionError:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    line = mark.line + 1 if mark is not None else None
    problem = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    context_mark = getattr(exc, "context_mark", None)
    if context and context_mark is not None and context_mark.line + 1 != line:
        context = f"{context} started on line {context_mark.line + 1}"
    detail = f"{problem} ({context})" if context else str(problem)
    return MissionError(file, line, "", f"YAML syntax error: {detail}")


def parse_yaml_with_lines(text: str, file: str) -> tuple[object, LineMap]:
    """Parse one YAML document into dicts/lists/scalars and the line map of its keys.

    Raises MissionError for syntax errors, duplicate keys, merge keys, unsupported tags and
    recursive aliases. An empty document parses to ``None``.
    """
    try:
        loader = _MissionYamlLoader(text)  # (its reader refuses control characters at once)
    except yaml.reader.ReaderError as exc:
        raise _reader_error(file, text, exc) from None
    try:
        try:
            root = loader.get_single_node()
            if root is None:
                return None, LineMap({})
            builder = _Builder(file, loader)
            builder.lines[()] = root.start_mark.line + 1
            data = builder.build(root, ())
        except yaml.reader.ReaderError as exc:
            raise _reader_error(file, text, exc) from None
        except yaml.YAMLError as exc:
            raise _syntax_error(file, exc) from None
        except RecursionError:  # PyYAML composes (and we build) recursively
            raise MissionError(file, None, "", "the YAML is nested too deeply for a mission "
                               "(hundreds of levels of lists or mappings)") from None
    finally:
        loader.dispose()
    return data, LineMap(builder.lines)


def _reader_error(file: str, text: str, exc: yaml.reader.ReaderError) -> MissionError:
    """A character YAML does not allow (NUL, other control characters), with its line."""
    line = text.count("\n", 0, max(exc.position, 0)) + 1
    char = exc.character if isinstance(exc.character, int) else ord(exc.character)
    return MissionError(file, line, "", f"character #x{char:04x} is not allowed in a mission "
                        "file (a control character or NUL byte: was a binary file saved "
                        "over it?)")
