"""``wingman mocap --source replay FILE.mcap``: a recording's poses, through ingestion again."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shared.bus import Bus
from shared.keys import Keys
from shared.models import BodyPose, FlightCommand, MocapFrame
from shared.recording import FlightRecorder
from tests.support.procs import wait_for

pytestmark = pytest.mark.integration

T0 = 1_700_000_000_000_000_000
FRAMES = 40
#: The recorded frames' receipt times, ms after the first: 20 ms apart, and one gap.
OFFSETS_MS = [20 * i + (100 if i >= 30 else 0) for i in range(FRAMES)]
#: d2 is occluded from this frame on.
D2_LOST_AT = 25
SPEED = 2.0


def recorded_pose(body: str, i: int, *, tracked: bool = True) -> BodyPose:
    yaw = 0.02 * i
    return BodyPose(
        body=body,
        frame_seq=1000 + i,
        stamp_ns=T0 + OFFSETS_MS[i] * 1_000_000,
        position=(0.5 + 0.003 * i, 1.0 - 0.002 * i, 1.2 + (0.5 if body == "d1" else 0.0)),
        quaternion=(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
        yaw=yaw,
        segment=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),  # recomputed from the fleet file
        tracked=tracked,
        quality="ok" if tracked else "stale",
    )


@pytest.fixture
def recording(tmp_path: Path) -> tuple[Path, dict[str, list[BodyPose]]]:
    """A recording made under another prefix: poses, frames and a command per frame."""
    keys = Keys(prefix="lab")
    path = tmp_path / "flight.mcap"
    poses: dict[str, list[BodyPose]] = {"d1": [], "d2": [], "pointer": []}
    with FlightRecorder(path, keys=keys) as rec:
        for i in range(FRAMES):
            frame = [
                recorded_pose("d1", i),
                recorded_pose("d2", i, tracked=i < D2_LOST_AT),
                recorded_pose("pointer", i),
            ]
            log_ns = T0 + OFFSETS_MS[i] * 1_000_000 + 300_000  # the recorder got it 0.3 ms on
            for pose in frame:
                poses[pose.body].append(pose)
                rec.write(keys.body_pose(pose.body), pose.model_dump_json().encode(), log_ns)
            mocap_frame = MocapFrame(
                frame_seq=1000 + i, stamp_ns=frame[0].stamp_ns, source="optitrack", bodies=frame
            )
            rec.write(keys.mocap_frame(), mocap_frame.model_dump_json().encode(), log_ns + 1)
            command = FlightCommand(drone="d1", seq=i, stamp_ns=log_ns, mode="hover", source="t")
            rec.write(keys.command("d1"), command.model_dump_json().encode(), log_ns + 2)
    return path, poses


def test_mcap_replay_republishes_the_recorded_poses_with_their_timing(
    bus: Bus, replay_file, recording
) -> None:
    path, recorded = recording
    got: dict[str, list[BodyPose]] = {"d1": [], "d2": [], "pointer": []}
    bus.subscribe(bus.keys.body_pose("*"), BodyPose, lambda p: got[p.body].append(p))
    replay_file(path, "--speed", str(SPEED))
    wait_for(lambda: all(len(got[b]) >= FRAMES for b in got), what="a pose of every body per frame")
    for body in ("d1", "pointer"):
        replayed = got[body][:FRAMES]
        for before, after in zip(recorded[body], replayed, strict=True):
            assert after.tracked and after.quality == "ok"
            assert after.position == before.position
            np.testing.assert_allclose(after.quaternion, before.quaternion, atol=1e-15)
            assert after.yaw == pytest.approx(before.yaw)
        # Ingestion's own frame numbers and receipt stamps, not the recording's.
        assert [p.frame_seq for p in replayed] == list(range(1, FRAMES + 1))
        assert replayed[0].stamp_ns > T0
    # The fleet file's segment for the pointer: 0.5 m along its +x, centred on it.
    first = got["pointer"][0]
    np.testing.assert_allclose(
        np.subtract(first.segment[1], first.segment[0]), (0.5, 0.0, 0.0), atol=1e-12
    )
    # d2 was tracked until it was occluded, and is stale from that very frame again.
    d2 = got["d2"][:FRAMES]
    assert all(p.tracked for p in d2[:D2_LOST_AT])
    assert [(p.tracked, p.quality) for p in d2[D2_LOST_AT:]] == [(False, "stale")] * (
        FRAMES - D2_LOST_AT
    )
    # Original timing at --speed 2: 880 ms recorded (with the 100 ms gap), 440 ms replayed.
    # A frame is never put before its time, so only the upper bound needs slack for load.
    stamps = [p.stamp_ns for p in got["d1"][:FRAMES]]
    span = (stamps[-1] - stamps[0]) / 1e9
    assert 0.43 < span < 0.8, span
