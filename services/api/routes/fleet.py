"""``/api/v1/fleet``: the fleet file, every live service, and fleet-wide commands."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter

from services.api.deps import Actor, Commands, Drones, Settings
from services.api.http_errors import responses
from services.api.schemas import CommandOut, ErrorItem, FleetOut

router = APIRouter(prefix="/fleet", tags=["fleet"])

#: what may be sent to the whole fleet at once; takeoff and reset go drone by drone
FleetCommand = Literal["land", "emergency", "hover"]


@router.get("", response_model=FleetOut)
def get_fleet(drones: Drones, settings: Settings) -> FleetOut:
    """The fleet's drones and bodies, its control defaults, every service that holds a
    liveliness token, and whether changes need a token."""
    return drones.fleet_view(token_required=settings.token is not None)


@router.post("/{command}", response_model=CommandOut, responses=responses(401, 422, 503))
def command_fleet(command: FleetCommand, commands: Commands, actor: Actor) -> CommandOut:
    """Send ``land``, ``emergency`` or ``hover`` to every drone of the fleet whose gateway
    runs and has its link; the others are listed in ``not_sent`` (503 if none could be sent)."""
    done = commands.send_all(command, actor=actor)
    return CommandOut(
        sent=done.commands,
        not_sent=[ErrorItem(loc=list(e.loc), msg=e.message, type=e.code) for e in done.refused],
    )
