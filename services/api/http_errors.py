"""The one place where errors become HTTP responses.

Every error body is ``{"detail": [{"loc": [...], "msg": "...", "type": "..."}]}``:
what is wrong, and where. The status follows the error's category:

==========================  ======
UnauthorizedError            401
NotFoundError                404
FormationConflictError       409
InvalidFormationError, and   422
request validation
UnavailableError             503
anything unexpected          500
==========================  ======
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from services.api.errors import (
    ApiError,
    FormationConflictError,
    InvalidFormationError,
    NotFoundError,
    ProblemsError,
    UnauthorizedError,
    UnavailableError,
)
from services.api.schemas import ErrorBody

log = logging.getLogger("wingman.api")

#: error category -> HTTP status, most specific first
STATUS: tuple[tuple[type[ApiError], int], ...] = (
    (UnauthorizedError, 401),
    (NotFoundError, 404),
    (FormationConflictError, 409),
    (InvalidFormationError, 422),
    (UnavailableError, 503),
)

_DESCRIPTIONS = {
    400: "the body cannot be read as JSON text",
    401: "no bearer token, or the wrong one",
    404: "an unknown drone, master body or assignment",
    409: "the change would make a cycle, a chain too deep, or two slaves on one slot",
    422: "the request is malformed or breaks a formation rule",
    503: "a part the request needs (Zenoh, the store) is down; nothing was done",
}


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI entries for the error statuses a route can answer."""
    return {code: {"model": ErrorBody, "description": _DESCRIPTIONS[code]} for code in codes}


def status_of(err: ApiError) -> int:
    """The HTTP status of ``err``."""
    category = err.category if isinstance(err, ProblemsError) else type(err)
    for base, code in STATUS:
        if issubclass(category, base):
            return code
    return 500


def body(items: list[dict[str, Any]]) -> dict[str, Any]:
    return {"detail": items}


async def _api_error(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ApiError)
    status = status_of(exc)
    items = [{"loc": list(p.loc), "msg": p.message, "type": p.code} for p in exc.problems]
    headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
    return JSONResponse(body(items), status_code=status, headers=headers)


async def _validation_error(_request: Request, exc: Exception) -> JSONResponse:
    # Only loc, msg and type: echoing the input back would fail on NaN, and leak it.
    assert isinstance(exc, RequestValidationError)
    items = [
        {
            "loc": [p if isinstance(p, int) else str(p) for p in e["loc"]],
            "msg": e["msg"],
            "type": e["type"],
        }
        for e in exc.errors()
    ]
    return JSONResponse(jsonable_encoder(body(items)), status_code=422)


async def _http_error(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    msg = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
    return JSONResponse(
        body([{"loc": [], "msg": msg, "type": f"http_{exc.status_code}"}]),
        status_code=exc.status_code,
        headers=getattr(exc, "headers", None),
    )


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unexpected error on %s %s", request.method, request.url.path, exc_info=exc)
    return JSONResponse(
        body([{"loc": [], "msg": "internal error; see the API's log", "type": "internal"}]),
        status_code=500,
    )


def install(app: FastAPI) -> None:
    """Register every handler on ``app``."""
    app.add_exception_handler(ApiError, _api_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(Exception, _unexpected)
