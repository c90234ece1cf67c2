"""``${name}`` substitution, as in docker compose.

Forms: ``$name`` and ``${name}``; ``${name:-default}`` (default if unset or
empty), ``${name-default}`` (default if unset), ``${name:?message}`` and
``${name?message}`` (error if unset/empty or unset); ``$$`` is a literal ``$``.
Names are looked up in the launcher's own variables (``api_url``, ``drone``,
``fleet``, ``prefix``, ``python``, ``runs_dir``) first, then in the environment.
Unlike docker compose, an unset name with no default is an error, not an empty
string: a typo in a flight setup should stop the launch, not run a service with a
missing argument.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Mapping

from shared.errors import WingmanError

_TOKEN = re.compile(
    r"\$(?:(?P<escape>\$)"
    r"|\{(?P<braced>[^}]*)\}"
    r"|(?P<named>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<unclosed>\{)"
    r"|(?P<bad>))"
)
_BRACED = re.compile(r"(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:-|-|:\?|\?)(?P<arg>.*))?\Z", re.S)

#: Names the launcher defines itself.
LAUNCHER_VARIABLES = ("api_url", "drone", "fleet", "prefix", "python", "runs_dir")


class InterpolationError(WingmanError):
    """A ``$`` form is malformed, or names something that is not set."""


def _resolve(body: str, lookup: Callable[[str], str | None]) -> str:
    match = _BRACED.match(body)
    if match is None:
        raise InterpolationError(f"invalid substitution '${{{body}}}'")
    name, op, arg = match["name"], match["op"], match["arg"] or ""
    value = lookup(name)
    if op == ":-":
        return value if value else arg
    if op == "-":
        return arg if value is None else value
    if op in (":?", "?") and (value is None or (op == ":?" and not value)):
        raise InterpolationError(arg or f"'{name}' is not set")
    if value is None:
        raise InterpolationError(
            f"'{name}' is not set (write ${{{name}:-default}} for a default, or $$ for a literal $)"
        )
    return value


def substitute(text: str, variables: Mapping[str, str], environ: Mapping[str, str]) -> str:
    """``text`` with every ``$`` form replaced; raises InterpolationError."""

    def lookup(name: str) -> str | None:
        if name in variables:
            return variables[name]
        if name in LAUNCHER_VARIABLES:
            return None
        return environ.get(name)

    return _scan(text, lookup)


def check(text: str, allowed: Collection[str], environ: Mapping[str, str]) -> None:
    """Raise InterpolationError if ``text`` is malformed, uses a launcher variable
    not in ``allowed`` (``drone`` outside a per-drone service), or an environment
    variable that is unset and has no default."""

    def lookup(name: str) -> str | None:
        if name in LAUNCHER_VARIABLES:
            if name not in allowed:
                raise InterpolationError(
                    f"'${{{name}}}' is only allowed in a per-drone service "
                    "(x-wingman: {per_drone: true})"
                    if name == "drone"
                    else f"'${{{name}}}' is not available here"
                )
            return name
        return environ.get(name)

    _scan(text, lookup)


def uses(text: str, name: str) -> bool:
    """Whether ``text`` refers to variable ``name``."""
    for match in _TOKEN.finditer(text):
        body = match["braced"] if match["braced"] is not None else match["named"]
        if body:
            parsed = _BRACED.match(body)
            if parsed is not None and parsed["name"] == name:
                return True
    return False


def strip(text: str) -> str:
    """``text`` with every ``$`` form removed (to look at what is left)."""
    return _TOKEN.sub("", text)


def _scan(text: str, lookup: Callable[[str], str | None]) -> str:
    out: list[str] = []
    pos = 0
    for match in _TOKEN.finditer(text):
        out.append(text[pos : match.start()])
        pos = match.end()
        if match["escape"] is not None:
            out.append("$")
        elif match["braced"] is not None:
            out.append(_resolve(match["braced"], lookup))
        elif match["named"] is not None:
            out.append(_resolve(match["named"], lookup))
        elif match["unclosed"] is not None:
            raise InterpolationError("invalid substitution: '${' without its closing '}'")
        else:
            raise InterpolationError("a lone '$': write '$$' for a literal '$'")
    out.append(text[pos:])
    return "".join(out)
