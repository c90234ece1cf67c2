"""One slave's formation tracking, pure: poses in, a command out.

A :class:`FormationTracker` holds what one assignment needs between frames:
the velocity estimators (the slave's own midpoint, the master's midpoint and
its heading rate, all from poses; the goal's velocity follows from them since
the goal is fixed in the master's frame) and the control law. The service loop
feeds it every pose and asks it for a command at most ``control_rate_hz``
times a second; the offline bench drives it the same way. No Zenoh, no clock:
every time comes from the poses' ``stamp_ns``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.airframe import Airframe
from shared.fleet import ControlConfig
from shared.geometry import (
    MIN_SEGMENT_XY_M,
    FloatArray,
    FormationError,
    SegmentAxis,
    formation_error,
    wrap_angle,
)
from shared.laws.default import DefaultLaw, DefaultParams
from shared.laws.latched import LatchedPaperLaw
from shared.laws.paper import PaperGains, Tolerance
from shared.laws.predictive import PredictiveLaw, PredictiveParams
from shared.laws.protocol import ControlLaw
from shared.laws.velocity import VelocityEstimator, VelocityParams
from shared.models import BodyPose, FormationSpec

#: Longest step handed to a law, s: after a longer pause the law starts afresh.
MAX_STEP_S = 0.5
#: The master's motion is a parabola fitted over this window (velocity and
#: acceleration at the newest pose, no lag for a steadily accelerating master;
#: the longer window keeps the mocap noise out of the acceleration).
MASTER_WINDOW = VelocityParams(window_s=0.25)
#: m/s: a drone master's motion is fed forward not at all while its slave's goal's
#: speed, smoothed over ``DRONE_MASTER_SPEED_TAU_S``, is below the first speed, whole
#: above the second, and in proportion between (a pointer's is always fed forward
#: whole). A still drone's motion is its own small corrections and noise, and fed
#: forward whole they grow down a chain: offline, behind a still master, a chain of 12
#: on the default law had |T| p95 0.006 m at the first slave and 0.88 m at the last,
#: about twice as much at each link. With the smoothed gate the last is 0.021 m, and
#: still 0.022 m with 4 ms of stamp jitter (a loaded host's) or 0.024 m with 2 mm of
#: marker noise; gated on the unsmoothed speed it held only without them (0.70 m with
#: the jitter). Moving chains are fed forward as before (``bench.convergence``'s sine
#: chain: the last slave 0.043 / 0.109 m mean / max, 0.043 / 0.110 before the gate;
#: its brisk chain the same).
DRONE_MASTER_STILL_MPS = 0.03
DRONE_MASTER_MOVING_MPS = 0.08
#: s, the time constant of the drone master's smoothed speed.
DRONE_MASTER_SPEED_TAU_S = 1.0


def drone_share(speed_mps: float) -> float:
    """The share of a drone master's motion fed forward when its slave's goal moves at
    ``speed_mps`` (m/s, horizontal, smoothed): 0 below ``DRONE_MASTER_STILL_MPS``, 1
    above ``DRONE_MASTER_MOVING_MPS``."""
    lo, hi = DRONE_MASTER_STILL_MPS, DRONE_MASTER_MOVING_MPS
    return min(1.0, max(0.0, (speed_mps - lo) / (hi - lo)))


def tolerance_of(spec: FormationSpec) -> Tolerance:
    """Δ and δ of a spec."""
    return Tolerance(position_m=spec.position_tolerance_m, yaw_rad=spec.yaw_tolerance_rad)


def make_law(spec: FormationSpec, control: ControlConfig, airframe: Airframe) -> ControlLaw:
    """A fresh law instance for ``spec``: 'paper' (Eq. 8, latched), 'default' or
    'predictive' (both predict with ``airframe``)."""
    tol = tolerance_of(spec)
    if spec.law == "paper":
        g = control.paper_gains
        return LatchedPaperLaw(PaperGains(kx=g.kx, ky=g.ky, kz=g.kz, kyaw=g.kyaw), tol)
    if spec.law == "predictive":
        return PredictiveLaw(PredictiveParams(airframe=airframe, tolerance=tol))
    return DefaultLaw(DefaultParams(airframe=airframe, tolerance=tol))


class _AngleRate:
    """Rate of an angle from timestamped samples (unwrapped, least squares)."""

    def __init__(self, params: VelocityParams | None = None) -> None:
        self._est = VelocityEstimator(params)
        self._last: float | None = None
        self._unwrapped = 0.0

    def update(self, stamp_ns: int, angle: float, frame_seq: int | None) -> None:
        if self._last is None:
            self._unwrapped = angle
        else:
            self._unwrapped += wrap_angle(angle - self._last)
        self._last = angle
        self._est.update(stamp_ns, (self._unwrapped, 0.0, 0.0), frame_seq)

    def rate(self) -> float:
        return float(self._est.velocity()[0])

    def motion(self) -> tuple[float, float]:
        """Rate (rad/s) and angular acceleration (rad/s²) at the newest sample."""
        rate, accel = self._est.motion()
        return float(rate[0]), float(accel[0])


@dataclass(frozen=True)
class TrackResult:
    """One step's outcome.

    Attributes:
        u: ``[vx, vy, vz, vyaw]``, body FLU, each in [-1, 1]; zero when converged.
        converged: the law says hover: the slave holds its place in the formation.
        within_tolerance: ``|T| ≤ Δ`` and ``|θ| ≤ δ`` right now.
        error: the formation error it was computed from.
        slave_velocity: m/s, world, the slave's estimated velocity.
    """

    u: FloatArray
    converged: bool
    within_tolerance: bool
    error: FormationError
    slave_velocity: FloatArray


class FormationTracker:
    """Estimators and law of one slave under one assignment.

    Args:
        spec: the formation.
        control: the fleet's control defaults (paper gains).
        airframe: the slave's airframe (``Fleet.airframe``), for the default law.
        segment_axis: the slave's body axis along q1 -> q2.
        law: a law instance to use instead of the spec's (for tuning).
        master_is_drone: the master is another drone (a chain), not a pointer: its
            motion is fed forward by :func:`drone_share`.
    """

    def __init__(
        self,
        spec: FormationSpec,
        control: ControlConfig,
        airframe: Airframe,
        segment_axis: SegmentAxis = "+y",
        law: ControlLaw | None = None,
        master_is_drone: bool = False,
    ) -> None:
        self.spec = spec
        self.master_is_drone = master_is_drone
        #: A drone master's goal speed, m/s, smoothed, and the stamp it is at (ns).
        self._goal_speed: tuple[float, int] | None = None
        self.shape = spec.geometry
        self.tolerance = tolerance_of(spec)
        self.segment_axis = segment_axis
        self.law = law if law is not None else make_law(spec, control, airframe)
        self._own = VelocityEstimator()
        self._master_mid = VelocityEstimator(MASTER_WINDOW)
        self._heading = _AngleRate(MASTER_WINDOW)
        self._last_step_ns: int | None = None

    def observe_own(self, pose: BodyPose) -> None:
        """Feed a tracked pose of the slave itself."""
        (x1, y1, z1), (x2, y2, z2) = pose.segment
        self._own.update(
            pose.stamp_ns, ((x1 + x2) / 2, (y1 + y2) / 2, (z1 + z2) / 2), pose.frame_seq
        )

    def observe_master(self, pose: BodyPose) -> None:
        """Feed a tracked pose of the master: its midpoint's velocity and its turn rate."""
        (x1, y1, z1), (x2, y2, z2) = pose.segment
        self._master_mid.update(
            pose.stamp_ns, ((x1 + x2) / 2, (y1 + y2) / 2, (z1 + z2) / 2), pose.frame_seq
        )
        if math.hypot(x2 - x1, y2 - y1) > MIN_SEGMENT_XY_M:
            self._heading.update(pose.stamp_ns, math.atan2(y2 - y1, x2 - x1), pose.frame_seq)

    def goal_motion(
        self, error: FormationError, master: BodyPose
    ) -> tuple[FloatArray, FloatArray, float, FloatArray]:
        """The goal midpoint's velocity (m/s) and acceleration (m/s²), world, the
        master's turn rate (rad/s), and the goal's offset r from the master's
        midpoint (m, world; z 0).

        The goal is fixed in the master's frame at r from the master's midpoint, so it
        moves at ``v + ω × r`` and accelerates at ``a + α × r - ω² r`` (``v``, ``a``
        the midpoint's, ``ω``, ``α`` the heading's rate and angular acceleration,
        all from a parabola fitted to the master's recent poses), both scaled by
        :func:`drone_share` of their smoothed speed when the master is a drone.
        """
        (vx, vy, vz), (ax, ay, az) = (x.tolist() for x in self._master_mid.motion())
        w, alpha = self._heading.motion()
        (x1, y1, _), (x2, y2, _) = master.segment
        (gx1, gy1, _), (gx2, gy2, _) = error.goal.tolist()
        rx = (gx1 + gx2) / 2 - (x1 + x2) / 2
        ry = (gy1 + gy2) / 2 - (y1 + y2) / 2
        gvx, gvy = vx - w * ry, vy + w * rx
        k = (
            self._drone_share(math.hypot(gvx, gvy), master.stamp_ns)
            if self.master_is_drone
            else 1.0
        )
        velocity = np.array((gvx, gvy, vz)) * k
        acceleration = (
            np.array((ax - alpha * ry - w * w * rx, ay + alpha * rx - w * w * ry, az)) * k
        )
        return velocity, acceleration, w, np.array((rx, ry, 0.0))

    def _drone_share(self, speed_mps: float, stamp_ns: int) -> float:
        """:func:`drone_share` of the goal's speed smoothed over ``DRONE_MASTER_SPEED_TAU_S``."""
        if self._goal_speed is None:
            smoothed = speed_mps
        else:
            before, then = self._goal_speed
            dt = max(0.0, (stamp_ns - then) * 1e-9)
            smoothed = before + (1.0 - math.exp(-dt / DRONE_MASTER_SPEED_TAU_S)) * (
                speed_mps - before
            )
        self._goal_speed = (smoothed, stamp_ns)
        return drone_share(smoothed)

    def step(self, own: BodyPose, master: BodyPose) -> TrackResult:
        """The command for the latest poses (raises GeometryError if degenerate)."""
        error = formation_error(master.segment, own.segment, self.shape, self.segment_axis)
        stamp = max(own.stamp_ns, master.stamp_ns)
        if self._last_step_ns is None:
            dt = 0.0
        else:
            dt = (stamp - self._last_step_ns) * 1e-9
            if dt > MAX_STEP_S:
                self.law.reset()
                dt = 0.0
        self._last_step_ns = stamp
        v_own = self._own.velocity()
        v_goal, a_goal, turn, offset = self.goal_motion(error, master)
        u, converged = self.law.step(error, v_own, v_goal, max(dt, 0.0), turn, a_goal, offset)
        within = (
            error.distance_m <= self.tolerance.position_m
            and abs(error.theta) <= self.tolerance.yaw_rad
        )
        return TrackResult(
            u=u,
            converged=converged,
            within_tolerance=within,
            error=error,
            slave_velocity=v_own,
        )

    def note_hover(self) -> None:
        """The slave was made to hover for another reason (failsafe): the law starts afresh."""
        self.law.reset()
        self._last_step_ns = None
