"""The live page against a real ``wingman api`` with a token, in Debian's chromium: it
asks for the token once and keeps it for the tab, shows a 401 as such, and shows the
503 of a command to a drone whose gateway is not running."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.api import TOKEN, api_process, write_fleet
from tests.support.browser import chromium

pytestmark = pytest.mark.integration


def test_the_token_is_asked_once_a_401_is_shown_and_a_503_is_shown(
    tmp_path: Path, zenoh_router: str
) -> None:
    fleet_file = write_fleet(
        tmp_path / "fleet.yaml", drones=2, connect=zenoh_router, db_path=tmp_path / "api.db"
    )
    with api_process(tmp_path, fleet_file) as api, chromium() as browser:
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda err: errors.append(str(err)))
        page.goto(api.base + "/")
        page.wait_for_selector('tr[data-drone="d1"]')

        page.click('[data-drone="d1"] button[data-command="land"]')
        page.wait_for_selector("#login[open]")
        page.fill("#login-token", "wrong-token-0123456789")
        page.click("#login-ok")
        # the wrong token: 401, said so, and asked for again
        page.wait_for_selector("#login[open]")
        assert "401 Unauthorized: the bearer token is wrong" in page.inner_text("#login-text")
        page.fill("#login-token", TOKEN)
        page.click("#login-ok")
        page.wait_for_selector("#notice.error")
        assert page.inner_text("#notice") == (
            "d1: land not sent. 503: cannot send 'land': the gateway of d1 is not running; "
            "nothing was sent"
        )
        # the token is kept for the tab: the next change asks nothing
        page.click('[data-drone="d2"] button[data-command="hover"]')
        page.wait_for_function(
            "document.getElementById('notice').textContent.startsWith('d2: hover not sent')"
        )
        assert not page.is_visible("#login")
        assert page.evaluate("sessionStorage.getItem('wingman.token')") == TOKEN
        # a 401 that is not answered stays a 401
        page.evaluate("sessionStorage.setItem('wingman.token', 'another-wrong-token-0123')")
        page.click("#land-all")
        page.wait_for_selector("#login[open]")
        page.click("#login button[value=cancel]")
        page.wait_for_function(
            "document.getElementById('notice').textContent.startsWith('land not sent. 401')"
        )
        assert errors == []
