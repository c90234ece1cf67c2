"""Fixtures shared by every test."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from shared.bus import Bus, ZenohOptions
from tests.support.procs import router


@pytest.fixture
def zenoh_router(tmp_path: Path) -> Iterator[str]:
    """A real Zenoh router subprocess on its own port; the value is its endpoint."""
    with router(tmp_path) as endpoint:
        yield endpoint


@pytest.fixture
def bus(zenoh_router: str) -> Iterator[Bus]:
    """A client session of this test process, connected to ``zenoh_router``."""
    with Bus(ZenohOptions(connect=(zenoh_router,))) as b:
        yield b
