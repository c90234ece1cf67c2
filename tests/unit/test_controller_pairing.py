"""The controller pairs the own and the master pose of one mocap frame, never of two.

Driven in process with a stub bus: frames holding the bodies the test chooses
are fed to ``on_frame``, and the commands it would publish are recorded.
"""

from __future__ import annotations

import math
import time

from services.controller.loop import Controller
from shared.fleet import Fleet
from shared.geometry import SegmentAxis, segment_from_pose
from shared.keys import Keys
from shared.models import (
    BodyPose,
    FlightCommand,
    FormationAssignment,
    FormationSpec,
    MocapFrame,
    Telemetry,
)


class Recorder:
    def __init__(self) -> None:
        self.sent: list[object] = []

    def put(self, message: object) -> None:
        self.sent.append(message)


class StubBus:
    keys = Keys()

    def __init__(self) -> None:
        self.publishers: dict[str, Recorder] = {}

    def publisher(self, key: str, **_: object) -> Recorder:
        return self.publishers.setdefault(key, Recorder())


FLEET = Fleet.model_validate(
    {
        "drones": [{"id": "d1", "address": "127.0.1.1"}],
        "bodies": [{"id": "pointer"}],
        "control": {"control_rate_hz": 1000},
    }
)


def pose(body: str, seq: int, position: tuple[float, float, float], yaw: float, axis: SegmentAxis):
    seg = segment_from_pose(position, yaw, 0.5, axis)
    return BodyPose(
        body=body,
        frame_seq=seq,
        stamp_ns=10**18 + seq * 10**7,
        position=position,
        quaternion=(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
        yaw=yaw,
        segment=(tuple(seg[0]), tuple(seg[1])),
        tracked=True,
        quality="ok",
    )


def test_a_command_waits_for_both_poses_of_its_frame() -> None:
    bus = StubBus()
    clock = [0]
    c = Controller(bus, FLEET, "d1", clock_ns=lambda: clock[0])  # type: ignore[arg-type]  # a bus that records puts
    spec = FormationSpec(master="pointer", shape="rectangle", distance_m=2.0)
    a = FormationAssignment(drone="d1", revision=1, spec=spec, assigned_at_ns=1, assigned_by="t")
    c.assignments.put(a.model_dump_json().encode())
    c.on_telemetry(Telemetry(drone="d1", stamp_ns=time.time_ns(), link="ok", flying=True))
    sent = bus.publishers[bus.keys.command("d1")].sent

    def moves() -> list[int]:
        return [x.frame_seq for x in sent if x.mode == "move"]  # type: ignore[attr-defined]  # FlightCommands

    def frame(seq: int, bodies: tuple[str, ...]) -> None:
        clock[0] += 10_000_000
        poses = [
            pose("d1", seq, (0.0, 1.5, 1.0), -math.pi / 2, "+y")
            if body == "d1"
            else pose("pointer", seq, (0.0, 0.0, 1.0), 0.0, "+x")
            for body in bodies
        ]
        c.on_frame(
            MocapFrame(frame_seq=seq, stamp_ns=10**18 + seq * 10**7, source="t", bodies=poses)
        )

    frame(1, ("d1", "pointer"))
    assert moves() == [1]
    frame(2, ("pointer",))  # d1 missing from frame 2: its pose of frame 1 is not paired
    assert moves() == [1]
    frame(3, ("d1",))  # the pointer missing from frame 3: nor is the pointer's of frame 2
    assert moves() == [1]
    frame(4, ("pointer", "d1"))  # either order within the frame
    frame(5, ("d1", "pointer"))
    assert moves() == [1, 4, 5]
    frame(3, ("d1", "pointer"))  # an old frame delivered late: nothing new
    assert moves() == [1, 4, 5]
    assert all(isinstance(x, FlightCommand) for x in sent)
