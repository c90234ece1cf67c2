"""Scripted motion of the hand-held pointer (the master), and the arena that serves it.

A script gives the pointer's world pose at any time ``t`` (s since the start):
:meth:`PointerScript.pose_at` returns (position (3,), quaternion (x, y, z, w)).
Scripts start from the pointer's start pose in the fleet file.

``--pointer`` specs (:func:`parse_pointer_script`):

* ``still``: stays at its start pose.
* ``fig4[:toward=d1,distance=1.0,hold=2,move=1]``: the paper's Fig. 4 run, the
  pointer brought 1.0 m toward the drone (by default the first drone) after
  ``hold`` s, over ``move`` s.
* ``fig5[:...]``: Fig. 5, moved 1.5 m away from the drone.
* ``line:dir=x,length=1,speed=0.25``: back and forth along a world axis
  (``x``, ``-y``, ...) from the start, at ``speed`` m/s.
* ``circle:radius=0.5,speed=0.25[,face=tangent]``: round a circle centred on the
  start, at ``speed`` m/s, counter-clockwise; ``face=tangent`` turns the pointer
  to face its motion, otherwise it keeps its start yaw.
* ``brisk[:speed=1]``: a pointer carried at a brisk walk (:class:`Brisk`): a
  sum of sines in x, y, z and yaw, speeds to about 2 m/s (median about 0.9),
  yaw rates to about 1.25 rad/s, height over about 1 m; ``speed`` scales time
  (0.5: the same path at half the speed).
* ``file:PATH``: a TUM or CSV trajectory (``shared/trajectory.py``), times
  relative to its first sample; the last pose is held at the end.
* ``zenoh``: still, and moved live with ``PointerSet`` messages.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np

from shared.fleet import BodyConfig, Fleet
from shared.models.base import Vec3
from shared.models.pointer import PointerSet
from shared.trajectory import Track, read_trajectory

POINTER_HELP = (
    "pointer script: still | fig4[:toward=d1,distance=1.0,hold=2,move=1] | fig5[:...] | "
    "line:dir=x,length=1,speed=0.25 | circle:radius=0.5,speed=0.25[,face=tangent] | "
    "brisk[:speed=1] | "
    "file:PATH (TUM or CSV) | zenoh (moved live on {prefix}/sim/pointer/set)"
)

Pose = tuple[np.ndarray, np.ndarray]


def quaternion_from_yaw(yaw: float) -> np.ndarray:
    """A level body's quaternion (x, y, z, w) at ``yaw`` rad CCW from world x."""
    return np.array([0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)])


class PointerScript(Protocol):
    """A pose for every time."""

    def pose_at(self, t: float) -> Pose:
        """World position (3,) m and quaternion (x, y, z, w) at ``t`` s."""
        ...

    @property
    def span_s(self) -> float:
        """Seconds after which the script holds still (``Still``, ``fig4``, ``fig5``, a
        file) or repeats itself (``line``, ``circle``): every pose it will take is
        taken in ``[0, span_s]``."""
        ...

    @property
    def repeats(self) -> bool:
        """Whether it goes on for ever (``line``, ``circle``) rather than end at ``span_s``."""
        ...


@dataclass(frozen=True)
class Still:
    """Stays put."""

    position: tuple[float, float, float]
    yaw: float = 0.0
    repeats: ClassVar[bool] = False

    def pose_at(self, t: float) -> Pose:
        return np.array(self.position, dtype=float), quaternion_from_yaw(self.yaw)

    @property
    def span_s(self) -> float:
        return 0.0


def _smoothstep(a: float) -> float:
    a = min(1.0, max(0.0, a))
    return 0.5 - 0.5 * math.cos(math.pi * a)


@dataclass(frozen=True)
class Move:
    """Holds, then moves by ``offset`` over ``move_s`` with a smooth (cosine) profile."""

    position: tuple[float, float, float]
    yaw: float
    offset: tuple[float, float, float]
    hold_s: float = 2.0
    move_s: float = 1.0
    repeats: ClassVar[bool] = False

    def pose_at(self, t: float) -> Pose:
        a = (
            _smoothstep((t - self.hold_s) / self.move_s)
            if self.move_s > 0
            else float(t >= self.hold_s)
        )
        p = np.array(self.position, dtype=float) + a * np.array(self.offset, dtype=float)
        return p, quaternion_from_yaw(self.yaw)

    @property
    def span_s(self) -> float:
        return self.hold_s + max(0.0, self.move_s)


@dataclass(frozen=True)
class Line:
    """Back and forth along ``direction`` (unit) over ``length`` m at ``speed`` m/s."""

    position: tuple[float, float, float]
    yaw: float
    direction: tuple[float, float, float]
    length: float = 1.0
    speed: float = 0.25
    repeats: ClassVar[bool] = True

    def pose_at(self, t: float) -> Pose:
        travelled = (self.speed * max(0.0, t)) % (2 * self.length)
        s = travelled if travelled <= self.length else 2 * self.length - travelled
        p = np.array(self.position, dtype=float) + s * np.array(self.direction, dtype=float)
        return p, quaternion_from_yaw(self.yaw)

    @property
    def span_s(self) -> float:
        return 2.0 * self.length / self.speed


@dataclass(frozen=True)
class Circle:
    """Counter-clockwise round a circle centred on ``center`` at ``speed`` m/s.

    It starts at angle 0 (``center + radius * x``).
    """

    center: tuple[float, float, float]
    yaw: float
    radius: float = 0.5
    speed: float = 0.25
    face_tangent: bool = False
    repeats: ClassVar[bool] = True

    def pose_at(self, t: float) -> Pose:
        angle = self.speed * max(0.0, t) / self.radius
        c = np.array(self.center, dtype=float)
        p = c + self.radius * np.array([math.cos(angle), math.sin(angle), 0.0])
        yaw = angle + math.pi / 2 if self.face_tangent else self.yaw
        return p, quaternion_from_yaw(yaw)

    @property
    def span_s(self) -> float:
        return 2.0 * math.pi * self.radius / self.speed


#: Brisk's sines per axis: (amplitude m or rad, period s, phase rad).
BRISK_SINES: dict[str, tuple[tuple[float, float, float], ...]] = {
    "x": ((1.3, 9.7, 0.0), (0.47, 4.3, 1.0)),
    "y": ((0.95, 11.3, 0.5), (0.42, 3.9, 2.0)),
    "z": ((0.45, 7.1, 0.3), (0.08, 2.9, 1.1)),
    "yaw": ((1.0, 6.3, 0.2), (0.16, 3.7, 0.7)),
}
#: s, Brisk's motion fades in over this long (it starts still).
BRISK_RAMP_S = 2.0


@dataclass(frozen=True)
class Brisk:
    """A pointer carried at a brisk walk, turned and lifted: a sum of sines from ``position``.

    Each of x, y, z and yaw is a sum of two sines (:data:`BRISK_SINES`, periods
    that do not repeat together within minutes) minus its value at t = 0, faded
    in over :data:`BRISK_RAMP_S` so that it starts at ``position`` and at rest.
    At ``speed = 1``: speeds to about 1.9 m/s (median about 0.9 m/s), yaw rates
    to about 1.25 rad/s, height over about 1.05 m at up to 0.57 m/s. ``speed``
    scales time: the same path, every rate times ``speed``.
    """

    position: tuple[float, float, float]
    yaw: float
    speed: float = 1.0
    repeats: ClassVar[bool] = True

    @property
    def span_s(self) -> float:
        """Two minutes: it never repeats exactly, but within two minutes its sines have
        been through every phase closely enough for a fence check (each axis stays
        within the sum of its amplitudes, twice over, of the start)."""
        return 120.0 / self.speed

    def offsets(self, t: float) -> tuple[float, float, float, float]:
        """(dx, dy, dz, dyaw) from the start pose at ``t`` s."""
        s = self.speed * max(0.0, t)
        fade = _smoothstep(s / BRISK_RAMP_S)
        out = []
        for axis in ("x", "y", "z", "yaw"):
            value = sum(
                a * (math.sin(2 * math.pi * s / period + phase) - math.sin(phase))
                for a, period, phase in BRISK_SINES[axis]
            )
            out.append(fade * value)
        return out[0], out[1], out[2], out[3]

    def pose_at(self, t: float) -> Pose:
        dx, dy, dz, dyaw = self.offsets(t)
        p = np.array(self.position, dtype=float) + np.array((dx, dy, dz))
        return p, quaternion_from_yaw(self.yaw + dyaw)


@dataclass(frozen=True)
class FromFile:
    """A recorded trajectory, its first sample at ``t = 0``."""

    track: Track
    repeats: ClassVar[bool] = False

    def pose_at(self, t: float) -> Pose:
        return self.track.pose_at(float(self.track.t[0]) + t)

    @property
    def span_s(self) -> float:
        return self.track.duration


def _kv(text: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        if "=" in part:
            key, value = part.split("=", 1)
            out[key.strip()] = value.strip()
        else:
            out[part] = "true"
    return out


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _axis(text: str) -> tuple[float, float, float]:
    sign = -1.0 if text.startswith("-") else 1.0
    base = _AXES.get(text.lstrip("+-"))
    if base is None:
        raise ValueError(f"'{text}' is not an axis (x, y, z, -x, ...)")
    return (sign * base[0], sign * base[1], sign * base[2])


def _number(kv: dict[str, str], key: str, default: float, minimum: float | None = None) -> float:
    """``kv[key]`` as a finite number, positive (or at least ``minimum``); else ValueError."""
    text = kv.get(key)
    try:
        value = default if text is None else float(text)
    except ValueError:
        raise ValueError(f"{key}={text} is not a number") from None
    ok = math.isfinite(value) and (value > 0 if minimum is None else value >= minimum)
    if not ok:
        need = "a positive number" if minimum is None else f"a number ≥ {minimum:g}"
        raise ValueError(f"{key}={text} must be {need}")
    return value


def pointer_body(fleet: Fleet) -> BodyConfig | None:
    """The fleet's pointer: the body with id 'pointer', else its first non-drone body."""
    bodies = list(fleet.bodies)
    for b in bodies:
        if b.id == "pointer":
            return b
    return bodies[0] if bodies else None


def parse_pointer_script(spec: str, fleet: Fleet) -> PointerScript:
    """The script ``spec`` names, starting from the fleet pointer's start pose."""
    body = pointer_body(fleet)
    start: Vec3 = body.start.position if body is not None else (0.0, 0.0, 1.0)
    yaw = math.radians(body.start.yaw_deg) if body is not None else 0.0
    kind, _, rest = spec.strip().partition(":")
    if kind in ("still", "zenoh"):
        return Still(start, yaw)
    if kind == "file":
        if not rest:
            raise ValueError("file: needs a path, e.g. file:runs/pointer.tum")
        name = body.id if body is not None else "pointer"
        samples = read_trajectory(Path(rest), name)
        mine = [s for s in samples if s.body in (name, Path(rest).stem)] or samples
        return FromFile(Track(mine))
    kv = _kv(rest)
    try:
        if kind in ("fig4", "fig5"):
            drones = list(fleet.drones)
            toward = kv.get("toward", drones[0].id if drones else None)
            if toward is None:
                raise ValueError("fig4/fig5 need a drone to move toward or away from")
            target = fleet.drone(toward).start.position
            d = np.array(target[:2], dtype=float) - np.array(start[:2], dtype=float)
            norm = float(np.linalg.norm(d))
            if norm < 1e-9:
                raise ValueError(f"the pointer starts on top of {toward}")
            distance = _number(kv, "distance", 1.0 if kind == "fig4" else 1.5, minimum=0.0)
            sign = 1.0 if kind == "fig4" else -1.0
            offset = sign * distance * d / norm
            return Move(
                start,
                yaw,
                (float(offset[0]), float(offset[1]), 0.0),
                hold_s=_number(kv, "hold", 2.0, minimum=0.0),
                move_s=_number(kv, "move", 1.0, minimum=0.0),
            )
        if kind == "line":
            return Line(
                start,
                yaw,
                _axis(kv.get("dir", "x")),
                length=_number(kv, "length", 1.0),
                speed=_number(kv, "speed", 0.25),
            )
        if kind == "brisk":
            speed = float(kv.get("speed", 1.0))
            if not (math.isfinite(speed) and speed > 0):
                raise ValueError(f"brisk: speed must be positive, got {speed}")
            return Brisk(start, yaw, speed=speed)
        if kind == "circle":
            return Circle(
                start,
                yaw,
                radius=_number(kv, "radius", 0.5),
                speed=_number(kv, "speed", 0.25),
                face_tangent=kv.get("face") == "tangent",
            )
    except KeyError as err:
        raise ValueError(f"pointer script '{spec}': {err.args[0]}") from None
    except ValueError as err:
        raise ValueError(f"pointer script '{spec}': {err}") from None
    raise ValueError(f"unknown pointer script '{spec}'; {POINTER_HELP}")


class ScriptedArena:
    """Every fleet body at its start pose, the pointer following a script, and live overrides.

    :meth:`poses` is a ``pose_source`` for :func:`services.sim.natnet.serve_arena`
    (keyed by body id). :meth:`set_live` (a ``PointerSet`` callback) puts any body
    at a pose, where it then stays.
    """

    def __init__(self, fleet: Fleet, script: PointerScript | None = None) -> None:
        members = list(fleet.drones) + list(fleet.bodies)
        self._base: dict[str, Pose] = {
            m.id: (
                np.array(m.start.position, dtype=float),
                quaternion_from_yaw(math.radians(m.start.yaw_deg)),
            )
            for m in members
        }
        pointer = pointer_body(fleet)
        self._pointer_id: str | None = pointer.id if pointer is not None else None
        self._script = script
        self._live: dict[str, Pose] = {}
        self._lock = threading.Lock()
        self._elapsed: Callable[[], float] = lambda: 0.0

    def start(self, elapsed: Callable[[], float]) -> None:
        """Take script time from ``elapsed()`` (seconds since the server started)."""
        self._elapsed = elapsed

    def set_live(self, message: PointerSet) -> None:
        """Put ``message.body`` at ``message``'s pose from now on."""
        if message.body not in self._base:
            return
        pose = (np.array(message.position, dtype=float), quaternion_from_yaw(message.yaw))
        with self._lock:
            self._live[message.body] = pose

    def poses(self) -> dict[str, Pose]:
        """Every body's world pose now, keyed by body id."""
        out = dict(self._base)
        if self._script is not None and self._pointer_id is not None:
            out[self._pointer_id] = self._script.pose_at(self._elapsed())
        with self._lock:
            out.update(self._live)
        return out
