"""``/api/v1/drones``: each drone's state, and commands to one drone."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter

from services.api.deps import Actor, Commands, DroneId, Drones
from services.api.http_errors import responses
from services.api.schemas import CommandOut, DroneOut

router = APIRouter(prefix="/drones", tags=["drones"])

DroneCommand = Literal["takeoff", "land", "hover", "emergency", "reset"]


@router.get("", response_model=list[DroneOut])
def list_drones(drones: Drones) -> list[DroneOut]:
    """Every fleet drone: config, latest pose, telemetry and formation status with their
    ages, its assignment, and which of its services are alive."""
    return drones.all()


@router.get("/{drone}", response_model=DroneOut, responses=responses(404, 422))
def get_drone(drone: DroneId, drones: Drones) -> DroneOut:
    """One drone."""
    return drones.one(drone)


@router.post(
    "/{drone}/{command}", response_model=CommandOut, responses=responses(401, 404, 422, 503)
)
def command_drone(
    drone: DroneId, command: DroneCommand, commands: Commands, actor: Actor
) -> CommandOut:
    """Send a FlightCommand (source 'api') to one drone."""
    return CommandOut(sent=[commands.send(drone, command, actor=actor)])
