"""``/api/v1/formations``: who follows whom."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Query

from services.api.deps import Actor, DroneId, Formations
from services.api.http_errors import responses
from services.api.schemas import BatchItem, FormationGraph, FormationPlanOut, SpecIn
from shared.models import FormationAssignment

router = APIRouter(prefix="/formations", tags=["formations"])

MAX_BATCH = 256
DryRun = Annotated[
    bool, Query(description="check and show the resulting graph and warnings; change nothing")
]


@router.get("", response_model=FormationGraph)
def list_formations(formations: Formations) -> FormationGraph:
    """Every assignment, as chains from the roots."""
    return formations.graph()


@router.put("", response_model=FormationPlanOut, responses=responses(400, 401, 404, 409, 422, 503))
def put_formations(
    items: Annotated[list[BatchItem], Body(max_length=MAX_BATCH)],
    formations: Formations,
    actor: Actor,
    dry_run: DryRun = False,
    replace: Annotated[
        bool, Query(description="also clear every assignment that the batch does not name")
    ] = False,
) -> FormationPlanOut:
    """Set (or, with a null spec, clear) several drones at once, checked as a whole:
    all or nothing, so a chain can be re-ordered in one step."""
    changes = formations.changes_from(
        [
            (item.drone, item.spec, ("body", i, "drone"), ("body", i, "spec"))
            for i, item in enumerate(items)
        ]
    )
    return formations.apply(changes, actor=actor, dry_run=dry_run, replace=replace)


@router.post(
    "/restore", response_model=FormationPlanOut, responses=responses(401, 404, 409, 422, 503)
)
def restore_formations(
    formations: Formations, actor: Actor, dry_run: DryRun = False
) -> FormationPlanOut:
    """Re-apply the formations that were in force when this run of `wingman up` started
    (a fresh run starts with none in force)."""
    return formations.restore_previous(actor=actor, dry_run=dry_run)


@router.get("/{drone}", response_model=FormationAssignment, responses=responses(404, 422))
def get_formation(drone: DroneId, formations: Formations) -> FormationAssignment:
    """The drone's assignment."""
    return formations.get(drone)


@router.put(
    "/{drone}",
    response_model=FormationAssignment | FormationPlanOut,
    responses=responses(400, 401, 404, 409, 422, 503),
)
def put_formation(
    drone: DroneId,
    spec: Annotated[SpecIn, Body()],
    formations: Formations,
    actor: Actor,
    dry_run: DryRun = False,
) -> FormationAssignment | FormationPlanOut:
    """Assign a formation; the stored assignment comes back (its revision rises on every
    change). With ``dry_run`` the resulting graph and warnings come back instead."""
    changes = formations.changes_from([(drone, spec, ("path", "drone"), ("body",))])
    plan = formations.apply(changes, actor=actor, dry_run=dry_run)
    return plan if dry_run else formations.get(drone)


@router.delete("/{drone}", response_model=FormationPlanOut, responses=responses(401, 404, 422, 503))
def delete_formation(drone: DroneId, formations: Formations, actor: Actor) -> FormationPlanOut:
    """Clear the drone's assignment: it is sent a hover command, and its formation key a
    Zenoh delete (``session.delete``), so it holds where it is."""
    return formations.clear(drone, actor=actor)
