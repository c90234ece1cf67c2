"""Fixtures of the launcher's tests."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.launcher.helpers import PROG


@pytest.fixture
def work(tmp_path: Path) -> Path:
    """A directory holding the test program ``prog.py`` (see its doc)."""
    shutil.copy(PROG, tmp_path / "prog.py")
    return tmp_path
