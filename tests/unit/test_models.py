"""The contracts: JSON round trips, strictness, and the formation shape rules."""

from __future__ import annotations

import math

import pytest
from pydantic import BaseModel, ValidationError

from shared.models import (
    BodyPose,
    BodyTruth,
    FlightCommand,
    FormationAssignment,
    FormationSpec,
    FormationStatus,
    MocapFrame,
    SimTruth,
    Telemetry,
)

POSE = BodyPose(
    body="d1",
    frame_seq=7,
    stamp_ns=1_700_000_000_000_000_000,
    position=(1.0, 2.0, 0.5),
    quaternion=(0.0, 0.0, 0.0, 1.0),
    yaw=0.25,
    segment=((1.0, 1.75, 0.5), (1.0, 2.25, 0.5)),
    tracked=True,
    quality="ok",
)
SPEC = FormationSpec(master="pointer", shape="rectangle", distance_m=2.0)

EXAMPLES: list[BaseModel] = [
    POSE,
    MocapFrame(frame_seq=7, stamp_ns=1, source="optitrack", bodies=[POSE]),
    FlightCommand(
        drone="d1",
        seq=3,
        stamp_ns=5,
        mode="move",
        u=(0.1, -1.0, 1.0, 0.0),
        source="controller",
        frame_seq=7,
    ),
    Telemetry(
        drone="d1",
        stamp_ns=9,
        link="ok",
        flying=True,
        battery_pct=80,
        velocity_body=(0.1, 0.0, 0.0),
    ),
    FormationStatus(
        drone="d1",
        stamp_ns=1,
        revision=2,
        state="tracking",
        translation=(0.1, 0.2, 0.0),
        distance_m=0.2236,
        theta=-0.1,
    ),
    FormationAssignment(drone="d1", revision=1, spec=SPEC, assigned_at_ns=3, assigned_by="cli"),
    SimTruth(
        stamp_ns=4, bodies=[BodyTruth(body="d1", position=(0, 0, 1), velocity=(0, 0, 0), yaw=0.0)]
    ),
]


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_json_round_trip(message: BaseModel) -> None:
    again = type(message).model_validate_json(message.model_dump_json())
    assert again == message
    assert again.model_dump()["v"] == 1 if "v" in type(message).model_fields else True


def test_nan_and_inf_are_refused_everywhere() -> None:
    raw = POSE.model_dump()
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValidationError, match="finite"):
            BodyPose.model_validate({**raw, "yaw": bad})
    with pytest.raises(ValidationError):
        BodyPose.model_validate_json(POSE.model_dump_json().replace('"yaw":0.25', '"yaw":NaN'))


def test_command_u_is_bounded() -> None:
    with pytest.raises(ValidationError, match="less than or equal to 1"):
        FlightCommand(drone="d1", seq=1, stamp_ns=1, mode="move", u=(1.5, 0, 0, 0), source="x")
    with pytest.raises(ValidationError):
        FlightCommand(drone="d1", seq=1, stamp_ns=1, mode="move", u=(0, 0, 0), source="x")  # type: ignore[arg-type]  # three components: refused


def test_unknown_fields_and_bad_ids_are_refused() -> None:
    with pytest.raises(ValidationError, match="Extra inputs"):
        BodyPose.model_validate({**POSE.model_dump(), "colour": "red"})
    with pytest.raises(ValidationError, match="pattern"):
        BodyPose.model_validate({**POSE.model_dump(), "body": "d1/../x"})


def test_square_defaults_every_length_to_the_master_span() -> None:
    spec = FormationSpec(master="pointer", shape="square", master_span_m=0.6)
    assert (spec.length_m, spec.slave_length_m) == (0.6, 0.6)
    assert math.isclose(spec.yaw_tolerance_rad, math.radians(3.0))


def test_rectangle_defaults_the_slave_span() -> None:
    spec = FormationSpec(master="d1", shape="rectangle", distance_m=2.0, master_span_m=0.5)
    assert spec.slave_length_m == 0.5


def errors(**kw: object) -> list[tuple[tuple[object, ...], str]]:
    with pytest.raises(ValidationError) as info:
        FormationSpec.model_validate({"master": "pointer", **kw})
    return [(e["loc"], e["msg"]) for e in info.value.errors()]


def test_each_broken_shape_rule_has_its_own_message() -> None:
    found = errors(shape="square", distance_m=2.0, slave_span_m=1.0)
    assert [loc for loc, _ in found] == [("distance_m",), ("slave_span_m",)]
    assert "L = Lp" in found[0][1] and "Lq = Lp" in found[1][1]

    [(loc, msg)] = errors(shape="rectangle", distance_m=2.0, slave_span_m=0.3)
    assert loc == ("slave_span_m",) and "Lq = Lp" in msg

    [(loc, msg)] = errors(shape="trapezoid", distance_m=2.0, slave_span_m=0.5)
    assert loc == ("slave_span_m",) and "Lq != Lp" in msg

    [(loc, msg)] = errors(shape="rectangle")
    assert loc == ("distance_m",) and "needs distance_m" in msg


@pytest.mark.parametrize("field", ["distance_m", "master_span_m", "slave_span_m"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_lengths_must_be_positive_and_finite(field: str, value: float) -> None:
    spec = {"shape": "trapezoid", "distance_m": 2.0, "slave_span_m": 0.8, field: value}
    found = errors(**spec)
    assert found[0][0] == (field,)
