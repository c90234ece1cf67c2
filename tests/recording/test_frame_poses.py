"""A MocapFrame's bodies as each body's own pose: cut from the bytes, and recorded."""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from services.mocap.frames import BodySpec, encode_body_poses, encode_mocap_frame
from services.mocap.gate import Verdict
from shared.keys import Keys
from shared.models import BodyPose, FlightCommand
from shared.recording import read_messages
from shared.recording.frame_poses import frame_poses
from shared.recording.writer import FRAMED_NS, FlightRecorder

T0 = 1_700_000_000_000_000_000
KEYS = Keys()


def ingested(ids: list[str], seq: int = 7, stamp: int = T0) -> tuple[bytes, list[bytes]]:
    """A frame and its bodies' poses, as mocap ingestion writes them."""
    judged = [
        (
            BodySpec(body, f"rb-{body}", 0.4, "+y"),
            Verdict(body, (0.5 * i, -1.25, 1.0), (0.0, 0.0, 0.0, 1.0), i % 3 != 2, "ok", 0),
        )
        for i, body in enumerate(ids)
    ]
    poses = encode_body_poses(judged, seq, stamp)
    return encode_mocap_frame(seq, stamp, "optitrack", poses), poses


@given(st.lists(st.from_regex(r"[A-Za-z0-9_.-]{1,12}", fullmatch=True), max_size=12))
def test_an_ingested_frame_is_cut_into_exactly_its_poses(ids: list[str]) -> None:
    frame, poses = ingested(ids)
    assert frame_poses(frame) == list(zip(ids, poses, strict=True))


def test_a_frame_in_another_layout_is_parsed(samples) -> None:
    frame = samples(3)[0][1]  # a MocapFrame of d1 and the pointer
    spaced = json.dumps(json.loads(frame.model_dump_json()), indent=2).encode()
    got = frame_poses(spaced)
    assert [body for body, _ in got] == ["d1", "pointer"]
    assert [BodyPose.model_validate_json(p) for _, p in got] == frame.bodies


def test_what_is_not_a_frame_gives_no_poses() -> None:
    assert frame_poses(b"") == []
    assert frame_poses(b"not json") == []
    assert frame_poses(b'{"bodies": 3}') == []
    assert frame_poses(b"[1, 2]") == []
    assert frame_poses(b'{"v":1,"bodies":[]}') == []
    assert frame_poses(b'{"bodies":[{"no":"body"}, 4]}') == []


def recorded(path: Path) -> list[tuple[str, int, bytes]]:
    return [(m.key, m.log_time_ns, m.data) for m in read_messages(path)]


def test_the_recorder_writes_a_frames_bodies_on_their_pose_keys(tmp_path: Path) -> None:
    """Each body once, from the frame; what its own key brings while frames come is in
    already; once frames stop, the pose keys are written as heard."""
    path = tmp_path / "run.mcap"
    frame, poses = ingested(["d1", "pointer"])
    _, late_poses = ingested(["d1", "pointer"], seq=8, stamp=T0 + 1)
    with FlightRecorder(path) as rec:
        assert rec.write(KEYS.mocap_frame(), frame, T0)
        assert rec.write(KEYS.body_pose("d1"), poses[0], T0 + 1)  # in the frame
        assert rec.write(KEYS.body_pose("pointer"), poses[1], T0 + 2)  # in the frame
        assert rec.poses_in_frames(T0 + FRAMED_NS - 1)
        assert not rec.poses_in_frames(T0 + FRAMED_NS)
        after = T0 + FRAMED_NS
        assert rec.write(KEYS.body_pose("d1"), late_poses[0], after)  # frames stopped
        assert rec.stats.in_frames == 2
        assert rec.stats.written[KEYS.body_pose("d1")] == 2
        # Each body's derived Foxglove messages too, as for a pose heard on its key.
        assert rec.stats.derived == {"/wingman/tf": 2, "/wingman/scene": 2}
    assert sorted(recorded(path)) == sorted(
        [
            (KEYS.mocap_frame(), T0, frame),
            (KEYS.body_pose("d1"), T0, poses[0]),
            (KEYS.body_pose("pointer"), T0, poses[1]),
            (KEYS.body_pose("d1"), after, late_poses[0]),
        ]
    )


def test_a_frame_naming_no_key_derives_nothing(tmp_path: Path) -> None:
    """A body id that is not a key's chunk (a wildcard, a slash) is not written as a key,
    and a frame with no usable body leaves the pose keys as they are heard."""
    path = tmp_path / "run.mcap"
    good, _ = ingested(["d1"])
    bad = good.replace(b'"body":"d1"', b'"body":"**"')
    slash = good.replace(b'"body":"d1"', b'"body":"a/b"')
    _, poses = ingested(["d1"])
    with FlightRecorder(path) as rec:
        assert rec.write(KEYS.mocap_frame(), bad, T0)
        assert rec.write(KEYS.mocap_frame(), slash, T0 + 1)
        assert not rec.poses_in_frames(T0 + 2)
        assert rec.write(KEYS.body_pose("d1"), poses[0], T0 + 2)
        command = FlightCommand(drone="d1", seq=1, stamp_ns=T0, mode="hover", source="t")
        assert rec.write(KEYS.command("d1"), command.model_dump_json().encode(), T0 + 3)
    keys = [key for key, _, _ in recorded(path)]
    assert keys == [
        KEYS.mocap_frame(),
        KEYS.mocap_frame(),
        KEYS.body_pose("d1"),
        KEYS.command("d1"),
    ]


def test_a_pose_heard_just_before_its_frame_is_written_once(tmp_path: Path) -> None:
    """Zenoh orders samples per key, not across keys: as frames start, a body's pose may
    come on its key before the frame that holds it. Only a pose of that same frame is
    skipped; another body's, or an older frame's, is written from the frame."""
    path = tmp_path / "run.mcap"
    frame, poses = ingested(["d1", "pointer"], seq=5)
    _, older = ingested(["d1", "pointer"], seq=4)
    with FlightRecorder(path) as rec:
        assert rec.write(KEYS.body_pose("d1"), poses[0], T0)  # frame 5's, ahead of it
        assert rec.write(KEYS.body_pose("pointer"), older[1], T0 + 1)  # frame 4's
        assert rec.write(KEYS.mocap_frame(), frame, T0 + 2)
        assert rec.stats.in_frames == 1
    got = recorded(path)
    assert [(k, d) for k, _, d in got if k == KEYS.body_pose("d1")] == [
        (KEYS.body_pose("d1"), poses[0])
    ]
    assert [d for k, _, d in got if k == KEYS.body_pose("pointer")] == [older[1], poses[1]]
