"""The pointer's live paths, the keys and the fence, pure (``wingman pointer``'s parts)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from services.sim.live_pointer import (
    FileTrack,
    GeofenceError,
    Glide,
    PointerPose,
    RelativeScript,
    check_fence,
)
from services.sim.teleop import Teleop, keys_of
from shared.fleet import Geofence
from tests.support.ardrone import write_fleet

FENCE = Geofence(min=(-2.0, -2.0, 0.2), max=(2.0, 2.0, 1.6))
HOME = PointerPose((0.0, 0.0, 1.0), 0.0)


def test_the_fence_names_the_face_and_clamps() -> None:
    assert FENCE.breach((0.0, 0.0, 1.0)) == "" and FENCE.breach((2.0, -2.0, 1.6)) == ""
    assert FENCE.breach((0, 2.5, 1)) == "y = 2.50 m is past the geofence's max y = 2.00 m"
    assert FENCE.breach((0, 0, 0.1)) == "z = 0.10 m is below the geofence's min z = 0.20 m"
    assert FENCE.clamp((3.0, -5.0, 1.0)) == (2.0, -2.0, 1.0)


def test_a_glide_ends_where_it_was_sent_and_a_path_out_of_the_fence_is_refused(
    tmp_path: Path,
) -> None:
    glide = Glide(HOME, PointerPose((1.0, 0.0, 1.0), math.radians(90)), speed_m_s=0.5)
    assert glide.span_s == pytest.approx(2.0)  # 1 m at 0.5 m/s; 90° at 90°/s takes 1 s
    assert glide.pose(glide.span_s) == glide.end and glide.pose(0.0) == HOME
    assert glide.pose(1.0).position[0] == pytest.approx(0.5)
    check_fence("the goal", glide, glide.span_s, FENCE)
    fleet = write_fleet(tmp_path)[1]
    circle = RelativeScript("circle:radius=1.5", fleet, HOME)  # round (-1.5, 0): x to -3
    with pytest.raises(GeofenceError, match=r"circle:radius=1.5 .* geofence .* s in: x = -2.0"):
        check_fence("circle:radius=1.5", circle, circle.span_s, FENCE)
    check_fence("anything", circle, circle.span_s, None)
    path = tmp_path / "p.csv"
    path.write_text("yaw_deg,t,x,y,z\n0,0,0,0,1\n90,1,1,0,1\n180,2,1,0,0.1\n")
    track = FileTrack(path, "pointer", HOME, 0.5)
    assert track.pose(track.span_s).yaw == pytest.approx(math.pi)
    with pytest.raises(GeofenceError, match=r"z = 0\.10 m is below"):
        check_fence(str(path), track, track.span_s, FENCE)


def test_the_keys_step_the_target_in_the_pointers_frame_within_the_fence() -> None:
    assert keys_of(b"w\x1b[A\x1bOBq+ \x1bx\x04") == [
        "w", "up", "down", "q", "+", "space", "esc", "x", "ctrl-d",
    ]  # fmt: skip
    keys = Teleop(HOME, FENCE, step_m=0.5, turn_step_deg=90, speed_m_s=1.0, turn_deg_s=90)
    for key in ("w", "q", "a"):  # forward along +x, turn to +y, then left: -x
        assert keys.press(key)
    assert keys.target.position == pytest.approx((0.0, 0.0, 1.0))
    assert keys.target.yaw == pytest.approx(math.pi / 2)
    assert not keys.press("z")
    for _ in range(3):
        keys.press("+")
    assert keys.target.position[2] == 1.6 and keys.fenced
    # The pose glides there at 1 m/s and 90°/s, not in a jump.
    first = keys.pose(0.25)
    assert first.position[2] == pytest.approx(1.25) and first.yaw == pytest.approx(math.pi / 8)
    assert keys.pose(5.0) == keys.target
    keys.press("+")
    keys.press("space")
    assert keys.target == keys.pose(5.0)
