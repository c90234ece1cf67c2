"""Which model a key carries, and how that model is described inside an MCAP file.

A channel whose key has a known model gets a schema: the model's pydantic JSON
schema (``model_json_schema()``), encoding ``jsonschema``, named
``wingman.<Model>``. Every message is the JSON payload exactly as it was on the
wire, message encoding ``json``. Keys without a known model (``mocap/status``,
anything a later issue adds) are recorded on channels with no schema (schema id 0).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import zenoh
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

#: MCAP schema encoding of every Wingman schema.
SCHEMA_ENCODING = "jsonschema"
#: MCAP message encoding of every Wingman channel.
MESSAGE_ENCODING = "json"
#: Schema names are this prefix and the model's class name.
SCHEMA_NAME_PREFIX = "wingman."

#: (pattern of the key space, its model); patterns are built from a Keys so that
#: the prefix is the fleet's.
_KEY_MODELS: tuple[tuple[Callable[[Keys], str], type[BaseModel]], ...] = (
    (lambda k: k.body_pose("*"), BodyPose),
    (lambda k: k.mocap_frame(), MocapFrame),
    (lambda k: k.mocap_status(), MocapStatus),
    (lambda k: k.command("*"), FlightCommand),
    (lambda k: k.telemetry("*"), Telemetry),
    (lambda k: k.formation_status("*"), FormationStatus),
    (lambda k: k.formation("*"), FormationAssignment),
    (lambda k: k.sim_truth(), SimTruth),
    (lambda k: k.sim_pointer_set(), PointerSet),
)

#: Every recorded model by its schema name, for readers.
MODELS_BY_SCHEMA_NAME: dict[str, type[BaseModel]] = {
    f"{SCHEMA_NAME_PREFIX}{model.__name__}": model for _, model in _KEY_MODELS
}

#: The field that is a model's own time stamp, when it is not ``stamp_ns``.
_STAMP_FIELDS: dict[type[BaseModel], str] = {FormationAssignment: "assigned_at_ns"}


@cache
def _patterns(keys: Keys) -> tuple[tuple[zenoh.KeyExpr, type[BaseModel]], ...]:
    return tuple((zenoh.KeyExpr(pattern(keys)), model) for pattern, model in _KEY_MODELS)


def model_for_key(key: str, keys: Keys) -> type[BaseModel] | None:
    """The model published on ``key`` under ``keys``'s prefix, or None if none is known."""
    try:
        expr = zenoh.KeyExpr(key)
    except zenoh.ZError:
        return None
    for pattern, model in _patterns(keys):
        if pattern.intersects(expr):
            return model
    return None


def stamp_field(model: type[BaseModel]) -> str | None:
    """The name of ``model``'s own time stamp (ns since the epoch), if it has one."""
    name = _STAMP_FIELDS.get(model, "stamp_ns")
    return name if name in model.model_fields else None


@dataclass(frozen=True)
class SchemaRecord:
    """What an MCAP Schema record holds for one model."""

    name: str
    encoding: str
    data: bytes


@cache
def schema_for_model(model: type[BaseModel]) -> SchemaRecord:
    """The MCAP schema of ``model``: its JSON schema, compact, keys sorted."""
    data = json.dumps(model.model_json_schema(), sort_keys=True, separators=(",", ":"))
    return SchemaRecord(
        name=f"{SCHEMA_NAME_PREFIX}{model.__name__}",
        encoding=SCHEMA_ENCODING,
        data=data.encode(),
    )


def model_for_schema_name(name: str) -> type[BaseModel] | None:
    """The model a schema name (``wingman.BodyPose``) stands for, if known."""
    return MODELS_BY_SCHEMA_NAME.get(name)
