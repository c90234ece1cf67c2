"""``/`` (the live page) and ``/docs`` are served from the package, with nothing from
the internet: an offline lab network sees both."""

from __future__ import annotations

import re

from services.api.routes.page import STATIC
from tests.support.api import Harness

#: any absolute URL: http(s)://, protocol-relative //host, or a CDN name
REMOTE = re.compile(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}|cdn\.|jsdelivr|unpkg", re.IGNORECASE)


def test_the_page_and_its_modules_are_served_and_fetch_nothing_remote(api: Harness) -> None:
    page = api.client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/static/app.js">' in page.text
    shipped = sorted(p.name for p in STATIC.iterdir())
    assert {"index.html", "app.js", "style.css", "map.js"} <= set(shipped)
    for name in shipped:
        r = api.client.get(f"/static/{name}")
        assert r.status_code == 200, name
        assert not REMOTE.search(r.text.replace("http://www.w3.org/2000/svg", "")), name
    # every module an import names is shipped
    for name in shipped:
        for imported in re.findall(r'from "\./([a-z]+\.js)"', (STATIC / name).read_text()):
            assert imported in shipped, (name, imported)


def test_the_docs_use_local_swagger_ui_assets(api: Harness) -> None:
    docs = api.client.get("/docs")
    assert docs.status_code == 200
    assets = re.findall(r'(?:src|href)="([^"]+)"', docs.text)
    assert assets and all(a.startswith("/docs/assets/") for a in assets), assets
    for asset in assets:
        assert api.client.get(asset).status_code == 200, asset
    assert "cdn" not in docs.text
    assert api.client.get("/openapi.json").json()["info"]["title"] == "Wingman API"
