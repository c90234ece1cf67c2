"""``/api/v1/audit``: every change, who made it, old -> new."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from services.api.deps import ID_PATTERN, StoreDep
from services.api.http_errors import responses
from services.api.store import AuditEntry

router = APIRouter(prefix="/audit", tags=["audit"])


@router.get("", response_model=list[AuditEntry], responses=responses(422))
def list_audit(
    store: StoreDep,
    drone: Annotated[str | None, Query(pattern=ID_PATTERN)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    before_id: Annotated[
        int | None, Query(ge=1, le=2**63 - 1, description="page: rows older than this")
    ] = None,
) -> list[AuditEntry]:
    """The audit log, newest first."""
    return store.audit(drone=drone, limit=limit, before_id=before_id)
