"""Dependencies of the routes, as ``Annotated`` aliases."""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Header, Path
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.requests import HTTPConnection

from services.api.commands import CommandService
from services.api.drones import DroneService
from services.api.errors import UnauthorizedError
from services.api.formations import FormationService
from services.api.live import Live
from services.api.metrics import ApiMetrics
from services.api.settings import ApiSettings
from services.api.store import Store
from shared.fleet import Fleet

ID_PATTERN = r"^[A-Za-z0-9_.-]{1,64}$"
ACTOR_HEADER = "X-Wingman-Actor"


@dataclass(frozen=True)
class AppContext:
    """Everything one running app holds; built at start-up by the lifespan."""

    fleet: Fleet
    settings: ApiSettings
    store: Store
    live: Live
    metrics: ApiMetrics
    formations: FormationService
    commands: CommandService
    drones: DroneService


def get_context(conn: HTTPConnection) -> AppContext:
    ctx = getattr(conn.app.state, "wingman", None)
    if ctx is None:
        raise RuntimeError("the app has not started (use it inside its lifespan)")
    return ctx


Context = Annotated[AppContext, Depends(get_context)]


def _formations(ctx: Context) -> FormationService:
    return ctx.formations


def _commands(ctx: Context) -> CommandService:
    return ctx.commands


def _drones(ctx: Context) -> DroneService:
    return ctx.drones


def _settings(ctx: Context) -> ApiSettings:
    return ctx.settings


def _live(ctx: Context) -> Live:
    return ctx.live


def _store(ctx: Context) -> Store:
    return ctx.store


Formations = Annotated[FormationService, Depends(_formations)]
Commands = Annotated[CommandService, Depends(_commands)]
Drones = Annotated[DroneService, Depends(_drones)]
Settings = Annotated[ApiSettings, Depends(_settings)]
LiveDep = Annotated[Live, Depends(_live)]
StoreDep = Annotated[Store, Depends(_store)]

#: a drone id in the path; a well-formed but unknown one is a 404, a malformed one a 422
DroneId = Annotated[str, Path(pattern=ID_PATTERN, description="a fleet drone's id, e.g. d1")]

_bearer = HTTPBearer(auto_error=False, description="the API token (WINGMAN_API_TOKEN)")


def require_token(
    settings: Settings,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
    actor: Annotated[
        str | None,
        Header(
            alias=ACTOR_HEADER,
            pattern=r"^[A-Za-z0-9_.@:-]{1,64}$",
            description="who is making the change, for the audit log (default 'api')",
        ),
    ] = None,
) -> str:
    """The caller's name for the audit log; 401 unless the bearer token is right.

    With no token configured (loopback only) every caller is let through.
    """
    if settings.token is not None:
        if credentials is None:
            raise UnauthorizedError("a bearer token is required: 'Authorization: Bearer <token>'")
        if not secrets.compare_digest(credentials.credentials.encode(), settings.token.encode()):
            raise UnauthorizedError("the bearer token is wrong")
    return actor or "api"


#: the caller of a mutating route, once its token has been checked
Actor = Annotated[str, Depends(require_token)]
