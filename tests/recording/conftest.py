"""Messages of every recorded model, on their keys."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from pydantic import BaseModel

from shared.keys import Keys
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

Samples = Callable[[int], list[tuple[str, BaseModel]]]


def _pose(body: str, i: int) -> BodyPose:
    return BodyPose(
        body=body,
        frame_seq=i,
        stamp_ns=1_700_000_000_000_000_000 + i,
        position=(0.1 * i, 2.0, 1.0),
        quaternion=(0.0, 0.0, 0.0, 1.0),
        yaw=0.01 * i,
        segment=((0.0, 2.0, 1.0), (0.0, 2.5, 1.0)),
        tracked=True,
        quality="ok",
    )


def samples_for(keys: Keys, i: int) -> list[tuple[str, BaseModel]]:
    """One message of each model, numbered ``i``: a frame of two bodies first, then each
    body's own pose, as mocap ingestion sends them."""
    stamp = 1_700_000_000_000_000_000 + i
    poses = [_pose("d1", i), _pose("pointer", i)]
    return [
        (keys.mocap_frame(), MocapFrame(frame_seq=i, stamp_ns=stamp, source="test", bodies=poses)),
        (keys.body_pose("d1"), poses[0]),
        (keys.body_pose("pointer"), poses[1]),
        (
            keys.command("d1"),
            FlightCommand(
                drone="d1", seq=i, stamp_ns=stamp, mode="move", u=(0.5, 0, 0, -0.25), source="t"
            ),
        ),
        (
            keys.telemetry("d1"),
            Telemetry(drone="d1", stamp_ns=stamp, link="ok", battery_pct=80, navdata_seq=i),
        ),
        (
            keys.formation_status("d2"),
            FormationStatus(drone="d2", stamp_ns=stamp, revision=1, state="tracking"),
        ),
        (
            keys.formation("d2"),
            FormationAssignment(
                drone="d2",
                revision=i + 1,
                spec=FormationSpec(master="d1", shape="square"),
                assigned_at_ns=stamp,
                assigned_by="test",
            ),
        ),
        (
            keys.sim_truth(),
            SimTruth(
                stamp_ns=stamp,
                bodies=[BodyTruth(body="d1", position=(0, 0, 1), velocity=(0, 0, 0), yaw=0)],
            ),
        ),
    ]


@pytest.fixture
def samples() -> Samples:
    """``samples(i)``: one message of each model under the default prefix."""
    return lambda i: samples_for(Keys(), i)
