"""Configuration files in YAML, checked by pydantic, with errors that name the line.

The fleet file (:func:`load_model`) and the launcher's compose file
(``services.launcher.compose``) both go through here, so a mistake in either is
reported the same way: one :class:`ConfigError` listing every problem as
``file:line: location: message``.

:func:`parse_yaml` walks PyYAML's node tree once and returns the plain data,
a :class:`LineMap` from a location (``("drones", 0, "address")``: keys, and
list items by index) to the 1-based line where that key or item starts, and the
structural problems met on the way (duplicate keys).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from shared.errors import ConfigError

M = TypeVar("M", bound=BaseModel)
Loc = tuple[str | int, ...]


class Problem(NamedTuple):
    """One thing wrong with a file: where, which line, what (a ConfigError's item)."""

    location: str
    line: int | None
    message: str


@dataclass
class LineMap:
    """Where each key (or list item) of a parsed document starts."""

    lines: dict[Loc, int] = field(default_factory=dict)

    def line(self, loc: Sequence[str | int]) -> int | None:
        """The line of ``loc``, else of its longest known prefix, else None."""
        key = tuple(p if isinstance(p, int) else str(p) for p in loc)
        while key:
            if key in self.lines:
                return self.lines[key]
            key = key[:-1]
        return self.lines.get(())


def dotted(loc: Sequence[str | int]) -> str:
    """``drones.0.address``: a location as an error names it; ``<root>`` for the whole file."""
    return ".".join(map(str, loc)) or "<root>"


def read_text(path: Path) -> str:
    """The text of a configuration file; a ConfigError if it cannot be read as UTF-8."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(path), [("<file>", None, f"cannot read: {err.strerror}")]) from None
    except UnicodeDecodeError as err:
        raise ConfigError(str(path), [("<file>", None, f"not UTF-8 text: {err}")]) from None


def parse_yaml(text: str, path: str) -> tuple[Any, LineMap, list[Problem]]:
    """Parse one YAML document: its data (None if empty), line map and duplicate keys.

    Text that is not YAML raises a ConfigError whose one problem, at ``<yaml>``,
    names the line and what the parser expected there.
    """
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        lines = LineMap()
        problems: list[Problem] = []
        if node is None:
            return None, lines, problems
        lines.lines[()] = node.start_mark.line + 1
        _walk(node, (), lines, problems)
        data = loader.construct_document(node)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = mark.line + 1 if mark is not None else None
        context = err.context or ""
        if context and err.context_mark is not None and err.context_mark.line + 1 != line:
            context += f" (from line {err.context_mark.line + 1})"
        message = ": ".join(p for p in (context, err.problem) if p) or str(err)
        raise ConfigError(path, [("<yaml>", line, f"not valid YAML: {message}")]) from None
    except yaml.YAMLError as err:
        raise ConfigError(path, [("<yaml>", None, f"not valid YAML: {err}")]) from None
    finally:
        loader.dispose()
    return data, lines, problems


def _walk(node: yaml.Node, loc: Loc, lines: LineMap, problems: list[Problem]) -> None:
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = str(key_node.value) if isinstance(key_node, yaml.ScalarNode) else "?"
            child = (*loc, key)
            line = key_node.start_mark.line + 1
            if child in lines.lines:
                problems.append(
                    Problem(
                        dotted(child),
                        line,
                        f"duplicate key: the key '{key}' is given twice"
                        f" (first on line {lines.lines[child]})",
                    )
                )
            else:
                lines.lines[child] = line
            _walk(value_node, child, lines, problems)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            child = (*loc, index)
            lines.lines.setdefault(child, item.start_mark.line + 1)
            _walk(item, child, lines, problems)


def pydantic_message(err: ErrorDetails) -> str:
    """Pydantic's own message, less its ``Value error, `` prefix."""
    return err["msg"].removeprefix("Value error, ")


def validation_problems(
    err: ValidationError,
    lines: LineMap,
    message: Callable[[ErrorDetails], str] = pydantic_message,
) -> list[Problem]:
    """One problem per distinct error of ``err``, at its location's line."""
    problems: list[Problem] = []
    for e in err.errors():
        # a validator function's name is no place in the file
        loc = tuple(p for p in e["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        problem = Problem(dotted(loc), lines.line(loc), message(e))
        if problem not in problems:
            problems.append(problem)
    return problems


def load_model(model: type[M], path: str | Path) -> M:
    """Read the YAML file at ``path`` as ``model``; a ConfigError lists every problem."""
    path = Path(path)
    data, lines, problems = parse_yaml(read_text(path), str(path))
    try:
        result = model.model_validate({} if data is None else data)
    except ValidationError as err:
        problems.extend(validation_problems(err, lines))
        raise ConfigError(str(path), problems) from None
    if problems:
        raise ConfigError(str(path), problems)
    return result
