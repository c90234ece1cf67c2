"""Formation geometry: the paper's Eqs. 1-6, generalised.

Everything here is pure: numpy arrays and floats in, numbers out. Degenerate or
non-finite input raises :class:`~shared.errors.GeometryError`; no function
returns NaN. The ``*_floats`` functions are the one exception: for hot paths
(mocap ingestion), they take plain floats that the caller has checked, and
check nothing themselves.

Conventions
-----------
* World frame: right-handed, z up, metres ("m, world ENU").
* Angles: radians, counter-clockwise (CCW) seen from above, wrapped to
  (-π, π]. Yaw is measured CCW from world +x.
* Body frame: FLU (x_b forward, y_b left, z_b up), origin at the body.
* A *segment* is a float array of shape (2, 3): first point -> second point,
  m, world ENU. The master segment is O -> p, the slave segment q1 -> q2.
  O may be anywhere, not only at the world origin.
* Only the xy projection of a segment gives directions; z gives altitude.

The sketch, the goal's construction and why the body-frame translation is
T rotated by -ψ rather than the paper's Eq. 5: ``docs/geometry.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Real
from types import MappingProxyType
from typing import Final, Literal, get_args

import numpy as np
import numpy.typing as npt

from shared.errors import GeometryError

FloatArray = npt.NDArray[np.float64]

Side = Literal["left", "right"]
"""Which side of the master's heading the slave flies on."""

SegmentAxis = Literal["+x", "-x", "+y", "-y"]
"""The slave's body axis along which its segment q1 -> q2 lies."""

AXIS_ANGLE: Final[Mapping[str, float]] = MappingProxyType(
    {
        "+x": 0.0,
        "+y": math.pi / 2.0,
        "-x": math.pi,
        "-y": -math.pi / 2.0,
    }
)
"""Angle of each :data:`SegmentAxis` from body +x, rad, CCW about z_b."""

MIN_SEGMENT_XY_M: Final[float] = 1e-6
"""A segment's xy length must exceed this to give a direction, m."""

_TWO_PI: Final[float] = 2.0 * math.pi


def _finite_real(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise GeometryError(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise GeometryError(f"{name} must be finite, got {out!r}")
    return out


def _positive_length(value: object, name: str) -> float:
    out = _finite_real(value, name)
    if out <= 0.0:
        raise GeometryError(f"{name} must be a positive length in m, got {out!r}")
    return out


def _axis_angle(axis: object) -> float:
    if axis not in AXIS_ANGLE:
        raise GeometryError(
            f"segment axis must be one of {list(get_args(SegmentAxis))}, got {axis!r}"
        )
    return AXIS_ANGLE[str(axis)]


def wrap_angle(angle: float) -> float:
    """Wrap an angle to (-π, π].

    Args:
        angle: rad, any finite value.

    Returns:
        The equivalent angle in (-π, π], rad.

    Raises:
        GeometryError: the angle is NaN or infinite.
    """
    return _wrap(_finite_real(angle, "angle"))


def _wrap(angle: float) -> float:
    """:func:`wrap_angle` of a float known to be finite."""
    r = math.remainder(angle, _TWO_PI)  # in [-π, π]
    if r <= -math.pi:
        r += _TWO_PI
    return r


def _all_finite(values: tuple[float, ...]) -> bool:
    """Whether every value is finite: one sum when they are (a NaN or an infinity, or
    an overflow, makes the sum non-finite), a look at each only when it is not."""
    return math.isfinite(sum(values)) or all(math.isfinite(v) for v in values)


Segment6 = tuple[float, float, float, float, float, float]
"""A segment as plain floats: x1, y1, z1, x2, y2, z2 (m, world ENU)."""


def _segment_floats(segment: object, name: str) -> Segment6:
    """The six coordinates of a (2, 3) segment, checked finite.

    A wire model's segment (two tuples of three floats) is read as it is; any
    other input goes through numpy to be checked for shape and type.
    """
    if type(segment) is tuple and len(segment) == 2:
        first, second = segment
        if type(first) is tuple and type(second) is tuple and len(first) == len(second) == 3:
            values = first + second
            if all(type(v) is float for v in values) and _all_finite(values):
                return values
    try:
        arr = np.array(segment, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{name} is not a numeric array: {exc}") from None
    if arr.shape != (2, 3):
        raise GeometryError(f"{name} must have shape (2, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} has non-finite coordinates (NaN or inf): {arr.tolist()}")
    return tuple(arr.ravel().tolist())  # type: ignore[return-value]  # shape (2, 3): six floats


def _as_segment(segment: object, name: str) -> tuple[Segment6, float, float]:
    """Validate a segment; return its coordinates and its xy unit direction (dx, dy)."""
    seg = _segment_floats(segment, name)
    dx, dy = seg[3] - seg[0], seg[4] - seg[1]
    # Python floats overflow to inf silently; the check below turns that into an error.
    length = math.hypot(dx, dy)
    if not math.isfinite(length):
        raise GeometryError(f"{name} is too long to compute with (coordinates overflow)")
    if length <= MIN_SEGMENT_XY_M:
        raise GeometryError(
            f"{name} has xy length {length:.3g} m, not more than {MIN_SEGMENT_XY_M:g} m: "
            "its two points coincide in the xy plane and give no direction"
        )
    return seg, dx / length, dy / length


@dataclass(frozen=True)
class FormationShape:
    """The shape the slave keeps relative to the master.

    Attributes:
        distance_m: L, m: distance from the master's segment to the goal's
            midline, along the master's normal.
        master_span_m: L_p, m: configured length of the master segment O -> p.
        slave_span_m: L_q, m: length of the goal segment p1 -> p2 (the
            slave's marker spacing).
        side: ``"left"`` puts the goal on +n (CCW of the master heading),
            ``"right"`` on -n.
        altitude_offset_m: m, added to the master's mean z for the goal z.

    Raises:
        GeometryError: a length is not positive and finite, the offset is not
            finite, or the side is unknown.
    """

    distance_m: float
    master_span_m: float
    slave_span_m: float
    side: Side = "left"
    altitude_offset_m: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance_m", _positive_length(self.distance_m, "distance_m"))
        object.__setattr__(
            self, "master_span_m", _positive_length(self.master_span_m, "master_span_m")
        )
        object.__setattr__(
            self, "slave_span_m", _positive_length(self.slave_span_m, "slave_span_m")
        )
        object.__setattr__(
            self, "altitude_offset_m", _finite_real(self.altitude_offset_m, "altitude_offset_m")
        )
        if self.side not in get_args(Side):
            raise GeometryError(f"side must be 'left' or 'right', got {self.side!r}")


def _finite_all(values: tuple[float, ...], what: str) -> None:
    if not _all_finite(values):
        raise GeometryError(f"{what} is not finite (coordinates too large to compute with)")


def _goal(
    master: Segment6, dx: float, dy: float, shape: FormationShape
) -> tuple[Segment6, float, float]:
    """Goal segment p1 -> p2 as floats and its midpoint pm's x and y, m, world ENU."""
    s = 1.0 if shape.side == "left" else -1.0
    along, across = shape.master_span_m / 2.0, s * shape.distance_m
    # pm = O + (L_p/2)·d + s·L·n, with n = (-dy, dx)
    pmx = master[0] + along * dx - across * dy
    pmy = master[1] + along * dy + across * dx
    hx, hy = (shape.slave_span_m / 2.0) * dx, (shape.slave_span_m / 2.0) * dy
    z = (master[2] + master[5]) / 2.0 + shape.altitude_offset_m
    goal = (pmx - hx, pmy - hy, z, pmx + hx, pmy + hy, z)
    _finite_all(goal, "goal segment")
    return goal, pmx, pmy


def _frozen_array(values: tuple[float, ...], shape: tuple[int, ...]) -> FloatArray:
    arr = np.array(values)
    if arr.shape != shape:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


def goal_segment(master: npt.ArrayLike, shape: FormationShape) -> FloatArray:
    """Where the slave's segment should be (paper Eqs. 1-2, generalised).

    Args:
        master: segment O -> p, shape (2, 3), m, world ENU.
        shape: the formation.

    Returns:
        The goal segment p1 -> p2, shape (2, 3), m, world ENU, read-only:
        ``pm ∓ (L_q/2)·d`` with ``pm = O + (L_p/2)·d ± L·n`` (+ on the left),
        at z = mean z of O and p plus ``altitude_offset_m``.

    Raises:
        GeometryError: the master segment is malformed, non-finite or has no
            xy length.
    """
    seg, dx, dy = _as_segment(master, "master segment O->p")
    return _frozen_array(_goal(seg, dx, dy, shape)[0], (2, 3))


@dataclass(frozen=True, eq=False)
class FormationError:
    """How far the slave is from its place in the formation.

    Attributes:
        goal: goal segment p1 -> p2, shape (2, 3), m, world ENU.
        translation: T = pm - qm (Eq. 3), shape (3,), m, world ENU.
        distance_m: |T|, m.
        theta: θ, rad, CCW, in (-π, π]: the yaw that turns the slave's
            direction q1 -> q2 onto the goal direction in xy (Eq. 4 with its
            sign). Positive means the slave must turn CCW.
        master_heading: ω, rad, CCW from world +x, in (-π, π]: direction of
            O -> p in xy.
        slave_yaw: ψ, rad, CCW from world +x, in (-π, π]: the slave's body
            x heading, from its segment direction minus the segment axis angle.
        translation_body: T in the slave's body frame, shape (3,), m, body
            FLU: T's xy part rotated by -ψ, z unchanged (replaces Eqs. 5-6).
    """

    goal: FloatArray
    translation: FloatArray
    distance_m: float
    theta: float
    master_heading: float
    slave_yaw: float
    translation_body: FloatArray


def formation_error(
    master: npt.ArrayLike,
    slave: npt.ArrayLike,
    shape: FormationShape,
    segment_axis: SegmentAxis = "+y",
) -> FormationError:
    """Translation and rotation that bring the slave onto its goal (Eqs. 1-6).

    Args:
        master: segment O -> p, shape (2, 3), m, world ENU.
        slave: segment q1 -> q2, shape (2, 3), m, world ENU.
        shape: the formation.
        segment_axis: the slave's body axis along which q1 -> q2 lies.

    Returns:
        The :class:`FormationError` (all arrays read-only).

    Raises:
        GeometryError: a segment is malformed, non-finite or has no xy
            length, the axis is unknown, or the result overflows.
    """
    axis_angle = _axis_angle(segment_axis)
    m, dx, dy = _as_segment(master, "master segment O->p")
    q, ex, ey = _as_segment(slave, "slave segment q1->q2")

    goal, pmx, pmy = _goal(m, dx, dy, shape)
    # T = pm - qm (Eq. 3)
    tx = pmx - (q[0] + q[3]) / 2.0
    ty = pmy - (q[1] + q[4]) / 2.0
    tz = goal[2] - (q[2] + q[5]) / 2.0
    _finite_all((tx, ty, tz), "translation T")
    distance = math.hypot(tx, ty, tz)
    if not math.isfinite(distance):
        raise GeometryError("translation T is too long to compute with")

    # Signed angle from the slave's direction e to the goal direction d.
    theta = _wrap(math.atan2(ex * dy - ey * dx, ex * dx + ey * dy))
    omega = _wrap(math.atan2(dy, dx))
    psi = _wrap(math.atan2(ey, ex) - axis_angle)

    c, sn = math.cos(psi), math.sin(psi)
    body = (c * tx + sn * ty, -sn * tx + c * ty, tz)
    _finite_all(body, "body translation")

    return FormationError(
        goal=_frozen_array(goal, (2, 3)),
        translation=_frozen_array((tx, ty, tz), (3,)),
        distance_m=distance,
        theta=theta,
        master_heading=omega,
        slave_yaw=psi,
        translation_body=_frozen_array(body, (3,)),
    )


def segment_from_pose(
    position: npt.ArrayLike,
    yaw: float,
    span_m: float,
    axis: SegmentAxis = "+y",
) -> FloatArray:
    """The two formation points of a body, from its pose.

    Args:
        position: body origin, shape (3,), m, world ENU; the segment's midpoint.
        yaw: body x heading, rad, CCW from world +x.
        span_m: distance between the two points, m, positive.
        axis: the body axis along which the first -> second point lies.

    Returns:
        Segment, shape (2, 3), m, world ENU, read-only: centred on
        ``position``, along ``axis`` rotated by ``yaw``, in the horizontal
        plane at the body's z.

    Raises:
        GeometryError: non-finite or malformed input, non-positive span or an
            unknown axis.
    """
    try:
        pos = np.array(position, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"position is not a numeric array: {exc}") from None
    if pos.shape != (3,):
        raise GeometryError(f"position must have shape (3,), got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        raise GeometryError(f"position has non-finite coordinates (NaN or inf): {pos.tolist()}")
    yaw = _finite_real(yaw, "yaw")
    _axis_angle(axis)
    span_m = _positive_length(span_m, "span_m")
    x, y, z = (float(v) for v in pos)
    first, second = segment_from_pose_floats(x, y, z, yaw, span_m, axis)
    _finite_all(first + second, "segment from pose")
    return _frozen_array(first + second, (2, 3))


def segment_from_pose_floats(
    x: float, y: float, z: float, yaw: float, span_m: float, axis: SegmentAxis
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """:func:`segment_from_pose` on plain floats and without its checks, for hot paths.

    Mocap ingestion calls it for every body of every frame (its cost:
    ``docs/benchmarks.md``). The caller vouches for the input: finite floats,
    ``span_m`` positive, ``axis`` one of :data:`SegmentAxis`.

    Returns:
        The first and the second point, m, world ENU, as ``(x, y, z)`` tuples.
    """
    heading = yaw + AXIS_ANGLE[axis]
    half = span_m / 2.0
    hx, hy = half * math.cos(heading), half * math.sin(heading)
    return (x - hx, y - hy, z), (x + hx, y + hy, z)


def yaw_from_quaternion(q: npt.ArrayLike) -> float:
    """Heading of a body's x axis from its orientation quaternion.

    Args:
        q: unit (or any non-zero) quaternion ``(x, y, z, w)``, body FLU to
            world ENU; it is normalised here.

    Returns:
        Yaw, rad, CCW from world +x, in (-π, π]: the ZYX Euler yaw, which is
        the heading of the body x axis projected onto the xy plane.

    Raises:
        GeometryError: malformed or non-finite input, a zero quaternion, or a
            body x axis (nearly) vertical, where yaw is undefined.
    """
    try:
        arr = np.array(q, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"quaternion is not a numeric array: {exc}") from None
    if arr.shape != (4,):
        raise GeometryError(f"quaternion must have shape (4,) as (x, y, z, w), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"quaternion has non-finite components: {arr.tolist()}")
    norm = math.hypot(*(float(v) for v in arr))
    if not math.isfinite(norm) or norm <= 1e-12:
        raise GeometryError(f"quaternion has no usable norm ({norm:.3g}): {arr.tolist()}")
    x, y, z, w = (float(v) / norm for v in arr)
    if math.hypot(*_body_x_in_xy(x, y, z, w)) <= 1e-9:
        raise GeometryError("body x axis is vertical: yaw is undefined")
    return yaw_from_quaternion_floats(x, y, z, w)


def yaw_from_quaternion_floats(x: float, y: float, z: float, w: float) -> float:
    """:func:`yaw_from_quaternion` on plain floats and without its checks, for hot paths.

    Mocap ingestion calls it for every body of every frame (its cost:
    ``docs/benchmarks.md``). The caller vouches for the input:
    a finite unit quaternion ``(x, y, z, w)``. Where the body x axis is
    vertical the yaw is undefined, and the value returned is arbitrary (but
    finite) rather than an error.

    Returns:
        Yaw, rad, CCW from world +x, in (-π, π].
    """
    r00, r10 = _body_x_in_xy(x, y, z, w)
    yaw = math.atan2(r10, r00)  # in [-π, π]
    return math.pi if yaw == -math.pi else yaw


def _body_x_in_xy(x: float, y: float, z: float, w: float) -> tuple[float, float]:
    """The body x axis in world, projected on xy: the rotation matrix's r00 and r10."""
    return 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
