"""Loading YAML configuration into pydantic models, with errors that name the line.

Both the fleet file and the compose file go through :func:`load_model`, so a
mistake anywhere is reported as ``file:line: location: message``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from shared.errors import ConfigError

M = TypeVar("M", bound=BaseModel)
Loc = tuple[str | int, ...]


def _construct(node: yaml.Node, loc: Loc, lines: dict[Loc, int]) -> Any:
    """Turn a composed YAML node into plain data, recording each location's line."""
    lines[loc] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise ConfigError(
                    "<yaml>",
                    [
                        (
                            ".".join(map(str, loc)),
                            key_node.start_mark.line + 1,
                            "YAML merge keys ('<<') are not supported",
                        )
                    ],
                )
            key = _scalar(key_node)
            if key in out:
                raise ConfigError(
                    "<yaml>",
                    [
                        (
                            ".".join(map(str, (*loc, key))),
                            key_node.start_mark.line + 1,
                            f"duplicate key '{key}'",
                        )
                    ],
                )
            out[key] = _construct(value_node, (*loc, key), lines)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_construct(item, (*loc, i), lines) for i, item in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.Node) -> Any:
    loader = yaml.SafeLoader("")
    try:
        return loader.construct_object(node, deep=True)
    finally:
        loader.dispose()


def parse_yaml(text: str, path: str) -> tuple[Any, dict[Loc, int]]:
    """Parse YAML text; return the data and a map from location to 1-based line."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(err, "problem", None) or str(err)
        raise ConfigError(path, [("<yaml>", line, f"not valid YAML: {problem}")]) from None
    lines: dict[Loc, int] = {}
    if node is None:
        return {}, lines
    try:
        return _construct(node, (), lines), lines
    except ConfigError as err:
        raise ConfigError(path, err.problems) from None


def line_of(loc: Loc, lines: dict[Loc, int]) -> int | None:
    """The line of ``loc``, or of its nearest parent that has one."""
    while True:
        if loc in lines:
            return lines[loc]
        if not loc:
            return None
        loc = loc[:-1]


def validate(model: type[M], data: Any, lines: dict[Loc, int], path: str) -> M:
    """Validate ``data`` as ``model``; a failure becomes a ConfigError naming the lines."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        problems = []
        for e in err.errors():
            loc = tuple(
                p for p in e["loc"] if not (isinstance(p, str) and p.startswith("function-"))
            )
            problems.append((".".join(map(str, loc)) or "<root>", line_of(loc, lines), e["msg"]))
        raise ConfigError(path, problems) from None


def load_model(model: type[M], path: str | Path) -> M:
    """Read the YAML file at ``path`` as ``model``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(path), [("<file>", None, f"cannot read: {err.strerror}")]) from None
    data, lines = parse_yaml(text, str(path))
    return validate(model, data, lines, str(path))
