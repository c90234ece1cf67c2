"""What the REST API accepts and returns, beyond the shared message models."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

from shared.fleet import BodyConfig, ControlConfig, DroneConfig
from shared.models import (
    BodyPose,
    FlightCommand,
    FormationAssignment,
    FormationSpec,
    FormationStatus,
    MocapStatus,
    Side,
    Telemetry,
)
from shared.models.base import BodyId, Vec3


class Out(BaseModel):
    """Base of the response models."""

    model_config = ConfigDict(extra="forbid")


# --- errors -------------------------------------------------------------------------------


class ErrorItem(Out):
    """One problem: where it is and what is wrong."""

    loc: list[str | int] = Field(description="path to the input at fault, e.g. ['body', 'side']")
    msg: str = Field(description="what is wrong, in words")
    type: str = Field(description="a stable code for the kind of problem")


class ErrorBody(Out):
    """Every error response."""

    detail: list[ErrorItem]


# --- formations ---------------------------------------------------------------------------


#: A FormationSpec as a client sends it: an object, validated as a FormationSpec once the
#: spans it leaves out are filled from the fleet file (``formation_graph.changes_from``),
#: so that a broken rule can name the master's span.
SpecIn = Annotated[dict[str, Any], WithJsonSchema(FormationSpec.model_json_schema())]


class BatchItem(BaseModel):
    """One drone of a batch: its new spec, or null to clear it."""

    model_config = ConfigDict(extra="forbid")

    drone: BodyId
    spec: SpecIn | None = Field(description="the formation to hold; null clears it")


class WarningOut(Out):
    """Allowed, but worth a second look."""

    loc: list[str | int]
    msg: str


class FormationNode(Out):
    """A body in the formation graph, with the slaves that follow it."""

    body: str
    kind: Literal["drone", "body"]
    side: Side | None = Field(default=None, description="its side of its master; null for a root")
    shape: str | None = Field(default=None, description="its shape; null for a root")
    revision: int | None = Field(default=None, description="its assignment's revision")
    slaves: list[FormationNode] = Field(default_factory=list)


class FormationGraph(Out):
    """Every assignment, as chains from the roots."""

    roots: list[FormationNode] = Field(description="trees, one per body that follows nothing")
    chains: list[list[str]] = Field(description="every root -> ... -> last-slave path")
    depth: int = Field(ge=0, description="links in the longest chain")
    unassigned: list[str] = Field(description="fleet drones that neither follow nor lead")
    assignments: dict[str, FormationAssignment]


class ChangeOut(Out):
    """What a request does (or would do) to one drone."""

    drone: str
    action: Literal["set", "clear", "unchanged"]
    revision: int | None = Field(description="the revision after the change, if it has one")
    assignment: FormationAssignment | None = Field(
        description="the assignment after the change (a dry run shows revision it would get)"
    )


class GoalOut(Out):
    """One slave's goal segment p1 -> p2 (m, world ENU), from its master's latest pose."""

    drone: str
    master: str
    segment: tuple[Vec3, Vec3] = Field(description="the goal p1 -> p2, m, world ENU")
    master_segment: tuple[Vec3, Vec3] = Field(
        description="the master's O -> p it was computed from, m, world ENU"
    )
    master_frame_seq: int = Field(ge=0, description="the frame of the master's pose")


class FormationPlanOut(Out):
    """The result of a batch, or of a dry run."""

    dry_run: bool
    applied: bool
    changes: list[ChangeOut]
    warnings: list[WarningOut]
    graph: FormationGraph
    goals: list[GoalOut] = Field(
        default_factory=list,
        description="every slave's goal in the resulting graph, from its master's latest "
        "tracked pose (a slave whose master is not tracked has none)",
    )


# --- drones -------------------------------------------------------------------------------


class PoseSeen(Out):
    message: BodyPose
    age_s: float = Field(ge=0, description="s since this API received it")


class TelemetrySeen(Out):
    message: Telemetry
    age_s: float = Field(ge=0, description="s since this API received it")


class MocapSeen(Out):
    message: MocapStatus
    age_s: float = Field(ge=0, description="s since this API received it")


class StatusSeen(Out):
    message: FormationStatus
    age_s: float = Field(ge=0, description="s since this API received it")


class ServiceOut(Out):
    """A process that holds a liveliness token."""

    role: str
    id: str
    key: str
    alive_for_s: float = Field(ge=0, description="s since this API first saw the token")


class DroneOut(Out):
    """One drone: its configuration and everything the API last heard of it."""

    id: str
    config: DroneConfig
    pose: PoseSeen | None
    telemetry: TelemetrySeen | None
    formation_status: StatusSeen | None
    formation: FormationAssignment | None
    services: list[ServiceOut]


class CommandOut(Out):
    """The commands sent, and the drones of a fleet command that were not sent one."""

    sent: list[FlightCommand]
    not_sent: list[ErrorItem] = Field(
        default_factory=list,
        description="each drone refused and why (its gateway is not running, or link lost)",
    )


class FleetOut(Out):
    """The fleet file's bodies and every live service."""

    drones: list[DroneConfig]
    bodies: list[BodyConfig]
    services: list[ServiceOut]
    zenoh_ready: bool
    control: ControlConfig = Field(description="the fleet's control defaults (tolerances, ...)")
    token_required: bool = Field(description="mutating routes need a bearer token")


# --- health -------------------------------------------------------------------------------


class Health(Out):
    status: Literal["ok"] = "ok"


class Readiness(Out):
    ready: bool
    zenoh: bool = Field(description="the Zenoh session is up")
    store: bool = Field(description="the SQLite store answers")
