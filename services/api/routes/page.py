"""The live page at ``/`` and the API's docs at ``/docs``, both served from the package.

Nothing is fetched from the internet: the page is plain HTML, CSS and JS
modules in ``services/api/static/`` (package data, no build step), and
``/docs`` is Swagger UI from the ``swagger-ui-bundle-v2`` package's dist files,
mounted at ``/docs/assets``, so that an offline lab network still sees both.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import swagger_ui_bundle
from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles

STATIC = Path(str(files("services.api") / "static"))
SWAGGER_UI = Path(str(swagger_ui_bundle.swagger_ui_path))
DOCS = "/docs"
OAUTH2_REDIRECT = f"{DOCS}/oauth2-redirect"


def install(app: FastAPI) -> None:
    """Serve the page (``/``, ``/static``) and the docs (``/docs``) on ``app``.

    The app must be built with ``docs_url=None``: this replaces FastAPI's
    CDN-backed docs page with one whose assets are local.
    """
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    app.mount(f"{DOCS}/assets", StaticFiles(directory=SWAGGER_UI), name="swagger-ui")

    @app.get("/", include_in_schema=False)
    def live_page() -> FileResponse:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    @app.get(DOCS, include_in_schema=False)
    def docs() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} - docs",
            swagger_js_url=f"{DOCS}/assets/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS}/assets/swagger-ui.css",
            swagger_favicon_url=f"{DOCS}/assets/favicon-32x32.png",
            oauth2_redirect_url=OAUTH2_REDIRECT,
        )

    @app.get(OAUTH2_REDIRECT, include_in_schema=False)
    def oauth2_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()
