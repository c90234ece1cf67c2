"""The one exception root of Wingman.

Every error Wingman raises on purpose derives from :class:`WingmanError`, and
builds its message in its constructor so that call sites stay short.
"""

from __future__ import annotations

from collections.abc import Sequence


class WingmanError(Exception):
    """Root of every error that Wingman raises on purpose."""


class ConfigError(WingmanError):
    """A configuration file is invalid.

    Args:
        path: the file.
        problems: one ``(location, line, message)`` per problem; ``line`` is
            1-based, or ``None`` where no line is known.
    """

    def __init__(self, path: str, problems: Sequence[tuple[str, int | None, str]]) -> None:
        self.path = path
        self.problems = list(problems)
        lines = [
            f"{path}:{line if line is not None else '?'}: {loc}: {msg}"
            for loc, line, msg in problems
        ]
        super().__init__("invalid configuration\n" + "\n".join(lines))


class GeometryError(WingmanError):
    """A formation's geometry cannot be computed (degenerate or non-finite input)."""

    def __init__(self, what: str) -> None:
        self.what = what
        super().__init__(f"degenerate geometry: {what}")


class CodecError(WingmanError):
    """A wire message (AT command, navdata packet) cannot be encoded or decoded."""

    def __init__(self, codec: str, reason: str) -> None:
        self.codec = codec
        self.reason = reason
        super().__init__(f"{codec}: {reason}")
