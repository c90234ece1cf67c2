"""Tests of shared.geometry: the paper's Eqs. 1-6, generalised."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from shared.errors import GeometryError, WingmanError
from shared.geometry import (
    AXIS_ANGLE,
    FormationError,
    FormationShape,
    SegmentAxis,
    Side,
    formation_error,
    goal_segment,
    segment_from_pose,
    wrap_angle,
    yaw_from_quaternion,
)

PROPERTY = settings(deadline=None, max_examples=200)
TOL = 1e-9
AXES = ["+x", "-x", "+y", "-y"]

coord = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
height = st.floats(0.0, 5.0, allow_nan=False, allow_infinity=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
any_angle = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)
length = st.floats(0.1, 10.0, allow_nan=False, allow_infinity=False)
span = st.floats(0.1, 5.0, allow_nan=False, allow_infinity=False)
side: st.SearchStrategy[Side] = st.sampled_from(["left", "right"])
axis = st.sampled_from(AXES)
point = st.tuples(coord, coord, height).map(np.array)


@st.composite
def shapes(draw: st.DrawFn) -> FormationShape:
    return FormationShape(
        distance_m=draw(length),
        master_span_m=draw(span),
        slave_span_m=draw(span),
        side=draw(side),
        altitude_offset_m=draw(st.floats(-3.0, 3.0, allow_nan=False)),
    )


def rot(a: float) -> np.ndarray:
    """Rotation about z by a (rad, CCW), 2x2."""
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def master_from(origin: np.ndarray, heading: float, span_m: float) -> np.ndarray:
    """Master segment O -> p, level, heading rad CCW, m world."""
    p = origin + span_m * np.array([math.cos(heading), math.sin(heading), 0.0])
    return np.array([origin, p])


def angle_close(a: float, b: float, tol: float = TOL) -> bool:
    return abs(wrap_angle(a - b)) <= tol


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


# --------------------------------------------------------------------------- wrap_angle


@PROPERTY
@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_wrap_angle_range_and_equivalence(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)
    assert wrap_angle(w) == w


@pytest.mark.parametrize(
    ("a", "expected"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (-3 * math.pi, math.pi),
        (2 * math.pi, 0.0),
        (1.5 * math.pi, -0.5 * math.pi),
    ],
)
def test_wrap_angle_known_values(a: float, expected: float) -> None:
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_wrap_angle_rejects_non_finite(bad: float) -> None:
    with pytest.raises(GeometryError):
        wrap_angle(bad)


# --------------------------------------------------------------------------- FormationShape


@pytest.mark.parametrize(
    "kwargs",
    [
        {"distance_m": 0.0},
        {"distance_m": -1.0},
        {"distance_m": math.nan},
        {"master_span_m": math.inf},
        {"slave_span_m": 0.0},
        {"slave_span_m": True},
        {"distance_m": "2"},
        {"altitude_offset_m": math.nan},
        {"side": "up"},
    ],
)
def test_shape_validation(kwargs: dict[str, object]) -> None:
    base: dict[str, object] = {"distance_m": 2.0, "master_span_m": 0.5, "slave_span_m": 0.5}
    base.update(kwargs)
    with pytest.raises(GeometryError):
        FormationShape(**base)  # type: ignore[arg-type]  # bad values: the test


def test_shape_is_frozen_and_geometry_error_is_a_wingman_error() -> None:
    shape = FormationShape(2, 1, 1)
    assert isinstance(shape.distance_m, float)
    with pytest.raises(AttributeError):
        shape.distance_m = 3.0  # type: ignore[misc]  # frozen: the test
    assert issubclass(GeometryError, WingmanError)


# --------------------------------------------------------------------------- goal_segment


def paper_goal(p: np.ndarray, l_m: float, lp_m: float) -> np.ndarray:
    """The paper's Eqs. 1-2, literally: O at the world origin, ω = tan⁻¹(p_y/p_x)."""
    w = math.atan(p[1] / p[0])
    p1 = [-l_m * math.sin(w), l_m * math.cos(w), p[2]]
    p2 = [lp_m * math.cos(w) - l_m * math.sin(w), lp_m * math.sin(w) + l_m * math.cos(w), p[2]]
    return np.array([p1, p2])


@PROPERTY
@given(
    heading=st.floats(-1.5, 1.5, allow_nan=False),
    l_m=length,
    lp_m=span,
    pz=height,
)
def test_goal_is_the_papers_eqs_1_2(heading: float, l_m: float, lp_m: float, pz: float) -> None:
    master = master_from(np.array([0.0, 0.0, pz]), heading, lp_m)
    goal = goal_segment(master, FormationShape(l_m, lp_m, lp_m, "left"))
    np.testing.assert_allclose(goal, paper_goal(master[1], l_m, lp_m), atol=TOL)


def test_paper_two_quadrant_heading_flips_the_goal_behind() -> None:
    """At 135° the paper's tan⁻¹ gives ω = -45°; the full-circle heading does not."""
    master = master_from(np.zeros(3), math.radians(135.0), 0.5)
    goal = goal_segment(master, FormationShape(2.0, 0.5, 0.5, "left"))
    literal = paper_goal(master[1], 2.0, 0.5)
    assert not np.allclose(goal, literal, atol=1e-3)
    n = np.array([-math.sin(math.radians(135.0)), math.cos(math.radians(135.0)), 0.0])
    np.testing.assert_allclose(goal[0], 2.0 * n, atol=TOL)


@pytest.mark.parametrize("heading_deg", [45.0, 135.0, 225.0, 315.0])
@pytest.mark.parametrize("which", ["left", "right"])
def test_quadrants_explicit(heading_deg: float, which: Side) -> None:
    w = math.radians(heading_deg)
    origin = np.array([1.0, -2.0, 1.5])
    master = master_from(origin, w, 0.6)
    shape = FormationShape(2.0, 0.6, 0.4, which)
    s = 1.0 if which == "left" else -1.0
    d = np.array([math.cos(w), math.sin(w), 0.0])
    n = np.array([-math.sin(w), math.cos(w), 0.0])
    pm = origin + 0.3 * d + s * 2.0 * n
    goal = goal_segment(master, shape)
    np.testing.assert_allclose(goal, [pm - 0.2 * d, pm + 0.2 * d], atol=TOL)
    # The goal lies on the named side of the master's heading.
    rel = pm - origin
    assert math.copysign(1.0, d[0] * rel[1] - d[1] * rel[0]) == s
    slave = segment_from_pose(origin + np.array([0.3, 0.1, 0.0]), 0.2, 0.4)
    err = formation_error(master, slave, shape)
    assert angle_close(err.master_heading, w)
    assert -math.pi < err.master_heading <= math.pi


@PROPERTY
@given(origin=point, heading=any_angle, l_m=length, lp_m=span, which=side)
def test_rectangle(
    origin: np.ndarray, heading: float, l_m: float, lp_m: float, which: Side
) -> None:
    master = master_from(origin, heading, lp_m)
    p1, p2 = goal_segment(master, FormationShape(l_m, lp_m, lp_m, which))
    o, p = master
    o, p, p1, p2 = (v[:2] for v in (o, p, p1, p2))
    op, pp2, p1p2, op1 = p - o, p2 - p, p2 - p1, p1 - o
    assert abs(np.dot(op, pp2)) <= TOL * 10  # right angle at p
    assert abs(np.dot(op, op1)) <= TOL * 10  # right angle at O
    assert np.linalg.norm(pp2) == pytest.approx(l_m, abs=TOL)
    assert np.linalg.norm(op1) == pytest.approx(l_m, abs=TOL)
    assert np.linalg.norm(p1p2) == pytest.approx(lp_m, abs=TOL)
    np.testing.assert_allclose(unit(p1p2), unit(op), atol=TOL)  # same direction
    assert np.linalg.norm(p2 - o) == pytest.approx(np.linalg.norm(p1 - p), abs=TOL)  # diagonals


@PROPERTY
@given(origin=point, heading=any_angle, l_m=length, which=side)
def test_square(origin: np.ndarray, heading: float, l_m: float, which: Side) -> None:
    master = master_from(origin, heading, l_m)
    p1, p2 = goal_segment(master, FormationShape(l_m, l_m, l_m, which))
    ring = [master[0][:2], master[1][:2], p2[:2], p1[:2]]
    sides = [ring[(i + 1) % 4] - ring[i] for i in range(4)]
    for i in range(4):
        assert np.linalg.norm(sides[i]) == pytest.approx(l_m, abs=TOL)
        assert abs(np.dot(sides[i], sides[(i + 1) % 4])) <= TOL * 100


@PROPERTY
@given(origin=point, heading=any_angle, l_m=length, lp_m=span, lq_m=span, which=side)
def test_isosceles_trapezoid(
    origin: np.ndarray, heading: float, l_m: float, lp_m: float, lq_m: float, which: Side
) -> None:
    assume(abs(lp_m - lq_m) > 1e-3)
    master = master_from(origin, heading, lp_m)
    goal = goal_segment(master, FormationShape(l_m, lp_m, lq_m, which))
    o, p = (v[:2] for v in master)
    p1, p2 = (v[:2] for v in goal)
    d = unit(p - o)
    # Parallel bases, same direction, the goal base of length Lq.
    np.testing.assert_allclose(unit(p2 - p1), d, atol=TOL)
    assert np.linalg.norm(p2 - p1) == pytest.approx(lq_m, abs=TOL)
    # Equal legs.
    assert np.linalg.norm(p1 - o) == pytest.approx(np.linalg.norm(p2 - p), abs=TOL)
    # Mirror symmetry about the master's perpendicular bisector.
    mid = (o + p) / 2.0

    def mirror(x: np.ndarray) -> np.ndarray:
        return x - 2.0 * np.dot(x - mid, d) * d

    np.testing.assert_allclose(mirror(p1), p2, atol=TOL)
    np.testing.assert_allclose(mirror(o), p, atol=TOL)
    # Distance between the bases is L.
    n = np.array([-d[1], d[0]])
    assert abs(np.dot(p1 - o, n)) == pytest.approx(l_m, abs=TOL)


@PROPERTY
@given(o=point, p=point, shape=shapes())
def test_goal_altitude_and_direction(o: np.ndarray, p: np.ndarray, shape: FormationShape) -> None:
    assume(np.hypot(*(p - o)[:2]) > 0.05)
    goal = goal_segment(np.array([o, p]), shape)
    expected_z = (o[2] + p[2]) / 2.0 + shape.altitude_offset_m
    np.testing.assert_allclose(goal[:, 2], expected_z, atol=TOL)
    assert not goal.flags.writeable


# --------------------------------------------------------------------------- formation_error


@PROPERTY
@given(origin=point, heading=any_angle, shape=shapes(), ax=axis, at_goal_exactly=st.booleans())
def test_at_the_goal_nothing_to_do(
    origin: np.ndarray,
    heading: float,
    shape: FormationShape,
    ax: SegmentAxis,
    at_goal_exactly: bool,
) -> None:
    master = master_from(origin, heading, shape.master_span_m)
    goal = goal_segment(master, shape)
    if at_goal_exactly:
        slave = goal
    else:
        goal_yaw = heading - AXIS_ANGLE[ax]
        slave = segment_from_pose(goal.mean(axis=0), goal_yaw, shape.slave_span_m, ax)
    err = formation_error(master, slave, shape, ax)
    np.testing.assert_allclose(err.translation, 0.0, atol=TOL)
    np.testing.assert_allclose(err.translation_body, 0.0, atol=TOL)
    assert err.distance_m == pytest.approx(0.0, abs=TOL)
    assert err.theta == pytest.approx(0.0, abs=TOL)
    assert angle_close(err.slave_yaw, heading - AXIS_ANGLE[ax])


def test_default_axis_nose_faces_the_master_on_the_left() -> None:
    """Paper Fig. 2: segment along body +y, so at the goal x_b points at the master."""
    master = master_from(np.zeros(3), 0.0, 0.5)
    shape = FormationShape(2.0, 0.5, 0.5)
    err = formation_error(master, goal_segment(master, shape), shape)
    assert err.slave_yaw == pytest.approx(-math.pi / 2)  # nose along -y, towards O->p


@PROPERTY
@given(
    origin=point,
    heading=any_angle,
    shape=shapes(),
    ax=axis,
    q_mid=point,
    q_yaw=any_angle,
    q_span=span,
    a=any_angle,
    offset=st.tuples(coord, coord, coord).map(np.array),
    pivot=point,
)
def test_rigid_motion_invariance(
    origin: np.ndarray,
    heading: float,
    shape: FormationShape,
    ax: SegmentAxis,
    q_mid: np.ndarray,
    q_yaw: float,
    q_span: float,
    a: float,
    offset: np.ndarray,
    pivot: np.ndarray,
) -> None:
    master = master_from(origin, heading, shape.master_span_m)
    slave = segment_from_pose(q_mid, q_yaw, q_span, ax)

    def move(seg: np.ndarray) -> np.ndarray:
        out = np.array(seg, dtype=float)
        out[:, :2] = (out[:, :2] - pivot[:2]) @ rot(a).T + pivot[:2]
        return out + offset

    e0 = formation_error(master, slave, shape, ax)
    e1 = formation_error(move(master), move(slave), shape, ax)
    np.testing.assert_allclose(e1.translation_body, e0.translation_body, atol=1e-8)
    assert angle_close(e1.theta, e0.theta, 1e-8)
    assert e1.distance_m == pytest.approx(e0.distance_m, abs=1e-8)
    np.testing.assert_allclose(e1.translation[:2], rot(a) @ e0.translation[:2], atol=1e-8)
    assert e1.translation[2] == pytest.approx(e0.translation[2], abs=1e-8)
    assert angle_close(e1.master_heading, e0.master_heading + a, 1e-8)
    assert angle_close(e1.slave_yaw, e0.slave_yaw + a, 1e-8)
    np.testing.assert_allclose(e1.goal, move(e0.goal), atol=1e-8)


@PROPERTY
@given(
    origin=point,
    heading=any_angle,
    shape=shapes(),
    ax=axis,
    q_mid=point,
    q_yaw=any_angle,
    q_span=span,
)
def test_error_relations(
    origin: np.ndarray,
    heading: float,
    shape: FormationShape,
    ax: SegmentAxis,
    q_mid: np.ndarray,
    q_yaw: float,
    q_span: float,
) -> None:
    master = master_from(origin, heading, shape.master_span_m)
    slave = segment_from_pose(q_mid, q_yaw, q_span, ax)
    err = formation_error(master, slave, shape, ax)
    assert isinstance(err, FormationError)
    pm = err.goal.mean(axis=0)
    np.testing.assert_allclose(err.translation, pm - q_mid, atol=TOL)
    assert err.distance_m == pytest.approx(float(np.linalg.norm(err.translation)), abs=TOL)
    for v in (err.theta, err.master_heading, err.slave_yaw):
        assert -math.pi < v <= math.pi
    assert angle_close(err.slave_yaw, q_yaw, 1e-9)
    slave_dir = heading - err.theta  # θ turns the slave's direction onto d
    assert angle_close(slave_dir, q_yaw + AXIS_ANGLE[ax], 1e-9)
    # Body translation is T rotated by -ψ: same length, rotating back gives T.
    tb = err.translation_body
    np.testing.assert_allclose(rot(err.slave_yaw) @ tb[:2], err.translation[:2], atol=1e-9)
    assert tb[2] == err.translation[2]
    for arr in (err.goal, err.translation, err.translation_body):
        assert not arr.flags.writeable


@PROPERTY
@given(
    origin=point,
    heading=any_angle,
    shape=shapes(),
    ax=axis,
    eps=st.floats(1e-3, 3.0),
    ccw=st.booleans(),
    shift=st.tuples(coord, coord, height),
)
def test_theta_sign(
    origin: np.ndarray,
    heading: float,
    shape: FormationShape,
    ax: SegmentAxis,
    eps: float,
    ccw: bool,
    shift: tuple[float, float, float],
) -> None:
    """A slave turned clockwise from the goal must yaw CCW: θ > 0 (and vice versa)."""
    master = master_from(origin, heading, shape.master_span_m)
    turn = eps if ccw else -eps
    yaw = heading - AXIS_ANGLE[ax] + turn
    slave = segment_from_pose(np.array(shift), yaw, shape.slave_span_m, ax)
    err = formation_error(master, slave, shape, ax)
    assert err.theta == pytest.approx(-turn, abs=1e-9)
    assert (err.theta > 0) == (not ccw)


def test_theta_sign_explicit() -> None:
    master = master_from(np.zeros(3), 0.0, 0.5)  # heading +x, goal direction +x
    shape = FormationShape(2.0, 0.5, 0.5)
    clockwise = np.array([[0.0, 2.0, 0.0], [0.5, 1.95, 0.0]])  # pointing slightly below +x
    assert formation_error(master, clockwise, shape).theta > 0
    reversed_slave = clockwise[::-1]
    assert abs(formation_error(master, reversed_slave, shape).theta) > 3.0


@PROPERTY
@given(
    origin=point,
    heading=any_angle,
    shape=shapes(),
    ax=axis,
    yaw=any_angle,
    r=st.floats(0.01, 10.0),
    direction=st.sampled_from(["ahead", "left", "up"]),
)
def test_body_frame_signs(
    origin: np.ndarray,
    heading: float,
    shape: FormationShape,
    ax: SegmentAxis,
    yaw: float,
    r: float,
    direction: str,
) -> None:
    """Goal ahead of the nose: T_b,x > 0; to the left: T_b,y > 0; above: T_b,z > 0."""
    master = master_from(origin, heading, shape.master_span_m)
    pm = goal_segment(master, shape).mean(axis=0)
    fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    vec = {"ahead": fwd, "left": left, "up": up}[direction]
    slave = segment_from_pose(pm - r * vec, yaw, shape.slave_span_m, ax)
    tb = formation_error(master, slave, shape, ax).translation_body
    expected = {"ahead": [r, 0, 0], "left": [0, r, 0], "up": [0, 0, r]}[direction]
    np.testing.assert_allclose(tb, expected, atol=1e-9)


def test_body_frame_explicit() -> None:
    """Nose north (ψ = π/2), goal due east: the goal is to the slave's right."""
    master = master_from(np.zeros(3), 0.0, 0.5)
    shape = FormationShape(2.0, 0.5, 0.5)  # pm = (0.25, 2, 0)
    slave = segment_from_pose(np.array([-0.75, 2.0, 0.0]), math.pi / 2, 0.5, "+y")
    err = formation_error(master, slave, shape, "+y")
    np.testing.assert_allclose(err.translation, [1.0, 0.0, 0.0], atol=TOL)
    np.testing.assert_allclose(err.translation_body, [0.0, -1.0, 0.0], atol=TOL)


@PROPERTY
@given(
    origin=point,
    heading=any_angle,
    shape=shapes(),
    q_mid=point,
    q_yaw=any_angle,
    q_span=span,
)
def test_paper_eq5_fits_only_segment_along_minus_y(
    origin: np.ndarray,
    heading: float,
    shape: FormationShape,
    q_mid: np.ndarray,
    q_yaw: float,
    q_span: float,
) -> None:
    """Eqs. 5-6 (with a four-quadrant tan⁻¹) equal T rotated by -ψ only for axis -y.

    With the paper's stated set-up (x_b faces the master: axis +y) they give
    the exact opposite of the right translation.
    """
    master = master_from(origin, heading, shape.master_span_m)
    signs: dict[SegmentAxis, float] = {"-y": 1.0, "+y": -1.0}
    for ax, sign in signs.items():
        slave = segment_from_pose(q_mid, q_yaw, q_span, ax)
        err = formation_error(master, slave, shape, ax)
        tx, ty = err.translation[:2]
        alpha = math.atan2(tx, ty) - err.theta + err.master_heading
        ux = math.hypot(tx, ty) * math.cos(alpha)
        uy = -math.hypot(tx, ty) * math.sin(alpha)
        np.testing.assert_allclose([ux, uy], sign * err.translation_body[:2], atol=1e-8)


# --------------------------------------------------------------------------- degenerate input

GOOD = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]])
SHAPE = FormationShape(2.0, 0.5, 0.5)


@pytest.mark.parametrize(
    ("bad", "which"),
    [
        (np.array([[1.0, 2.0, 0.0], [1.0, 2.0, 0.0]]), "zero-length"),
        (np.array([[1.0, 2.0, 0.0], [1.0, 2.0, 3.0]]), "vertical"),
        (np.array([[1.0, 2.0, 0.0], [1.0 + 1e-7, 2.0, 0.0]]), "tiny"),
        (np.array([[math.nan, 0.0, 0.0], [1.0, 0.0, 0.0]]), "nan"),
        (np.array([[0.0, 0.0, math.inf], [1.0, 0.0, 0.0]]), "inf"),
        (np.array([[0.0, 0.0, 0.0], [-math.inf, 0.0, 0.0]]), "-inf"),
        (np.zeros(3), "shape (3,)"),
        (np.zeros((2, 2)), "shape (2,2)"),
        (np.zeros((3, 3)), "shape (3,3)"),
        (np.zeros((2, 3, 1)), "shape (2,3,1)"),
        ([["a", "b", "c"], ["d", "e", "f"]], "text"),
        (np.array([[-1e308, 0.0, 0.0], [1e308, 0.0, 0.0]]), "overflowing"),
    ],
)
def test_degenerate_segments_raise(bad: object, which: str) -> None:
    with pytest.raises(GeometryError, match="master"):
        goal_segment(bad, SHAPE)  # type: ignore[arg-type]  # bad segments: the test
    with pytest.raises(GeometryError, match="master"):
        formation_error(bad, GOOD, SHAPE)  # type: ignore[arg-type]  # bad segments: the test
    with pytest.raises(GeometryError, match="slave"):
        formation_error(GOOD, bad, SHAPE)  # type: ignore[arg-type]  # bad segments: the test


def test_zero_length_message_is_clear() -> None:
    zero = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    with pytest.raises(GeometryError) as info:
        formation_error(GOOD, zero, SHAPE)
    msg = str(info.value)
    assert "slave segment q1->q2" in msg and "xy length" in msg


def test_unknown_axis_raises() -> None:
    with pytest.raises(GeometryError, match="axis"):
        formation_error(GOOD, GOOD + np.array([0.0, 2.0, 0.0]), SHAPE, "+z")  # type: ignore[arg-type]  # an unknown axis: the test
    with pytest.raises(GeometryError, match="axis"):
        segment_from_pose(np.zeros(3), 0.0, 1.0, "x")  # type: ignore[arg-type]  # an unknown axis: the test


def test_far_apart_but_finite_overflow_raises_not_nan() -> None:
    master = np.array([[-1e308, 0.0, 0.0], [-1e308 + 1e300, 0.0, 0.0]])
    slave = np.array([[1e308, 0.0, 0.0], [1e308 - 1e300, 1.0, 0.0]])
    with pytest.raises(GeometryError):
        formation_error(master, slave, SHAPE)


@PROPERTY
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=12, max_size=12))
def test_any_input_raises_or_is_finite(values: list[float]) -> None:
    arr = np.array(values).reshape(2, 2, 3)
    try:
        err = formation_error(arr[0], arr[1], SHAPE)
    except GeometryError:
        return
    for a in (err.goal, err.translation, err.translation_body):
        assert np.all(np.isfinite(a))
    for v in (err.distance_m, err.theta, err.master_heading, err.slave_yaw):
        assert math.isfinite(v)


# --------------------------------------------------------------------------- segment_from_pose


@PROPERTY
@given(pos=point, yaw=any_angle, s=span, ax=axis)
def test_segment_from_pose(pos: np.ndarray, yaw: float, s: float, ax: SegmentAxis) -> None:
    seg = segment_from_pose(pos, yaw, s, ax)
    assert seg.shape == (2, 3)
    np.testing.assert_allclose(seg.mean(axis=0), pos, atol=TOL)
    np.testing.assert_allclose(seg[:, 2], pos[2], atol=0)
    v = seg[1] - seg[0]
    assert np.linalg.norm(v) == pytest.approx(s, abs=TOL)
    assert angle_close(math.atan2(v[1], v[0]), yaw + AXIS_ANGLE[ax])


def test_segment_from_pose_axes_explicit() -> None:
    cases: dict[SegmentAxis, list[float]] = {
        "+x": [1.0, 0.0],
        "+y": [0.0, 1.0],
        "-x": [-1.0, 0.0],
        "-y": [0.0, -1.0],
    }
    for ax, direction in cases.items():
        seg = segment_from_pose(np.array([1.0, 2.0, 3.0]), 0.0, 2.0, ax)
        np.testing.assert_allclose(seg[1, :2] - seg[0, :2], 2.0 * np.array(direction), atol=TOL)


@pytest.mark.parametrize(
    ("position", "yaw", "span_m"),
    [
        (np.zeros(2), 0.0, 1.0),
        (np.array([0.0, math.nan, 0.0]), 0.0, 1.0),
        (np.zeros(3), math.inf, 1.0),
        (np.zeros(3), 0.0, 0.0),
        (np.zeros(3), 0.0, -1.0),
        (np.zeros(3), 0.0, math.nan),
    ],
)
def test_segment_from_pose_rejects(position: np.ndarray, yaw: float, span_m: float) -> None:
    with pytest.raises(GeometryError):
        segment_from_pose(position, yaw, span_m)


# --------------------------------------------------------------------------- yaw_from_quaternion


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(x, y, z, w) for R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


@PROPERTY
@given(
    roll=st.floats(-1.0, 1.0),
    pitch=st.floats(-1.0, 1.0),
    yaw=any_angle,
    scale=st.floats(0.1, 10.0),
    flip=st.booleans(),
)
def test_yaw_from_quaternion(
    roll: float, pitch: float, yaw: float, scale: float, flip: bool
) -> None:
    q = quat_from_euler(roll, pitch, yaw) * scale * (-1.0 if flip else 1.0)
    got = yaw_from_quaternion(q)
    assert -math.pi < got <= math.pi
    assert angle_close(got, yaw, 1e-9)


def test_yaw_from_quaternion_explicit() -> None:
    assert yaw_from_quaternion([0.0, 0.0, 0.0, 1.0]) == pytest.approx(0.0)
    s = math.sin(math.pi / 4)
    assert yaw_from_quaternion([0.0, 0.0, s, s]) == pytest.approx(math.pi / 2)
    assert yaw_from_quaternion([0.0, 0.0, 1.0, 0.0]) == pytest.approx(math.pi)


@pytest.mark.parametrize(
    "q",
    [
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, math.nan, 1.0],
        [0.0, 0.0, 0.0, math.inf],
        [0.0, 0.0, 1.0],
        [0.0, -math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)],  # nose straight up
    ],
)
def test_yaw_from_quaternion_rejects(q: list[float]) -> None:
    with pytest.raises(GeometryError):
        yaw_from_quaternion(q)
