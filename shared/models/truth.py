"""Ground truth of the simulator (key ``wingman/sim/truth``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.models.base import BodyId, Message, StampNs, Vec3


class BodyTruth(Message):
    """The simulator's true state of one body."""

    body: BodyId
    position: Vec3 = Field(description="m, world frame")
    velocity: Vec3 = Field(description="m/s, world frame")
    yaw: float = Field(description="rad, CCW from world x")


class SimTruth(Message):
    """Every simulated body at one instant."""

    v: Literal[1] = 1
    stamp_ns: StampNs
    bodies: list[BodyTruth] = Field(default_factory=list)
