"""Liveness, readiness and metrics (outside /api/v1)."""

from __future__ import annotations

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse

from services.api.deps import Context
from services.api.metrics import CONTENT_TYPE
from services.api.schemas import Health, Readiness

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health)
def healthz() -> Health:
    """The process answers."""
    return Health()


@router.get(
    "/readyz",
    response_model=Readiness,
    responses={503: {"model": Readiness, "description": "not ready yet"}},
)
def readyz(ctx: Context) -> JSONResponse:
    """Ready once the Zenoh session is up and the store answers."""
    zenoh, store = ctx.live.ready, ctx.store.ping()
    out = Readiness(ready=zenoh and store, zenoh=zenoh, store=store)
    return JSONResponse(out.model_dump(), status_code=200 if out.ready else 503)


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}}},
)
def metrics(ctx: Context) -> Response:
    """Prometheus metrics."""
    return Response(ctx.metrics.render(), media_type=CONTENT_TYPE)
