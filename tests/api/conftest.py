"""Fixtures of the API's tests: an app on a fleet and a db of the test's own."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support.api import Harness, app_harness


@pytest.fixture
def make_api(tmp_path: Path) -> Callable[..., contextlib.AbstractContextManager[Harness]]:
    """``with make_api(fleet=..., token=..., live=...) as api:`` -- its db in tmp_path."""

    def make(**kw: Any) -> contextlib.AbstractContextManager[Harness]:
        kw.setdefault("db_path", tmp_path / "wingman.sqlite3")
        return app_harness(**kw)

    return make


@pytest.fixture
def api(tmp_path: Path) -> Iterator[Harness]:
    """An app without a token, on the default test fleet (d1..d4, pointer, wall)."""
    with app_harness(tmp_path / "wingman.sqlite3") as harness:
        yield harness
