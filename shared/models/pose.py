"""Poses of tracked bodies, as mocap ingestion publishes them."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.models.base import BodyId, Message, Quaternion, StampNs, Vec3

PoseQuality = Literal["ok", "jump", "stale"]


class BodyPose(Message):
    """One rigid body's pose in one mocap frame (key ``wingman/bodies/{body}/pose``)."""

    v: Literal[1] = 1
    body: BodyId = Field(description="body id from the fleet file, e.g. 'd1' or 'pointer'")
    frame_seq: int = Field(ge=0, description="mocap frame number this pose comes from")
    stamp_ns: StampNs = Field(description="receipt time at ingestion, ns")
    position: Vec3 = Field(description="m, world frame (z up)")
    quaternion: Quaternion = Field(description="orientation (x, y, z, w), world frame")
    yaw: float = Field(description="rad, CCW from world x")
    segment: tuple[Vec3, Vec3] = Field(
        description="the body's two formation points, first -> second, m, world: "
        "O -> p on a master, q1 -> q2 on a slave"
    )
    tracked: bool = Field(description="false when the pose is stale or gated; never trust it then")
    quality: PoseQuality = Field(description="ok, jump (gated by the jump test) or stale")


class MocapFrame(Message):
    """Every body of one mocap frame (key ``wingman/mocap/frame``)."""

    v: Literal[1] = 1
    frame_seq: int = Field(ge=0, description="frame number from the mocap system")
    stamp_ns: StampNs = Field(description="receipt time at ingestion, ns")
    source: str = Field(description="the mocap backend, e.g. 'optitrack' or 'replay'")
    bodies: list[BodyPose] = Field(default_factory=list)
