"""From a vendor's rigid body to Wingman's world: axes, yaw, formation segment.

The world is right-handed, z up, metres. OptiTrack Motive streams y up by
default; its frame maps to the world as Motive (x, y, z) -> world (x, -z, y), a
rotation of +90 deg about x, applied alike to positions and to a quaternion's
vector part (so a rigid body defined level in Motive is level in the world).
With ``up_axis='z'`` (Vicon, Qualisys, Motive set to z up) nothing changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from services.mocap.gate import Verdict
from shared.models.pose import BodyPose

UpAxis = Literal["y", "z"]
SegmentAxis = Literal["+x", "-x", "+y", "-y"]


def vendor_to_world(
    position: npt.ArrayLike, quaternion: npt.ArrayLike, up_axis: UpAxis
) -> tuple[np.ndarray, np.ndarray]:
    """A pose in the vendor's frame (quaternion x, y, z, w) in the world frame."""
    p = np.asarray(position, dtype=float).reshape(3)
    q = np.asarray(quaternion, dtype=float).reshape(4)
    if up_axis == "z":
        return p, q
    return np.array([p[0], -p[2], p[1]]), np.array([q[0], -q[2], q[1], q[3]])


# TODO: use shared.geometry (yaw_from_quaternion) once it is merged; same signature.
def _yaw_from_quaternion(q: npt.ArrayLike) -> float:
    """Yaw of the body x axis, rad CCW from world x, of a quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in np.asarray(q, dtype=float).reshape(4))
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
    heading = yaw + _AXIS_ANGLE[axis]
    half = 0.5 * span_m * np.array([math.cos(heading), math.sin(heading), 0.0])
    return np.stack([p - half, p + half])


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


def _vec(a: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in a)


def body_pose(spec: BodySpec, verdict: Verdict, frame_seq: int, stamp_ns: int) -> BodyPose:
    """The ``BodyPose`` to publish for ``verdict`` (already in the world frame, finite)."""
    yaw = _yaw_from_quaternion(verdict.quaternion)
    segment = _segment_from_pose(verdict.position, yaw, spec.span_m, spec.axis)
    # Every number here passed the gate's finiteness test, so skip re-validation:
    # this is the hot path (see bench/mocap_ingest.py).
    return BodyPose.model_construct(
        v=1,
        body=spec.id,
        frame_seq=frame_seq,
        stamp_ns=stamp_ns,
        position=_vec(verdict.position),
        quaternion=_vec(verdict.quaternion),
        yaw=yaw,
        segment=(_vec(segment[0]), _vec(segment[1])),
        tracked=verdict.tracked,
        quality=verdict.quality,
    )
