"""From a vendor's rigid body to Wingman's world: axes, yaw, formation segment, wire JSON.

The world is right-handed, z up, metres. OptiTrack Motive streams y up by
default; its frame maps to the world as Motive (x, y, z) -> world (x, -z, y), a
rotation of +90 deg about x, applied alike to positions and to a quaternion's
vector part (so a rigid body defined level in Motive is level in the world).
With ``up_axis='z'`` (Vicon, Qualisys, Motive set to z up) nothing changes.

This is ingestion's hot path (50 bodies at 1 kHz, ``bench/mocap_ingest.py``), so
it works on plain floats, and :func:`encode_body_pose` serialises plain data
rather than building models; ``tests/mocap/test_frames.py`` checks that the bytes
are exactly the models' JSON.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from pydantic_core import to_json

from services.mocap.gate import Quat, Vec3, Verdict

UpAxis = Literal["y", "z"]
SegmentAxis = Literal["+x", "-x", "+y", "-y"]


def vendor_to_world(
    position: Sequence[float], quaternion: Sequence[float], up_axis: UpAxis
) -> tuple[Vec3, Quat]:
    """A pose in the vendor's frame (quaternion x, y, z, w) in the world frame."""
    x, y, z = position
    qx, qy, qz, qw = quaternion
    if up_axis == "z":
        return (x, y, z), (qx, qy, qz, qw)
    return (x, -z, y), (qx, -qz, qy, qw)


# TODO: use shared.geometry (yaw_from_quaternion) once it is merged; same signature.
def _yaw_from_quaternion(q: npt.ArrayLike) -> float:
    """Yaw of the body x axis, rad CCW from world x, of a quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in np.asarray(q, dtype=float).reshape(4))
    return _yaw(x, y, z, w)


def _yaw(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


_AXIS_ANGLE = {"+x": 0.0, "+y": math.pi / 2, "-x": math.pi, "-y": -math.pi / 2}


# TODO: use shared.geometry (segment_from_pose) once it is merged; same signature.
def _segment_from_pose(
    position: npt.ArrayLike, yaw: float, span_m: float, axis: SegmentAxis
) -> np.ndarray:
    """The body's two formation points (2, 3): centred on ``position``, ``span_m``
    apart along ``axis`` turned by ``yaw``, in the xy plane at the body's z.
    """
    p = np.asarray(position, dtype=float).reshape(3)
    first, second = _segment(float(p[0]), float(p[1]), float(p[2]), yaw, span_m, axis)
    return np.array([first, second])


def _segment(
    x: float, y: float, z: float, yaw: float, span_m: float, axis: str
) -> tuple[Vec3, Vec3]:
    heading = yaw + _AXIS_ANGLE[axis]
    hx = 0.5 * span_m * math.cos(heading)
    hy = 0.5 * span_m * math.sin(heading)
    return (x - hx, y - hy, z), (x + hx, y + hy, z)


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
    yaw = _yaw(qx, qy, qz, qw)
    return to_json(
        {
            "v": 1,
            "body": spec.id,
            "frame_seq": frame_seq,
            "stamp_ns": stamp_ns,
            "position": verdict.position,
            "quaternion": verdict.quaternion,
            "yaw": yaw,
            "segment": _segment(x, y, z, yaw, spec.span_m, spec.axis),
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
