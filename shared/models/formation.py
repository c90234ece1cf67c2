"""Formations: what a slave is asked to hold, and how well it holds it."""

from __future__ import annotations

import math
from typing import Literal, Self

from pydantic import Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from shared.geometry import FormationShape, Side
from shared.models.base import BodyId, Message, StampNs, Vec3

FormationShapeName = Literal["rectangle", "square", "trapezoid"]
Law = Literal["paper", "default", "predictive"]
FormationState = Literal["idle", "tracking", "holding", "failsafe_hover", "landing"]

#: Two lengths closer than this are equal, m.
LENGTH_EPS_M = 1e-6


class FormationSpec(Message):
    """The geometry a slave holds behind its master.

    Seen from above, the master's segment O -> p and the slave's goal segment
    p1 -> p2 form the named shape: the goal lies ``distance_m`` (L) to the
    master's left or right, on the master's perpendicular bisector.
    """

    master: BodyId = Field(description="the body to follow: the pointer or another drone")
    shape: FormationShapeName = Field(
        description="rectangle (Lq = Lp), square (L = Lp = Lq) or isosceles trapezoid (Lq != Lp)"
    )
    distance_m: float | None = Field(
        default=None,
        description="L, m: distance from the master's segment to the goal segment. "
        "A square defaults it to master_span_m.",
    )
    master_span_m: float = Field(default=0.5, description="Lp, m: length of the master's O -> p")
    slave_span_m: float | None = Field(
        default=None,
        description="Lq, m: length of the slave's goal segment. "
        "A rectangle or square defaults it to master_span_m.",
    )
    side: Side = Field(default="left", description="which side of the master the slave holds")
    altitude_offset_m: float = Field(
        default=0.0, description="m, goal height above the master's segment"
    )
    position_tolerance_m: float = Field(
        default=0.1, description="Delta, m: converged once |T| <= Delta"
    )
    yaw_tolerance_deg: float = Field(
        default=3.0, description="delta, deg: converged once |theta| <= delta"
    )
    law: Law = Field(
        default="default",
        description="'paper' (Eq. 8), 'default' (ours) or 'predictive' (ours, MPC)",
    )

    @model_validator(mode="after")
    def _shape_rules(self) -> Self:
        problems: list[tuple[str, str]] = []
        for name in ("distance_m", "master_span_m", "slave_span_m", "position_tolerance_m"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                problems.append((name, f"{name} must be a positive finite length, got {value}"))
        if not (math.isfinite(self.yaw_tolerance_deg) and 0 < self.yaw_tolerance_deg < 180):
            problems.append(
                (
                    "yaw_tolerance_deg",
                    f"yaw_tolerance_deg must be in (0, 180), got {self.yaw_tolerance_deg}",
                )
            )
        if not problems:
            problems = self._shape_problems()
        if problems:
            raise ValidationError.from_exception_data(
                type(self).__name__,
                [
                    InitErrorDetails(
                        type=PydanticCustomError("formation_shape", message),
                        loc=(field,),
                        input=getattr(self, field),
                    )
                    for field, message in problems
                ],
            )
        # Fill the defaults so that what is stored and sent is explicit.
        lp = self.master_span_m
        object.__setattr__(
            self, "slave_span_m", lp if self.slave_span_m is None else self.slave_span_m
        )
        if self.distance_m is None:
            object.__setattr__(self, "distance_m", lp)
        return self

    def _shape_problems(self) -> list[tuple[str, str]]:
        """One (field, message) per broken shape rule."""
        lp = self.master_span_m
        lq = lp if self.slave_span_m is None else self.slave_span_m
        problems: list[tuple[str, str]] = []
        if self.shape == "square":
            length = lp if self.distance_m is None else self.distance_m
            if abs(length - lp) > LENGTH_EPS_M:
                problems.append(
                    (
                        "distance_m",
                        f"a square needs distance_m = master_span_m (L = Lp), "
                        f"got L={length}, Lp={lp}",
                    )
                )
            if abs(lq - lp) > LENGTH_EPS_M:
                problems.append(
                    (
                        "slave_span_m",
                        f"a square needs slave_span_m = master_span_m (Lq = Lp), "
                        f"got Lq={lq}, Lp={lp}",
                    )
                )
            return problems
        if self.distance_m is None:
            problems.append(("distance_m", f"a {self.shape} needs distance_m (L)"))
        if self.shape == "rectangle" and abs(lq - lp) > LENGTH_EPS_M:
            problems.append(
                (
                    "slave_span_m",
                    f"a rectangle needs slave_span_m = master_span_m (Lq = Lp), "
                    f"got Lq={lq}, Lp={lp}",
                )
            )
        if self.shape == "trapezoid" and self.slave_span_m is None:
            problems.append(
                (
                    "slave_span_m",
                    "a trapezoid needs slave_span_m (Lq) different from Lp"
                    + (f" = {lp}" if "master_span_m" in self.model_fields_set else ""),
                )
            )
        elif self.shape == "trapezoid" and abs(lq - lp) <= LENGTH_EPS_M:
            problems.append(
                (
                    "slave_span_m",
                    f"a trapezoid needs slave_span_m different from master_span_m "
                    f"(Lq != Lp), got Lq={lq}, Lp={lp}",
                )
            )
        return problems

    @property
    def length_m(self) -> float:
        """L, m (always set once validated)."""
        assert self.distance_m is not None
        return self.distance_m

    @property
    def slave_length_m(self) -> float:
        """Lq, m (always set once validated)."""
        assert self.slave_span_m is not None
        return self.slave_span_m

    @property
    def yaw_tolerance_rad(self) -> float:
        """delta, rad."""
        return math.radians(self.yaw_tolerance_deg)

    @property
    def geometry(self) -> FormationShape:
        """The shape as the pure geometry takes it (L, Lp, Lq in m, side, offset in m)."""
        return FormationShape(
            distance_m=self.length_m,
            master_span_m=self.master_span_m,
            slave_span_m=self.slave_length_m,
            side=self.side,
            altitude_offset_m=self.altitude_offset_m,
        )


class FormationAssignment(Message):
    """A slave's current formation (key ``wingman/formations/{drone}``)."""

    v: Literal[1] = 1
    drone: BodyId = Field(description="the slave")
    revision: int = Field(ge=1, description="rises by one on every change to this drone")
    spec: FormationSpec
    assigned_at_ns: StampNs
    assigned_by: str = Field(description="who made the change (token subject, 'cli', ...)")


class FormationStatus(Message):
    """How well a slave holds its formation (key ``wingman/drones/{drone}/formation/status``)."""

    v: Literal[1] = 1
    drone: BodyId
    stamp_ns: StampNs
    revision: int = Field(ge=0, description="the assignment revision in force; 0 for none")
    state: FormationState
    translation: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="T = p_m - q_m, m, world frame (Eq. 3)"
    )
    distance_m: float = Field(default=0.0, ge=0.0, description="|T|, m")
    theta: float = Field(default=0.0, description="yaw error, rad, CCW (Eq. 4, signed)")
    converged: bool = False
    reason: str = Field(default="", description="why the state is what it is")
    frame_seq: int | None = Field(default=None, ge=0)
    command_rate_hz: float | None = Field(
        default=None,
        ge=0,
        description="commands a second over the last 2 s; null until the controller has "
        "commanded for a whole window (idle, or just started)",
    )
    lagging: bool = Field(
        default=False,
        description="command_rate_hz is more than 5 % below the control rate: the "
        "controller falls behind (an overloaded host, or mocap frames missing)",
    )
