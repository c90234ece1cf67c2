"""The FastAPI app: ``create_app(fleet, settings, live=...)``.

Tests build it with a fleet and a db path of their own; pass ``live`` to choose
the Zenoh side (``ZenohLive`` in the real process). Without one the app uses a
:class:`~services.api.live.MemoryLive`: nothing goes on the network, and what
would have been sent is recorded.

Start-up (the lifespan) opens the store, restores every assignment, and starts
the Zenoh side, which republishes them once its session is up.
"""

from __future__ import annotations

import re
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from starlette.routing import compile_path
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from services.api import http_errors, routes
from services.api.commands import CommandService
from services.api.deps import AppContext
from services.api.drones import DroneService
from services.api.formations import FormationService
from services.api.live import Live, MemoryLive
from services.api.metrics import ApiMetrics
from services.api.settings import ApiSettings, check
from services.api.store import Store
from shared.fleet import Fleet
from shared.keys import Keys

API_PREFIX = "/api/v1"
VERSION = "1.0.0"


class RequestMetrics:
    """Counts each HTTP request by method, route template and status.

    The template is found by matching the path against the app's OpenAPI paths,
    so that ``/api/v1/drones/d1`` counts as ``/api/v1/drones/{drone}`` and an
    unknown path as ``<unmatched>``.
    """

    def __init__(self, app: ASGIApp, metrics: ApiMetrics) -> None:
        self.app = app
        self.metrics = metrics
        self._templates: list[tuple[re.Pattern[str], str]] | None = None

    def _template(self, scope: Scope) -> str:
        if self._templates is None:
            paths = scope["app"].openapi()["paths"]
            self._templates = [(compile_path(p)[0], p) for p in paths]
        path = scope.get("path", "")
        return next((t for regex, t in self._templates if regex.match(path)), "<unmatched>")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        status = 500
        start = time.perf_counter()

        async def sending(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, sending)
        finally:
            route = self._template(scope)
            method = scope.get("method", "?")
            self.metrics.requests.labels(method, route, str(status)).inc()
            self.metrics.request_seconds.labels(method, route).observe(time.perf_counter() - start)


def create_app(fleet: Fleet, settings: ApiSettings, *, live: Live | None = None) -> FastAPI:
    """The app for ``fleet`` with ``settings`` (checked here: unsafe ones raise)."""
    check(settings)
    the_live: Live = live if live is not None else MemoryLive(keys=Keys(fleet.zenoh.prefix))
    metrics = ApiMetrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store(settings.db_path)
        commands = CommandService(fleet, the_live, store, metrics)
        formation_service = FormationService(fleet, store, the_live, commands, metrics)
        formation_service.restore(run=settings.run, keep=settings.keep_formations)
        drone_service = DroneService(
            fleet,
            the_live.keys,
            the_live.state.snapshot,
            lambda: the_live.ready,
            formation_service.assignment_of,
        )
        metrics.bind(the_live.state.snapshot, lambda: the_live.ready)
        app.state.wingman = AppContext(
            fleet=fleet,
            settings=settings,
            store=store,
            live=the_live,
            metrics=metrics,
            formations=formation_service,
            commands=commands,
            drones=drone_service,
        )
        the_live.start(formation_service.current)
        try:
            yield
        finally:
            the_live.stop()
            app.state.wingman = None
            store.close()

    app = FastAPI(
        title="Wingman API",
        version=VERSION,
        summary="Formation flight of AR.Drones behind a master, under motion capture.",
        description="Mutating routes need `Authorization: Bearer <token>` when the API has a "
        'token. Every error body is `{"detail": [{"loc", "msg", "type"}]}`.',
        lifespan=lifespan,
        docs_url=None,  # served by routes.page, from local assets
    )
    http_errors.install(app)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "PUT", "POST", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "X-Wingman-Actor"],
        )
    app.add_middleware(RequestMetrics, metrics=metrics)
    v1 = APIRouter(prefix=API_PREFIX)
    for module in (
        routes.drones,
        routes.formations,
        routes.fleet,
        routes.audit,
        routes.stream,
        routes.goals,
        routes.mocap,
    ):
        v1.include_router(module.router)
    app.include_router(v1)
    app.include_router(routes.health.router)
    routes.page.install(app)
    return app
