"""A real Chromium for the live page's tests: Debian's ``chromium`` package, driven by
Playwright for Python through ``executable_path`` (Playwright never downloads a browser
here). Missing, the tests fail and say what to install; they never skip.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from typing import Any

import pytest

INSTALL = (
    "the live page's browser tests need Debian's chromium and Playwright for Python: "
    "apt-get install -y chromium (make test does this when run as root), "
    "pip install -e '.[dev]'"
)


def chromium_executable() -> str:
    """The path of the system's chromium; fails the test with :data:`INSTALL` if none."""
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        pytest.fail(f"no chromium on PATH: {INSTALL}")
    return found


@contextlib.contextmanager
def chromium() -> Iterator[Any]:
    """A headless Chromium (a Playwright ``Browser``), closed at the end."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail(f"playwright is not installed: {INSTALL}")
    executable = chromium_executable()
    with sync_playwright() as playwright:
        # --no-sandbox: Chromium's sandbox refuses to run as root, as CI does
        browser = playwright.chromium.launch(
            executable_path=executable, headless=True, args=["--no-sandbox"]
        )
        try:
            yield browser
        finally:
            browser.close()
