"""Moving the simulated pointer live (key ``wingman/sim/pointer/set``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.models.base import BodyId, Message, Vec3


class PointerSet(Message):
    """Put a simulated body (the pointer, by default) at a pose; the simulator holds it there."""

    v: Literal[1] = 1
    body: BodyId = Field(default="pointer", description="which simulated body to move")
    position: Vec3 = Field(description="m, world frame (z up)")
    yaw: float = Field(default=0.0, description="rad, CCW from world x")
