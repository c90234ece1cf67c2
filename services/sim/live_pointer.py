"""The simulated pointer moved live: a path played as ``PointerSet`` messages.

The simulator, run with ``--live`` (``wingman up --sim`` does), puts the pointer
wherever a ``PointerSet`` on ``{prefix}/sim/pointer/set`` says, and holds it
there. A :class:`PointerPlayer` evaluates a :class:`PointerPath` on its own
clock and puts the pose there ``rate_hz`` times a second (:func:`put_rate_hz`:
twice the mocap rate, so every mocap frame sees a pose at most half a frame
old). Its clock starts when the caller says, not when the simulator started: a
step of an experiment then begins at a known moment (after the take-off, at the
assignment).

Paths (anything with ``pose(t) -> PointerPose``):

* :class:`RelativeScript`: one of the simulator's own ``--pointer`` scripts
  (:func:`services.sim.pointer.parse_pointer_script`) played relative to its
  first pose: ``pose(t) = script(t) - script(0) + origin`` (yaw likewise),
  ``origin`` being where the pointer is when it starts. Scripts that already
  start at their origin (``fig4``, ``fig5``, ``line``) are unchanged; a
  ``circle``, which starts one radius from its centre, is shifted so that it
  starts where the pointer is instead of jumping there.
* :class:`Glide`: from one pose to another in a straight line at a speed, as a
  hand carries the pointer (``wingman pointer goto``).
* :class:`FileTrack`: a trajectory file's world poses, glided to first.
* :class:`services.sim.teleop.Teleop`: wherever the keys say.

:func:`check_fence` tells, before anything moves, whether a path would leave
the fleet's geofence.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from services.sim.pointer import PointerScript, parse_pointer_script, pointer_body
from shared.errors import WingmanError
from shared.fleet import Fleet, Geofence
from shared.geometry import yaw_from_quaternion
from shared.models.base import Vec3
from shared.models.pointer import PointerSet
from shared.trajectory import Track, read_trajectory

log = logging.getLogger("wingman.sim.pointer")

#: Samples a second when a path is checked against the geofence.
FENCE_CHECK_HZ = 50.0


@dataclass(frozen=True)
class PointerPose:
    """The pointer's world position (m) and yaw (rad, CCW from x)."""

    position: Vec3
    yaw: float


class PointerPath(Protocol):
    """A pose for every time since the path started."""

    def pose(self, t: float) -> PointerPose:
        """The pointer's pose ``t`` s after the start."""
        ...


class GeofenceError(WingmanError):
    """A path would take the pointer out of the fleet's geofence.

    Args:
        what: the path, e.g. ``"circle:radius=3"`` or ``"the goal"``.
        breach: which face it crosses, from :meth:`shared.fleet.Geofence.breach`.
        at_s: when, s after the start (None: a single pose).
    """

    def __init__(self, what: str, breach: str, at_s: float | None = None) -> None:
        self.what = what
        self.breach = breach
        when = "" if at_s is None else f" {at_s:.2f} s in"
        super().__init__(
            f"{what} would take the pointer out of the fleet file's geofence{when}: {breach}"
        )


def wrap(angle: float) -> float:
    """``angle`` in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def put_rate_hz(fleet: Fleet) -> float:
    """How often a player puts a pose: twice the fleet's mocap rate."""
    return 2.0 * fleet.mocap.rate_hz


class RelativeScript:
    """A script moved so that it starts at ``origin``."""

    def __init__(self, spec: str, fleet: Fleet, origin: PointerPose) -> None:
        self.spec = spec
        self._script: PointerScript = parse_pointer_script(spec, fleet)
        p0, q0 = self._script.pose_at(0.0)
        self._p0 = np.asarray(p0, dtype=float)
        self._yaw0 = yaw_from_quaternion(q0)
        self.origin = origin

    @property
    def span_s(self) -> float:
        """Every pose of the script is taken in ``[0, span_s]``."""
        return self._script.span_s

    @property
    def repeats(self) -> bool:
        """Whether it goes on for ever (``line``, ``circle``) rather than end at ``span_s``."""
        return self._script.repeats

    def pose(self, t: float) -> PointerPose:
        """The pointer's pose ``t`` s after the script starts."""
        p, q = self._script.pose_at(max(0.0, t))
        shifted = np.asarray(p, dtype=float) - self._p0 + np.asarray(self.origin.position)
        yaw = wrap(self.origin.yaw + (yaw_from_quaternion(q) - self._yaw0))
        return PointerPose((float(shifted[0]), float(shifted[1]), float(shifted[2])), yaw)


@dataclass(frozen=True)
class Glide:
    """From ``start`` to ``end`` in a straight line, at ``speed_m_s``, turning the short way
    at ``turn_rad_s``; both finish together, with a smooth (cosine) profile, so the
    fastest point is pi/2 times the mean speed."""

    start: PointerPose
    end: PointerPose
    speed_m_s: float = 0.5
    turn_rad_s: float = math.radians(90.0)

    @property
    def span_s(self) -> float:
        """How long the glide takes, s."""
        distance = float(np.linalg.norm(np.subtract(self.end.position, self.start.position)))
        turn = abs(wrap(self.end.yaw - self.start.yaw))
        return max(distance / self.speed_m_s, turn / self.turn_rad_s)

    def pose(self, t: float) -> PointerPose:
        span = self.span_s
        a = 1.0 if span <= 0 or t >= span else 0.5 - 0.5 * math.cos(math.pi * max(t, 0.0) / span)
        p0, p1 = np.asarray(self.start.position), np.asarray(self.end.position)
        p = p0 + a * (p1 - p0)
        yaw = wrap(self.start.yaw + a * wrap(self.end.yaw - self.start.yaw))
        return PointerPose((float(p[0]), float(p[1]), float(p[2])), yaw)


class FileTrack:
    """A trajectory file's world poses (times from its first sample), after a glide from
    ``origin`` to its first pose; the last pose is held at the end.

    Raises:
        ConfigError: the file does not parse (``shared/trajectory.py``).
        OSError: it cannot be read.
    """

    def __init__(self, path: Path, body: str, origin: PointerPose, speed_m_s: float) -> None:
        samples = read_trajectory(path, body)
        mine = [s for s in samples if s.body in (body, path.stem)] or samples
        self.track = Track(mine)
        p, q = self.track.pose_at(float(self.track.t[0]))
        first = PointerPose((float(p[0]), float(p[1]), float(p[2])), yaw_from_quaternion(q))
        self.glide = Glide(origin, first, speed_m_s)

    @property
    def span_s(self) -> float:
        return self.glide.span_s + self.track.duration

    def pose(self, t: float) -> PointerPose:
        if t < self.glide.span_s:
            return self.glide.pose(t)
        p, q = self.track.pose_at(float(self.track.t[0]) + t - self.glide.span_s)
        return PointerPose((float(p[0]), float(p[1]), float(p[2])), yaw_from_quaternion(q))

    def corners(self) -> Iterator[tuple[float, PointerPose]]:
        """Every pose the path turns at, with its time: the glide's ends and each sample
        (between them it moves in straight lines)."""
        yield 0.0, self.glide.start
        for t in self.track.t:
            at = self.glide.span_s + float(t - self.track.t[0])
            yield at, self.pose(at)


def check_fence(
    what: str, path: PointerPath, span_s: float, fence: Geofence | None, hz: float = FENCE_CHECK_HZ
) -> None:
    """Raise :class:`GeofenceError` if ``path`` leaves ``fence`` in ``[0, span_s]``.

    A :class:`Glide` and a :class:`FileTrack` move in straight lines between
    their corners, and the fence is a box, so their corners are checked; any
    other path is sampled ``hz`` times a second (and at ``span_s``).
    """
    if fence is None:
        return
    if isinstance(path, Glide):
        points: Iterator[tuple[float, PointerPose]] = iter(
            ((0.0, path.start), (path.span_s, path.end))
        )
    elif isinstance(path, FileTrack):
        points = path.corners()
    else:
        n = max(1, math.ceil(span_s * hz))
        points = ((span_s * i / n, path.pose(span_s * i / n)) for i in range(n + 1))
    for at, pose in points:
        breach = fence.breach(pose.position)
        if breach:
            raise GeofenceError(what, breach, at)


def start_pose(fleet: Fleet) -> PointerPose:
    """The pointer's start pose in the fleet file.

    Raises:
        ValueError: the fleet has no body other than its drones.
    """
    body = pointer_body(fleet)
    if body is None:
        raise ValueError("the fleet file has no pointer (a body that is not a drone)")
    x, y, z = body.start.position
    return PointerPose((float(x), float(y), float(z)), math.radians(body.start.yaw_deg))


class PointerPlayer:
    """Puts a path's poses on the bus from a thread, until its end or :meth:`stop`.

    Args:
        script: what to play.
        put: sends one ``PointerSet`` (e.g. a :class:`shared.bus.Publisher`'s ``put``).
        rate_hz: poses a second.
        duration_s: stop after this long (None: until :meth:`stop`); the pose at
            exactly ``duration_s`` is the last one put.
        body: the body moved.
    """

    def __init__(
        self,
        script: PointerPath,
        put: Callable[[PointerSet], None],
        rate_hz: float,
        duration_s: float | None = None,
        body: str = "pointer",
    ) -> None:
        self.script = script
        self._put = put
        self._period = 1.0 / rate_hz
        self._duration = duration_s
        self._body = body
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pointer", daemon=True)
        self.last = script.pose(0.0)
        self.sent = 0
        self.late = 0  # ticks that started more than one period late
        self.failed: Exception | None = None

    def start(self) -> PointerPlayer:
        """Start playing now."""
        self._t0 = time.monotonic()
        self._thread.start()
        return self

    def stop(self) -> PointerPose:
        """Stop (at once) and return the last pose put."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        return self.last

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait for a path with a duration to end; whether it has."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    @property
    def running(self) -> bool:
        """Whether it still plays."""
        return self._thread.is_alive()

    def _send(self, t: float) -> None:
        try:
            pose = self.script.pose(t)
            self._put(PointerSet(body=self._body, position=pose.position, yaw=pose.yaw))
        except Exception as err:  # a closed session at shutdown must not kill the thread noisily
            log.exception("cannot put the pointer's pose")
            self.failed = err
            self._stop.set()
            return
        self.last = pose
        self.sent += 1

    def _run(self) -> None:
        tick = 0
        while not self._stop.is_set():
            t = time.monotonic() - self._t0
            if self._duration is not None and t >= self._duration:
                self._send(self._duration)
                return
            self._send(t)
            tick += 1
            delay = self._t0 + tick * self._period - time.monotonic()
            if delay < -self._period:
                self.late += 1
                tick = int((time.monotonic() - self._t0) / self._period) + 1
                delay = self._t0 + tick * self._period - time.monotonic()
            self._stop.wait(max(0.0, delay))
