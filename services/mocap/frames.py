"""From a vendor's rigid body to Wingman's world: axes, yaw, formation segment, wire JSON.

The world is right-handed, z up, metres. OptiTrack Motive streams y up by
default; its frame maps to the world as Motive (x, y, z) -> world (x, -z, y), a
rotation of +90 deg about x, applied alike to positions and to a quaternion's
vector part (so a rigid body defined level in Motive is level in the world).
With ``up_axis='z'`` (Vicon, Qualisys, Motive set to z up) nothing changes.

This is ingestion's hot path (50 bodies at 1 kHz, ``bench/mocap_ingest.py``), so
it works on plain floats (``shared.geometry``'s ``*_floats`` functions), and
:func:`encode_body_pose` serialises plain data rather than building models;
``tests/mocap/test_frames.py`` checks that the bytes are exactly the models' JSON.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from pydantic_core import to_json

from services.mocap.gate import Quat, Vec3, Verdict
from shared.geometry import SegmentAxis, segment_from_pose_floats, yaw_from_quaternion_floats

UpAxis = Literal["y", "z"]


def vendor_to_world(
    position: Sequence[float], quaternion: Sequence[float], up_axis: UpAxis
) -> tuple[Vec3, Quat]:
    """A pose in the vendor's frame (quaternion x, y, z, w) in the world frame."""
    x, y, z = position
    qx, qy, qz, qw = quaternion
    if up_axis == "z":
        return (x, y, z), (qx, qy, qz, qw)
    return (x, -z, y), (qx, -qz, qy, qw)


@dataclass(frozen=True)
class BodySpec:
    """One tracked body of the fleet: its id, rigid-body name and formation segment."""

    id: str
    mocap_name: str
    span_m: float
    axis: SegmentAxis


def body_specs(fleet: object) -> list[BodySpec]:
    """Every fleet body, drones first."""
    members = list(fleet.drones) + list(fleet.bodies)  # type: ignore[attr-defined]
    return [BodySpec(m.id, m.mocap_name, m.marker_span_m, m.segment_axis) for m in members]


def encode_body_pose(spec: BodySpec, verdict: Verdict, frame_seq: int, stamp_ns: int) -> bytes:
    """``BodyPose`` JSON for ``verdict`` (world frame; every number already finite).

    Written by pydantic-core's serializer (the one ``model_dump_json`` uses) from
    plain data, in the model's field order, so it is byte for byte the model's
    JSON without building the model.
    """
    x, y, z = verdict.position
    qx, qy, qz, qw = verdict.quaternion
    yaw = yaw_from_quaternion_floats(qx, qy, qz, qw)
    return to_json(
        {
            "v": 1,
            "body": spec.id,
            "frame_seq": frame_seq,
            "stamp_ns": stamp_ns,
            "position": verdict.position,
            "quaternion": verdict.quaternion,
            "yaw": yaw,
            "segment": segment_from_pose_floats(x, y, z, yaw, spec.span_m, spec.axis),
            "tracked": verdict.tracked,
            "quality": verdict.quality,
        }
    )


def encode_mocap_frame(
    frame_seq: int, stamp_ns: int, source: str, bodies: Sequence[bytes]
) -> bytes:
    """``MocapFrame`` JSON around already-encoded ``BodyPose`` JSON."""
    head = to_json({"v": 1, "frame_seq": frame_seq, "stamp_ns": stamp_ns, "source": source})
    return head[:-1] + b',"bodies":[' + b",".join(bodies) + b"]}"
