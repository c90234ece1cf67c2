"""Axes, yaw, segments, and the Ingestor's bookkeeping, without processes."""

from __future__ import annotations

import math
from typing import get_args

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.mocap.frames import (
    BodySpec,
    encode_body_pose,
    encode_body_poses,
    encode_mocap_frame,
    vendor_to_world,
)
from services.mocap.gate import Gate, Verdict
from services.mocap.ingest import Ingestor
from services.sim.natnet import world_to_vendor
from shared.fleet import UpAxis
from shared.geometry import (
    SegmentAxis,
    segment_from_pose,
    segment_from_pose_floats,
    yaw_from_quaternion,
    yaw_from_quaternion_floats,
)
from shared.models.pose import BodyPose, MocapFrame


def yaw_q(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def test_motive_y_up_is_world_z_up() -> None:
    # World up (+z) is Motive's +y; world +y is Motive's -z; x is x.
    for world, motive in [((0, 0, 1), (0, 1, 0)), ((0, 1, 0), (0, 0, -1)), ((1, 0, 0), (1, 0, 0))]:
        p, _ = world_to_vendor(world, (0, 0, 0, 1), "y")
        np.testing.assert_allclose(p, motive)
        back, _ = vendor_to_world(motive, (0, 0, 0, 1), "y")
        np.testing.assert_allclose(back, world)


def test_a_yaw_is_a_turn_about_motive_y() -> None:
    _, q = world_to_vendor((0, 0, 0), yaw_q(math.pi / 2), "y")
    np.testing.assert_allclose(q, (0, math.sin(math.pi / 4), 0, math.cos(math.pi / 4)))
    _, back = vendor_to_world((0, 0, 0), q, "y")
    assert yaw_from_quaternion(back) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("up", ["y", "z"])
def test_round_trip_of_random_poses(up: UpAxis) -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        p = rng.normal(size=3)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        vp, vq = world_to_vendor(p, q, up)
        wp, wq = vendor_to_world(vp, vq, up)
        np.testing.assert_allclose(wp, p, atol=1e-12)
        np.testing.assert_allclose(wq, q, atol=1e-12)


def test_yaw_of_tilted_bodies_is_the_heading() -> None:
    assert yaw_from_quaternion(yaw_q(-2.5)) == pytest.approx(-2.5)
    # Pitched 20 deg (about body y), then yawed 1 rad: heading is still 1 rad.
    pitch = (0.0, math.sin(0.1745), 0.0, math.cos(0.1745))
    w1, x1, y1, z1 = yaw_q(1.0)[3], *yaw_q(1.0)[:3]
    w2, x2, y2, z2 = pitch[3], *pitch[:3]
    q = (
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    )
    assert yaw_from_quaternion(q) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("axis", "yaw", "direction"),
    [
        ("+x", 0.0, (1, 0, 0)),
        ("-x", 0.0, (-1, 0, 0)),
        ("+y", 0.0, (0, 1, 0)),
        ("-y", 0.0, (0, -1, 0)),
        ("+y", math.pi / 2, (-1, 0, 0)),
        ("+x", -math.pi / 2, (0, -1, 0)),
    ],
)
def test_segment_is_centred_along_the_turned_axis(axis, yaw, direction) -> None:
    seg = segment_from_pose((1.0, 2.0, 3.0), yaw, 0.5, axis)
    np.testing.assert_allclose(seg.mean(axis=0), (1.0, 2.0, 3.0), atol=1e-12)
    np.testing.assert_allclose(seg[1] - seg[0], 0.5 * np.array(direction), atol=1e-12)


def make_ingestor(
    rate_hz: float = 100.0, order: list[str] | None = None
) -> tuple[Ingestor, list[BodyPose], list[MocapFrame]]:
    """An ingestor of d1 (rigid body Drone1) and the pointer, y up; ``order``, if
    given, gets each put in turn: a body id, or "frame"."""
    poses: list[BodyPose] = []
    frames: list[MocapFrame] = []

    def on_pose(body: str, payload: bytes) -> None:
        pose = BodyPose.model_validate_json(payload)  # the wire JSON must validate
        assert pose.body == body
        poses.append(pose)
        if order is not None:
            order.append(body)

    def on_frame(payload: bytes) -> None:
        frames.append(MocapFrame.model_validate_json(payload))
        if order is not None:
            order.append("frame")

    specs = [BodySpec("d1", "Drone1", 0.5, "+y"), BodySpec("pointer", "pointer", 0.5, "+x")]
    ing = Ingestor(
        specs,
        Gate(),
        source="test",
        up_axis="y",
        rate_hz=rate_hz,
        publish_pose=on_pose,
        publish_frame=on_frame,
    )
    return ing, poses, frames


def test_ingestor_maps_names_converts_and_publishes_valid_models() -> None:
    ing, poses, frames = make_ingestor()
    p, q = world_to_vendor((1.0, 2.0, 0.5), yaw_q(0.3), "y")
    ing.ingest({"Drone1": (p, q), "stranger": (p, q)}, 1_000_000_000)
    assert [x.body for x in poses] == ["d1"]  # the pointer was never seen: nothing to say
    pose = poses[0]
    assert pose.tracked and pose.frame_seq == 1 and pose.stamp_ns == 1_000_000_000
    np.testing.assert_allclose(pose.position, (1.0, 2.0, 0.5), atol=1e-12)
    assert pose.yaw == pytest.approx(0.3)
    q1, q2 = segment_from_pose(pose.position, 0.3, 0.5, "+y")
    np.testing.assert_allclose(pose.segment, (q1, q2), atol=1e-12)
    assert frames[0].bodies == [pose] and frames[0].source == "test"
    assert ing.unknown == {"stranger"}


AXES: tuple[SegmentAxis, ...] = get_args(SegmentAxis)
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
tiny = st.floats(min_value=-1e-300, max_value=1e-300, allow_nan=False)


@given(
    position=st.tuples(finite, st.one_of(finite, tiny), finite),
    quaternion=st.tuples(finite, finite, finite, finite).filter(
        lambda q: 1e-3 < math.sqrt(sum(v * v for v in q)) < 1e6
    ),
    tracked=st.booleans(),
    quality=st.sampled_from(["ok", "jump", "stale"]),
    seq=st.integers(min_value=0, max_value=2**63),
    stamp=st.integers(min_value=0, max_value=2**63),
    axis=st.sampled_from(["+x", "-x", "+y", "-y"]),
)
def test_hand_written_json_is_the_models_json(
    position, quaternion, tracked, quality, seq, stamp, axis
) -> None:
    norm = math.sqrt(sum(v * v for v in quaternion))
    q = tuple(v / norm for v in quaternion)
    spec = BodySpec("d-1.x_2", "whatever", 0.45, axis)
    verdict = Verdict("d-1.x_2", position, q, tracked, quality, 0)
    text = encode_body_pose(spec, verdict, seq, stamp)
    decoded = BodyPose.model_validate_json(text)
    yaw = yaw_from_quaternion_floats(*q)
    x, y, z = position
    seg = segment_from_pose_floats(x, y, z, yaw, 0.45, axis)
    expected = BodyPose(
        body="d-1.x_2",
        frame_seq=seq,
        stamp_ns=stamp,
        position=position,
        quaternion=q,
        yaw=yaw,
        segment=seg,
        tracked=tracked,
        quality=quality,
    )
    assert decoded == expected
    assert text == expected.model_dump_json().encode()  # byte for byte
    frame = encode_mocap_frame(seq, stamp, "optitrack", [text, text])
    assert (
        frame
        == MocapFrame(
            frame_seq=seq, stamp_ns=stamp, source="optitrack", bodies=[expected, expected]
        )
        .model_dump_json()
        .encode()
    )


#: Floats whose text is easy to get wrong: exponents both ways, a negative zero,
#: the subnormals and the extremes, and decimals with no short binary form.
AWKWARD = [
    1e-7,
    -1e-7,
    -0.0,
    1e16,
    -1e16,
    123456.789,
    0.1,
    1 / 3,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    2.225073858507201e-308,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    9007199254740993.0,
    1e22,
    1e23,
]


@pytest.mark.parametrize("value", AWKWARD)
def test_awkward_floats_come_back_exactly(value: float) -> None:
    """The wire's text decodes to the very float, sign of zero included, and is the model's."""
    spec = BodySpec("d1", "d1", 0.5, "+y")
    q = (0.0, 0.0, 0.0, 1.0) if abs(value) > 1 else (0.0, 0.0, math.sin(value), math.cos(value))
    position = (value, -value, value)
    verdict = Verdict("d1", position, q, True, "ok", 0)
    text = encode_body_pose(spec, verdict, 7, 8)
    decoded = BodyPose.model_validate_json(text)
    assert decoded.position == position and decoded.quaternion == q
    assert [math.copysign(1.0, v) for v in decoded.position] == [
        math.copysign(1.0, v) for v in position
    ]
    yaw = yaw_from_quaternion_floats(*q)
    assert decoded.yaw == yaw
    assert decoded.segment == segment_from_pose_floats(*position, yaw, 0.5, "+y")
    assert text == decoded.model_dump_json().encode()


pose_readings = st.tuples(
    st.tuples(finite, st.one_of(finite, tiny), finite),
    st.tuples(finite, finite, finite, finite).filter(
        lambda q: 1e-3 < math.sqrt(sum(v * v for v in q)) < 1e6
    ),
)


@given(
    frame=st.lists(
        st.tuples(
            pose_readings, st.sampled_from([(True, "ok"), (False, "jump"), (False, "stale")])
        ),
        max_size=6,
    ),
    seq=st.integers(min_value=0, max_value=2**63),
    stamp=st.integers(min_value=0, max_value=2**63),
)
def test_a_frames_poses_are_each_the_models_json(frame, seq, stamp) -> None:
    """One frame's worth at once (a stamp shared by all) is each body's own JSON."""
    judged = []
    for i, ((position, quaternion), (tracked, quality)) in enumerate(frame):
        norm = math.sqrt(sum(v * v for v in quaternion))
        q = tuple(v / norm for v in quaternion)
        spec = BodySpec(f"b{i}", f"rb{i}", 0.3 + i, AXES[i % 4])
        judged.append((spec, Verdict(spec.id, position, q, tracked, quality, 0)))
    out = encode_body_poses(judged, seq, stamp)
    assert out == [encode_body_pose(spec, v, seq, stamp) for spec, v in judged]
    for payload, (spec, v) in zip(out, judged, strict=True):
        pose = BodyPose.model_validate_json(payload)
        assert (pose.body, pose.frame_seq, pose.stamp_ns) == (spec.id, seq, stamp)
        assert (pose.position, pose.tracked, pose.quality) == (v.position, v.tracked, v.quality)
        assert payload == pose.model_dump_json().encode()


anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0]),
)


@given(
    frames=st.lists(
        st.tuples(
            st.one_of(st.none(), st.tuples(anything, anything, anything)),
            st.one_of(st.none(), st.tuples(anything, anything, anything, anything)),
        ),
        min_size=1,
        max_size=8,
    )
)
def test_nothing_non_finite_reaches_the_wire(frames) -> None:
    """Whatever the mocap system sends, every payload is a valid model with finite numbers."""
    ing, poses, published = make_ingestor()
    for k, (position, quaternion) in enumerate(frames):
        bodies = {} if position is None else {"Drone1": (position, quaternion)}
        ing.ingest(bodies, (k + 1) * 10_000_000)  # make_ingestor's callbacks validate
    assert len(published) == len(frames)
    for pose in poses:
        numbers = [*pose.position, *pose.quaternion, pose.yaw, *pose.segment[0], *pose.segment[1]]
        assert all(math.isfinite(v) for v in numbers)


def test_the_frame_is_put_before_the_bodies_poses() -> None:
    """Controllers react to the MocapFrame: it goes out first, then each body's pose."""
    order: list[str] = []
    ing, _, _ = make_ingestor(order=order)
    q = (0.0, 0.0, 0.0, 1.0)
    ing.ingest({"Drone1": ((0.0, 1.0, 0.0), q), "pointer": ((1.0, 1.0, 0.0), q)}, 10_000_000)
    ing.ingest({"pointer": ((1.0, 1.0, 0.0), q)}, 20_000_000)
    assert order == ["frame", "d1", "pointer", "frame", "d1", "pointer"]


def test_ingestor_drops_non_finite_and_marks_missing_stale() -> None:
    ing, poses, _ = make_ingestor()
    q = (0.0, 0.0, 0.0, 1.0)
    ing.ingest({"Drone1": ((0.0, 1.0, 0.0), q)}, 10_000_000)
    ing.ingest({"Drone1": ((math.nan, 1.0, 0.0), q)}, 20_000_000)
    ing.ingest({}, 30_000_000)
    ing.ingest({"Drone1": ((0.0, 1.0, 0.0), q)}, 40_000_000)
    assert [(p.tracked, p.quality) for p in poses] == [
        (True, "ok"),
        (False, "stale"),
        (False, "stale"),
        (True, "ok"),
    ]
    assert ing.gate.nonfinite == 1
    assert all(p.position == poses[0].position for p in poses)


def test_status_counts_rate_jitter_and_estimated_drops() -> None:
    ing, _, _ = make_ingestor(rate_hz=100.0)
    q = (0.0, 0.0, 0.0, 1.0)
    t = 0
    for k in range(120):
        t += 30_000_000 if k == 60 else 10_000_000  # one gap of 3 periods: 2 frames missed
        ing.ingest({"Drone1": ((0.0, 1.0, 0.0), q)}, t)
    status = ing.status(t)
    assert status.frames == 120 and status.dropped_frames == 2
    assert status.connected and status.tracked == ["d1"] and status.untracked == ["pointer"]
    assert 90 < status.rate_hz < 101
    assert status.jitter_ms < 5
    assert not ing.status(t + 10**9).connected


def test_late_frames_that_come_bunched_are_not_counted_dropped() -> None:
    """A stall then a catch-up delivered every frame: nothing dropped. A real gap stays."""
    ing, _, _ = make_ingestor(rate_hz=100.0)
    q = (0.0, 0.0, 0.0, 1.0)
    ms = 1_000_000
    # 0..20 ms on time; 30, 40 and 50 ms held up and delivered at 51, 52, 53 ms; then on
    # time again; then 110 and 120 ms really lost.
    for t in [0, 10, 20, 51, 52, 53, 60, 70, 80, 90, 100, 130, 140]:
        ing.ingest({"Drone1": ((0.0, 1.0, 0.0), q)}, t * ms)
    assert ing.status(140 * ms).dropped_frames == 2


def test_tick_marks_everything_stale_when_frames_stop() -> None:
    ing, poses, _ = make_ingestor()
    ing.ingest({"Drone1": ((0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0))}, 0)
    assert ing.tick(100_000_000) == []
    stale = [BodyPose.model_validate_json(p) for p in ing.tick(300_000_000)]
    assert [(p.body, p.tracked, p.quality) for p in stale] == [("d1", False, "stale")]
    assert poses[-1] == stale[0]


def test_fleet_mocap_section(tmp_path) -> None:
    from shared.errors import ConfigError
    from shared.fleet import DEFAULT_FLEET_PATH, load_fleet

    mocap = load_fleet(DEFAULT_FLEET_PATH).mocap
    assert (mocap.source, mocap.host, mocap.rate_hz, mocap.effective_up_axis) == (
        "optitrack",
        "127.0.0.1",
        120.0,
        "y",
    )
    assert (mocap.stale_after_ms, mocap.max_speed_mps, mocap.jump_margin_m) == (200, 5, 0.05)
    path = tmp_path / "fleet.yaml"
    path.write_text("mocap:\n  source: vicon\n  options: {enable_objects: true}\n")
    vicon = load_fleet(path).mocap
    assert vicon.effective_up_axis == "z" and vicon.options == {"enable_objects": True}
    path.write_text("mocap:\n  source: optitrack\n  rate_hz: -1\n")
    with pytest.raises(ConfigError, match=r"fleet.yaml:3: mocap.rate_hz"):
        load_fleet(path)
