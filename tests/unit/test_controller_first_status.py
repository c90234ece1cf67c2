"""A controller's first status under a new assignment carries numbers, never a made-up |T| = 0.

Before the fix, a timer tick that came between the assignment and the first
mocap frame published ``tracking`` with the status model's defaults (T = 0,
|T| = 0, θ = 0), so a report's initial |T| read 0 and its overshoot was lost.
Driven here on a fake clock, without Zenoh.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest

from services.controller.loop import Controller
from shared.fleet import Fleet
from shared.geometry import SegmentAxis, segment_from_pose
from shared.keys import Keys
from shared.models import (
    BodyPose,
    FormationAssignment,
    FormationSpec,
    FormationStatus,
    MocapFrame,
    Telemetry,
)


class _Publisher:
    def __init__(self, sink: list[Any]) -> None:
        self.sink = sink

    def put(self, message: Any) -> None:
        self.sink.append(message)


class _Bus:
    def __init__(self) -> None:
        self.keys = Keys("t")
        self.sent: dict[str, list[Any]] = {}

    def publisher(self, key: str, **_: Any) -> _Publisher:
        return _Publisher(self.sent.setdefault(key, []))


def _pose(
    body: str, seq: int, position: tuple[float, float, float], yaw: float, axis: SegmentAxis
) -> BodyPose:
    segment = segment_from_pose(position, yaw, 0.5, axis)
    return BodyPose(
        body=body,
        frame_seq=seq,
        stamp_ns=time.time_ns(),
        position=position,
        quaternion=(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
        yaw=yaw,
        segment=(tuple(segment[0]), tuple(segment[1])),
        tracked=True,
        quality="ok",
    )


def test_no_status_before_the_first_result_of_an_assignment() -> None:
    fleet = Fleet.model_validate(
        {
            "drones": [{"id": "d1", "address": "127.0.1.1"}],
            "bodies": [{"id": "pointer"}],
        }
    )
    now = [10_000_000_000]
    bus = _Bus()
    controller = Controller(bus, fleet, "d1", clock_ns=lambda: now[0])  # type: ignore[arg-type]  # a bus that records puts
    statuses: list[FormationStatus] = bus.sent[bus.keys.formation_status("d1")]

    def frame(seq: int) -> None:
        poses = [
            _pose("pointer", seq, (0.0, 0.0, 1.0), 0.0, "+x"),
            _pose("d1", seq, (0.0, 1.0, 1.0), -math.pi / 2, "+y"),
        ]
        controller.on_frame(
            MocapFrame(frame_seq=seq, stamp_ns=poses[0].stamp_ns, source="test", bodies=poses)
        )

    controller.on_telemetry(Telemetry(drone="d1", stamp_ns=time.time_ns(), flying=True, link="ok"))
    frame(1)
    assert all(s.state == "idle" for s in statuses)
    assignment = FormationAssignment(
        drone="d1",
        revision=1,
        spec=FormationSpec(master="pointer", shape="rectangle", distance_m=2.0),
        assigned_at_ns=time.time_ns(),
        assigned_by="test",
    )
    controller.assignments.put(assignment.model_dump_json().encode())
    before = len(statuses)
    now[0] += 20_000_000  # the timer ticks before the next mocap frame
    controller.tick(frame=False)
    assert len(statuses) == before, "a status with no result of the new assignment"
    now[0] += 1_000_000
    frame(2)
    first = statuses[before]
    assert first.revision == 1 and first.state == "tracking"
    assert first.distance_m == pytest.approx(1.0, abs=1e-6)
