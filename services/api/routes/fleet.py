"""``/api/v1/fleet``: the fleet file, every live service, and fleet-wide commands."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter

from services.api.deps import Actor, Commands, Drones
from services.api.http_errors import responses
from services.api.schemas import CommandOut, FleetOut

router = APIRouter(prefix="/fleet", tags=["fleet"])

#: what may be sent to the whole fleet at once; takeoff and reset go drone by drone
FleetCommand = Literal["land", "emergency", "hover"]


@router.get("", response_model=FleetOut)
def get_fleet(drones: Drones) -> FleetOut:
    """The fleet's drones and bodies, and every service that holds a liveliness token."""
    return drones.fleet_view()


@router.post("/{command}", response_model=CommandOut, responses=responses(401, 422, 503))
def command_fleet(command: FleetCommand, commands: Commands, actor: Actor) -> CommandOut:
    """Send ``land``, ``emergency`` or ``hover`` to every drone of the fleet."""
    return CommandOut(sent=commands.send_all(command, actor=actor))
