"""Commands to a drone, as controllers and the API publish them."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from shared.models.base import BodyId, Message, StampNs

FlightMode = Literal["move", "hover", "takeoff", "land", "emergency", "reset"]
Unit = Annotated[float, Field(ge=-1.0, le=1.0)]


class FlightCommand(Message):
    """One command to one drone (key ``wingman/drones/{drone}/cmd``).

    ``u`` is only flown in mode ``move``; every other mode ignores it.
    """

    v: Literal[1] = 1
    drone: BodyId
    seq: int = Field(ge=0, description="rises by one per command from one source")
    stamp_ns: StampNs = Field(description="when the command was made, ns")
    mode: FlightMode
    u: tuple[Unit, Unit, Unit, Unit] = Field(
        default=(0.0, 0.0, 0.0, 0.0),
        description="[vx, vy, vz, vyaw], normalised, body FLU; vyaw > 0 turns CCW",
    )
    source: str = Field(description="who sent it: 'controller', 'api', ...")
    frame_seq: int | None = Field(
        default=None, ge=0, description="the mocap frame it was computed from, if any"
    )
