"""Tests of shared.laws.paper: Eq. 8 with saturation and the paper's dead band."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.errors import GeometryError
from shared.geometry import (
    AXIS_ANGLE,
    FormationError,
    FormationShape,
    SegmentAxis,
    Side,
    formation_error,
    goal_segment,
    segment_from_pose,
)
from shared.laws.paper import PaperCommand, PaperGains, Tolerance, paper_command

PROPERTY = settings(deadline=None, max_examples=200)
AXES = ["+x", "-x", "+y", "-y"]

coord = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
any_angle = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)
span = st.floats(0.1, 5.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, st.floats(0.0, 5.0)).map(np.array)


def make_error(t_body: list[float], theta: float, distance: float | None = None) -> FormationError:
    """A hand-built error: world T equal to the body T (slave yaw 0)."""
    t = np.array(t_body, dtype=float)
    return FormationError(
        goal=np.zeros((2, 3)),
        translation=t,
        distance_m=float(np.linalg.norm(t)) if distance is None else distance,
        theta=theta,
        master_heading=0.0,
        slave_yaw=0.0,
        translation_body=t,
    )


def master_from(origin: np.ndarray, heading: float, span_m: float) -> np.ndarray:
    p = origin + span_m * np.array([math.cos(heading), math.sin(heading), 0.0])
    return np.array([origin, p])


# --------------------------------------------------------------------------- parameters


def test_defaults() -> None:
    g = PaperGains()
    assert (g.kx, g.ky, g.kz, g.kyaw) == (0.5, 0.5, 0.8, 1.0)
    tol = Tolerance()
    assert tol.position_m == 0.1
    assert tol.yaw_rad == pytest.approx(math.radians(3.0))


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, True, "1"])
@pytest.mark.parametrize("name", ["kx", "ky", "kz", "kyaw"])
def test_gains_rejected(name: str, bad: object) -> None:
    with pytest.raises(GeometryError, match=name):
        PaperGains(**{name: bad})  # type: ignore[arg-type]  # bad gains: the test


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
@pytest.mark.parametrize("name", ["position_m", "yaw_rad"])
def test_tolerance_rejected(name: str, bad: float) -> None:
    with pytest.raises(GeometryError, match=name):
        Tolerance(**{name: bad})


# --------------------------------------------------------------------------- Eq. 8


def test_proportional_inside_saturation() -> None:
    gains = PaperGains(kx=0.5, ky=0.4, kz=0.8, kyaw=1.0)
    cmd = paper_command(make_error([1.0, -0.5, 0.25], 0.3), gains, Tolerance())
    assert isinstance(cmd, PaperCommand)
    assert not cmd.converged
    np.testing.assert_allclose(cmd.u, [0.5, -0.2, 0.2, 0.3])
    assert cmd.u.shape == (4,)
    assert not cmd.u.flags.writeable


def test_defaults_used_when_omitted() -> None:
    err = make_error([1.0, 0.0, 0.0], 0.0)
    np.testing.assert_allclose(paper_command(err).u, [0.5, 0.0, 0.0, 0.0])


def test_saturation() -> None:
    cmd = paper_command(make_error([100.0, -100.0, 7.0], -3.0), PaperGains(), Tolerance())
    np.testing.assert_array_equal(cmd.u, [1.0, -1.0, 1.0, -1.0])


@pytest.mark.parametrize(
    ("t_body", "theta"),
    [
        ([0.05, 0.0, 0.0], 0.0),
        ([0.0, 0.0, 0.0], math.radians(2.9)),
        ([0.06, -0.06, 0.05], -math.radians(2.0)),
        ([0.1, 0.0, 0.0], math.radians(3.0)),  # on the boundary: ≤ counts
    ],
)
def test_converged_inside_bands_hovers(t_body: list[float], theta: float) -> None:
    cmd = paper_command(make_error(t_body, theta), PaperGains(), Tolerance())
    assert cmd.converged
    np.testing.assert_array_equal(cmd.u, np.zeros(4))


@pytest.mark.parametrize(
    ("t_body", "theta"),
    [
        ([0.05, 0.0, 0.0], math.radians(4.0)),  # position in band, yaw out
        ([0.2, 0.0, 0.0], 0.0),  # yaw in band, position out
        ([0.0, 0.0, -0.11], 0.0),  # altitude alone counts in |T|
    ],
)
def test_not_converged_when_either_band_is_left(t_body: list[float], theta: float) -> None:
    cmd = paper_command(make_error(t_body, theta), PaperGains(), Tolerance())
    assert not cmd.converged
    assert np.any(cmd.u != 0.0)


def test_non_finite_error_raises() -> None:
    with pytest.raises(GeometryError):
        paper_command(make_error([math.nan, 0.0, 0.0], 0.0, distance=1.0))
    with pytest.raises(GeometryError):
        paper_command(make_error([1.0, 0.0, 0.0], math.inf))
    with pytest.raises(GeometryError):
        paper_command(make_error([1.0, 0.0, 0.0], 0.0, distance=math.nan))


@PROPERTY
@given(
    t_body=st.lists(st.floats(-1e300, 1e300), min_size=3, max_size=3),
    theta=st.floats(-math.pi, math.pi),
    gains=st.tuples(*[st.floats(0.0, 1e300)] * 4),
    band=st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 0.5)),
)
def test_never_nan_and_always_saturated(
    t_body: list[float],
    theta: float,
    gains: tuple[float, float, float, float],
    band: tuple[float, float],
) -> None:
    distance = math.hypot(*t_body)
    err = make_error(t_body, theta, distance=distance if math.isfinite(distance) else 1e308)
    cmd = paper_command(err, PaperGains(*gains), Tolerance(*band))
    assert np.all(np.isfinite(cmd.u))
    assert np.all(np.abs(cmd.u) <= 1.0)
    if cmd.converged:
        np.testing.assert_array_equal(cmd.u, np.zeros(4))
    else:
        # Every element has the sign of its error (or is zero).
        errors = [*t_body, theta]
        for u, e in zip(cmd.u, errors, strict=True):
            assert u * e >= 0.0


# --------------------------------------------------------------------------- signs in the loop


@PROPERTY
@given(
    origin=point,
    heading=any_angle,
    ax=st.sampled_from(AXES),
    eps=st.floats(0.06, 1.0),
    r=st.floats(0.2, 1.5),
    direction=st.sampled_from(["ahead", "left", "up"]),
)
def test_command_signs(
    origin: np.ndarray, heading: float, ax: SegmentAxis, eps: float, r: float, direction: str
) -> None:
    """Clockwise of the goal -> vyaw > 0; goal ahead -> vx > 0; left -> vy > 0; above -> vz > 0."""
    shape = FormationShape(2.0, 0.5, 0.5)
    master = master_from(origin, heading, 0.5)
    pm = goal_segment(master, shape).mean(axis=0)
    yaw = heading - AXIS_ANGLE[ax] - eps  # turned clockwise from the goal
    vec = {
        "ahead": np.array([math.cos(yaw), math.sin(yaw), 0.0]),
        "left": np.array([-math.sin(yaw), math.cos(yaw), 0.0]),
        "up": np.array([0.0, 0.0, 1.0]),
    }[direction]
    slave = segment_from_pose(pm - r * vec, yaw, 0.5, ax)
    cmd = paper_command(formation_error(master, slave, shape, ax))
    assert not cmd.converged
    assert cmd.u[3] > 0.0
    index = {"ahead": 0, "left": 1, "up": 2}[direction]
    assert cmd.u[index] > 0.0
    others = [i for i in range(3) if i != index]
    np.testing.assert_allclose(cmd.u[others], 0.0, atol=1e-9)


@settings(deadline=None, max_examples=50)
@given(
    origin=point,
    heading=any_angle,
    ax=st.sampled_from(AXES),
    start=point,
    start_yaw=any_angle,
    which=st.sampled_from(["left", "right"]),
)
def test_closed_loop_converges_on_an_ideal_drone(
    origin: np.ndarray,
    heading: float,
    ax: SegmentAxis,
    start: np.ndarray,
    start_yaw: float,
    which: Side,
) -> None:
    """A kinematic drone (velocity = u × limits) under the law reaches the band.

    This checks that the signs of the whole chain agree: geometry -> law ->
    body-frame motion. Limits: 1 m/s horizontal, 0.7 m/s vertical, 1.75 rad/s
    yaw; updates every 1/6 s as in the paper.
    """
    shape = FormationShape(2.0, 0.5, 0.5, which)
    master = master_from(origin, heading, 0.5)
    pos, yaw, dt = start.astype(float), start_yaw, 1.0 / 6.0
    for _ in range(2000):
        slave = segment_from_pose(pos, yaw, 0.5, ax)
        cmd = paper_command(formation_error(master, slave, shape, ax))
        if cmd.converged:
            break
        vx, vy, vz, vyaw = cmd.u
        c, s = math.cos(yaw), math.sin(yaw)
        pos = pos + dt * np.array([c * vx - s * vy, s * vx + c * vy, 0.7 * vz])
        yaw += dt * 1.75 * vyaw
    else:
        pytest.fail("did not converge")
