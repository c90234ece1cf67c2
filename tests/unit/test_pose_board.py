"""The PoseBoard: every body's latest pose, and the neighbours the separation guard asks for."""

from __future__ import annotations

from services.controller.board import OTHERS_FRESH_NS, PoseBoard
from shared.models import BodyPose, MocapFrame


def pose(body: str, x: float, *, tracked: bool = True, seq: int = 1) -> BodyPose:
    return BodyPose(
        body=body, frame_seq=seq, stamp_ns=seq, position=(x, 0.0, 1.0),
        quaternion=(0.0, 0.0, 0.0, 1.0), yaw=0.0,
        segment=((x - 0.25, 0.0, 1.0), (x + 0.25, 0.0, 1.0)), tracked=tracked,
        quality="ok" if tracked else "stale",
    )  # fmt: skip


def frame(seq: int, *poses: BodyPose) -> MocapFrame:
    return MocapFrame(frame_seq=seq, stamp_ns=seq, source="t", bodies=list(poses))


def test_near_finds_fresh_tracked_bodies_inside_the_radius_but_never_itself() -> None:
    board = PoseBoard()
    board.update(frame(1, pose("d1", 0.0), pose("d2", 0.3), pose("d3", 2.0)), now_ns=0)
    board.update(frame(2, pose("d4", 0.2, tracked=False, seq=2)), now_ns=10)
    assert board.frame_bodies == {"d4"} and board.latest_frame == 2
    assert board.get("d1") is not None, "a body missing from a frame keeps its last pose"
    assert board.near((0.0, 0.0, 1.0), 0.5, 10, exclude="d1") == [("d2", (0.3, 0.0, 1.0))]
    assert board.near((0.0, 0.0, 1.0), 0.5, OTHERS_FRESH_NS + 1, exclude="d1") == []
    # a new frame replaces the index the last query built
    board.update(frame(3, pose("d2", 5.0, seq=3)), now_ns=20)
    assert board.near((0.0, 0.0, 1.0), 0.5, 20, exclude="d1") == []
