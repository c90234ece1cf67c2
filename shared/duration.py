"""Durations as people and compose files write them: ``30s``, ``500ms``, ``1m30s``, or a number."""

from __future__ import annotations

import re

_DURATION = re.compile(r"(\d+(?:\.\d*)?|\.\d+)(us|ms|s|m|h)")
_UNIT = {"us": 1e-6, "ms": 1e-3, "s": 1.0, "m": 60.0, "h": 3600.0}


def parse_duration(value: object) -> float:
    """Seconds from a number or a docker duration string (``1m30s``, ``500ms``).

    Raises:
        ValueError: not a duration, or negative or not finite.
    """
    if isinstance(value, bool):
        raise ValueError("expected a duration such as 2s, 500ms or 1m30s")
    if isinstance(value, int | float):
        seconds = float(value)
    elif isinstance(value, str) and value.strip():
        text = value.strip()
        pos, seconds = 0, 0.0
        for match in _DURATION.finditer(text):
            if match.start() != pos:
                break
            seconds += float(match[1]) * _UNIT[match[2]]
            pos = match.end()
        if pos != len(text) or pos == 0:
            raise ValueError(f"'{value}' is not a duration such as 2s, 500ms or 1m30s")
    else:
        raise ValueError("expected a duration such as 2s, 500ms or 1m30s")
    if seconds < 0 or seconds != seconds or seconds == float("inf"):
        raise ValueError("a duration must be finite and not negative")
    return seconds
