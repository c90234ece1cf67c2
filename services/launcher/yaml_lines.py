"""YAML with line numbers: parse a document and remember where every key and item is.

The compose file's errors name a line. PyYAML's node tree knows each node's
position; this module walks it once and returns the plain data together with a
map from a path (``("services", "gateway", "restart")``, list items by index)
to the 1-based line where that key or item starts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml

Path = tuple[str | int, ...]


@dataclass
class LineMap:
    """Where each key (or list item) of a parsed document starts."""

    lines: dict[Path, int] = field(default_factory=dict)

    def line(self, path: Sequence[str | int]) -> int | None:
        """The line of ``path``, else of its longest known prefix, else None."""
        key = _normal(path)
        while key:
            if key in self.lines:
                return self.lines[key]
            key = key[:-1]
        return self.lines.get((), None)


@dataclass
class Problem:
    """One thing wrong with a document: where, which line, what."""

    location: str
    line: int | None
    message: str

    def as_tuple(self) -> tuple[str, int | None, str]:
        """The shape :class:`shared.errors.ConfigError` takes."""
        return (self.location, self.line, self.message)


class YamlSyntaxError(Exception):
    """The text is not YAML (or not one mapping); ``problem`` says where."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        super().__init__(problem.message)


def _normal(path: Sequence[str | int]) -> Path:
    return tuple(p if isinstance(p, int) else str(p) for p in path)


def dotted(path: Sequence[str | int]) -> str:
    """``services.gateway.depends_on[0]``: a path as a person reads it."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def load(text: str) -> tuple[Any, LineMap, list[Problem]]:
    """Parse one YAML document.

    Returns the data, its line map and the structural problems found on the way
    (duplicate keys). Raises :class:`YamlSyntaxError` for text that is not YAML.
    """
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None, LineMap(), []
        lines = LineMap()
        problems: list[Problem] = []
        _walk(node, (), lines, problems)
        data = loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        context = exc.context or ""
        if context and exc.context_mark is not None and exc.context_mark.line + 1 != line:
            context += f" (from line {exc.context_mark.line + 1})"
        message = ": ".join(p for p in (context, exc.problem) if p) or str(exc)
        raise YamlSyntaxError(Problem("(yaml)", line, f"not valid YAML: {message}")) from exc
    except yaml.YAMLError as exc:
        raise YamlSyntaxError(Problem("(yaml)", None, f"not valid YAML: {exc}")) from exc
    finally:
        loader.dispose()
    return data, lines, problems


def _walk(node: yaml.Node, path: Path, lines: LineMap, problems: list[Problem]) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: set[str] = set()
        for key_node, value_node in node.value:
            key = str(key_node.value) if isinstance(key_node, yaml.ScalarNode) else "?"
            child = (*path, key)
            line = key_node.start_mark.line + 1
            if key in seen:
                problems.append(Problem(dotted(child), line, f"key '{key}' is given twice"))
            seen.add(key)
            lines.lines.setdefault(child, line)
            _walk(value_node, child, lines, problems)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            child = (*path, index)
            lines.lines.setdefault(child, item.start_mark.line + 1)
            _walk(item, child, lines, problems)
