"""Durations as compose files and the command line write them."""

from __future__ import annotations

import pytest

from shared.duration import parse_duration


def test_durations() -> None:
    assert parse_duration("1m30s") == 90.0
    assert parse_duration("250ms") == 0.25
    assert parse_duration(3) == 3.0
    assert parse_duration("1h") == 3600.0
    for bad in ("", "5", "s", "1x", "-1s", True):
        with pytest.raises(ValueError):
            parse_duration(bad)
