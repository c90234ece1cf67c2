"""Which model each key carries, and the schema it is recorded with."""

from __future__ import annotations

import json

import pytest
from pydantic import BaseModel

from shared.keys import Keys
from shared.models import (
    BodyPose,
    FlightCommand,
    FormationAssignment,
    FormationStatus,
    MocapFrame,
    MocapStatus,
    PointerSet,
    SimTruth,
    Telemetry,
)
from shared.recording.schemas import (
    SCHEMA_ENCODING,
    model_for_key,
    model_for_schema_name,
    schema_for_model,
    stamp_field,
)


@pytest.mark.parametrize(
    ("key", "model"),
    [
        ("wingman/bodies/d1/pose", BodyPose),
        ("wingman/bodies/pointer/pose", BodyPose),
        ("wingman/mocap/frame", MocapFrame),
        ("wingman/mocap/status", MocapStatus),
        ("wingman/drones/d3/cmd", FlightCommand),
        ("wingman/drones/d3/telemetry", Telemetry),
        ("wingman/drones/d3/formation/status", FormationStatus),
        ("wingman/formations/d2", FormationAssignment),
        ("wingman/sim/truth", SimTruth),
        ("wingman/sim/pointer/set", PointerSet),
    ],
)
def test_every_key_of_the_key_space_has_its_model(key: str, model: type) -> None:
    assert model_for_key(key, Keys()) is model


@pytest.mark.parametrize(
    "key",
    [
        "wingman/alive/record/host",
        "wingman/drones/d1/cmd/extra",
        "wingman/formations/d1/more",
        "other/bodies/d1/pose",
        "not a//valid key",
    ],
)
def test_other_keys_have_none(key: str) -> None:
    assert model_for_key(key, Keys()) is None


def test_the_prefix_is_the_fleets() -> None:
    assert model_for_key("lab/a/bodies/d1/pose", Keys("lab/a")) is BodyPose
    assert model_for_key("wingman/bodies/d1/pose", Keys("lab/a")) is None


MODELS = [BodyPose, MocapFrame, FlightCommand, Telemetry, FormationStatus, FormationAssignment]


@pytest.mark.parametrize("model", [*MODELS, SimTruth, PointerSet])
def test_schemas_are_the_models_json_schemas(model: type[BaseModel]) -> None:
    schema = schema_for_model(model)
    assert schema.encoding == SCHEMA_ENCODING == "jsonschema"
    assert json.loads(schema.data) == model.model_json_schema()
    assert model_for_schema_name(schema.name) is model


def test_stamp_fields() -> None:
    assert stamp_field(BodyPose) == "stamp_ns"
    assert stamp_field(FormationAssignment) == "assigned_at_ns"
