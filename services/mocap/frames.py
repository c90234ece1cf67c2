"""From a vendor's rigid body to Wingman's world: axes, yaw, formation segment, wire JSON.

The world is right-handed, z up, metres. OptiTrack Motive streams y up by
default; its frame maps to the world as Motive (x, y, z) -> world (x, -z, y), a
rotation of +90 deg about x, applied alike to positions and to a quaternion's
vector part (so a rigid body defined level in Motive is level in the world).
With ``up_axis='z'`` (Vicon, Qualisys, Motive set to z up) nothing changes.

This is ingestion's hot path (50 bodies at 1 kHz, ``bench/mocap_ingest.py``), so
it works on plain floats (``shared.geometry``'s ``*_floats`` functions), and
:func:`encode_body_poses` serialises plain data rather than building models;
``tests/mocap/test_frames.py`` checks that the bytes are exactly the models' JSON.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import get_args

from pydantic import TypeAdapter
from pydantic_core import to_json
from typing_extensions import TypedDict  # pydantic needs it, not typing's, before Python 3.12

from services.mocap.gate import Verdict
from shared.fleet import Fleet, UpAxis
from shared.geometry import SegmentAxis, segment_from_pose_floats, yaw_from_quaternion_floats
from shared.models.base import Quaternion, Vec3
from shared.models.pose import PoseQuality


def vendor_to_world(
    position: Iterable[float], quaternion: Iterable[float], up_axis: UpAxis
) -> tuple[Vec3, Quaternion]:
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
    #: ``{"v":1,"body":"<id>",``: how every BodyPose of this body begins (see
    #: :func:`encode_body_poses`), written once rather than per frame.
    json_head: bytes = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "json_head", b'{"v":1,"body":' + to_json(self.id) + b",")


def body_specs(fleet: Fleet) -> list[BodySpec]:
    """Every fleet body, drones first."""
    members = list(fleet.drones) + list(fleet.bodies)
    return [BodySpec(m.id, m.mocap_name, m.marker_span_m, m.segment_axis) for m in members]


class _PoseNumbers(TypedDict):
    """The run of BodyPose's fields between ``stamp_ns`` and ``tracked``, typed as in the model."""

    position: Vec3
    quaternion: Quaternion
    yaw: float
    segment: tuple[Vec3, Vec3]


#: pydantic-core's serializer for :class:`_PoseNumbers`, the same types as BodyPose's
#: own fields (knowing them, it beats the untyped ``to_json``: ``docs/benchmarks.md``).
_NUMBERS_JSON = TypeAdapter(_PoseNumbers).serializer.to_json
#: ``,"tracked":…,"quality":…}``: how a BodyPose ends, for each verdict's outcome.
_TAILS: dict[tuple[bool, str], bytes] = {
    (tracked, quality): b"," + to_json({"tracked": tracked, "quality": quality})[1:]
    for tracked in (True, False)
    for quality in get_args(PoseQuality)
}


def encode_body_pose(spec: BodySpec, verdict: Verdict, frame_seq: int, stamp_ns: int) -> bytes:
    """``BodyPose`` JSON for ``verdict`` (see :func:`encode_body_poses`)."""
    return encode_body_poses([(spec, verdict)], frame_seq, stamp_ns)[0]


def encode_body_poses(
    verdicts: Iterable[tuple[BodySpec, Verdict]], frame_seq: int, stamp_ns: int
) -> list[bytes]:
    """``BodyPose`` JSON for each body's verdict in one frame (world frame; every number finite).

    Byte for byte the models' JSON (``model_dump_json``), without building the
    models, and with as little as possible serialised per body, since this runs
    for every body of every frame: the head (``v``, ``body``) is the spec's,
    ``frame_seq`` and ``stamp_ns`` are written once for the whole frame, the
    tail (``tracked``, ``quality``) is one of six constants, and only the
    numbers go through pydantic-core's serializer, the one the models use (so
    each float is written as the model writes it: shortest text that reads
    back as the same float), and faster than Python's own float text
    (``repr``, as a ``%r`` template would use; ``docs/benchmarks.md``).

    Every number is finite: the gate lets nothing else through, and a finite
    pose has a finite yaw and segment.
    """
    stamp = b'"frame_seq":%d,"stamp_ns":%d,' % (frame_seq, stamp_ns)
    numbers_json = _NUMBERS_JSON
    tails = _TAILS
    out = []
    for spec, (_, position, quaternion, tracked, quality, _) in verdicts:
        x, y, z = position
        yaw = yaw_from_quaternion_floats(*quaternion)
        segment = segment_from_pose_floats(x, y, z, yaw, spec.span_m, spec.axis)
        numbers = numbers_json(
            {"position": position, "quaternion": quaternion, "yaw": yaw, "segment": segment}
        )
        out.append(b"".join((spec.json_head, stamp, numbers[1:-1], tails[tracked, quality])))
    return out


def encode_mocap_frame(
    frame_seq: int, stamp_ns: int, source: str, bodies: Sequence[bytes]
) -> bytes:
    """``MocapFrame`` JSON around already-encoded ``BodyPose`` JSON."""
    head = to_json({"v": 1, "frame_seq": frame_seq, "stamp_ns": stamp_ns, "source": source})
    return head[:-1] + b',"bodies":[' + b",".join(bodies) + b"]}"
