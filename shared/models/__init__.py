"""The contracts between processes: every message on a Zenoh key is one of these.

Each model carries a schema version ``v``. Positions are metres in the world
frame (right-handed, z up); angles are radians, counter-clockwise; timestamps
are integer nanoseconds. See ``docs/architecture.md`` for the key space.
"""

from shared.geometry import Side
from shared.models.base import Message, Quaternion, Vec3
from shared.models.command import FlightCommand, FlightMode
from shared.models.formation import (
    FormationAssignment,
    FormationShapeName,
    FormationSpec,
    FormationState,
    FormationStatus,
    Law,
)
from shared.models.mocap import MocapStatus
from shared.models.pointer import PointerSet
from shared.models.pose import BodyPose, MocapFrame, PoseQuality
from shared.models.telemetry import LinkState, Telemetry
from shared.models.truth import BodyTruth, SimTruth

__all__ = [
    "BodyPose",
    "BodyTruth",
    "FlightCommand",
    "FlightMode",
    "FormationAssignment",
    "FormationShapeName",
    "FormationSpec",
    "FormationState",
    "FormationStatus",
    "Law",
    "LinkState",
    "Message",
    "MocapFrame",
    "MocapStatus",
    "PointerSet",
    "PoseQuality",
    "Quaternion",
    "Side",
    "SimTruth",
    "Telemetry",
    "Vec3",
]
