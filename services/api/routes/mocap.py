"""``/api/v1/mocap``: how mocap ingestion is doing (its latest ``MocapStatus``)."""

from __future__ import annotations

from fastapi import APIRouter

from services.api.deps import Context
from services.api.errors import NoMocapStatusError
from services.api.http_errors import responses
from services.api.schemas import MocapSeen

router = APIRouter(prefix="/mocap", tags=["mocap"])


@router.get("", response_model=MocapSeen, responses=responses(404))
def mocap_status(ctx: Context) -> MocapSeen:
    """Ingestion's rate, jitter, dropped frames and tracked bodies, as last heard."""
    snap = ctx.live.state.snapshot()
    if snap.mocap is None:
        raise NoMocapStatusError()
    return MocapSeen(message=snap.mocap.message, age_s=snap.mocap.age_s(snap.now_ns))
