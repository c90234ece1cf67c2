"""Guards on a command, pure: separation from other bodies and the geofence.

Both look at where the command would take the slave, not only where it is:

* **separation** - a tracked body nearer than ``min_separation_m`` is a
  conflict when the slave is moving toward it or the command would move it
  toward it; the command is then cut to hover (the drone's own brake), with a
  reason. Moving away is allowed, so a conflict always resolves.
* **geofence** - the point where the slave would stop if it hovered one
  control period from now (dead time plus the hover brake's stopping
  distance, with the command's acceleration over that period) must lie inside
  the box (less a small margin) on every axis on which it is heading outward; else the command is
  cut to hover, which stops it at the boundary. Heading back inward is allowed.

World frame ENU, m, m/s; body FLU; ``u`` normalised as the law emits it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from shared.airframe import Airframe
from shared.geometry import FloatArray


@dataclass(frozen=True)
class GuardModel:
    """What the guards assume about the drone's motion.

    Attributes:
        airframe: the drone's response to a command (tilt and climb per unit,
            dead time, g), the same the law assumes.
        control_period_s: s, the time between two commands.
        brake_mps2: m/s², the deceleration of the drone's hover brake.
        fence_margin_m: m, the fence is kept this far inside the box, for the
            hover's own drift and the model's error.
    """

    airframe: Airframe = field(default_factory=Airframe)
    control_period_s: float = 0.05
    brake_mps2: float = 1.5
    fence_margin_m: float = 0.05

    @property
    def reaction_s(self) -> float:
        """s, dead time plus one control period: how long the command acts before a
        hover could take over."""
        return self.airframe.dead_time_s + self.control_period_s


def command_world(u: npt.ArrayLike, yaw: float, model: GuardModel) -> tuple[FloatArray, float]:
    """The command's horizontal acceleration (m/s², world) and climb rate (m/s)."""
    ux, uy, uz, _ = (float(x) for x in np.asarray(u, dtype=np.float64))
    air = model.airframe
    abx = air.gravity_m_s2 * math.tan(ux * air.euler_angle_max_rad)
    aby = air.gravity_m_s2 * math.tan(uy * air.euler_angle_max_rad)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * abx - s * aby, s * abx + c * aby]), uz * air.vz_max_m_s


def separation_conflict(
    position: Iterable[float],
    velocity: Iterable[float],
    u: npt.ArrayLike,
    yaw: float,
    others: Iterable[tuple[str, Iterable[float]]],
    min_separation_m: float,
    model: GuardModel | None = None,
) -> str:
    """Why the command must be cut to hover for separation, or ``""``.

    Args:
        position: the slave, m, world.
        velocity: the slave's velocity, m/s, world.
        u: the command, body FLU.
        yaw: the slave's yaw, rad.
        others: (name, position m world) of every other tracked body.
        min_separation_m: m.
        model: the motion model.
    """
    # Every frame runs this and almost never finds a body near: look for one
    # first, on plain floats, and work out the command's motion only then.
    px, py, pz = (float(c) for c in position)
    near: list[tuple[str, float, float, float, float]] = []
    for name, other in others:
        ox, oy, oz = (float(c) for c in other)
        rx, ry, rz = ox - px, oy - py, oz - pz
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        if dist < min_separation_m:
            near.append((name, rx, ry, rz, dist))
    if not near:
        return ""
    model = model or GuardModel()
    vx, vy, vz = (float(c) for c in velocity)
    a_xy, climb = command_world(u, yaw, model)
    # Where the command is taking the slave over the next reaction time.
    t = model.reaction_s
    sx = vx * t + 0.5 * float(a_xy[0]) * t * t
    sy = vy * t + 0.5 * float(a_xy[1]) * t * t
    sz = climb * t
    for name, rx, ry, rz, dist in near:
        toward_step = sx * rx + sy * ry + sz * rz > 0.0
        toward_now = vx * rx + vy * ry + vz * rz > 0.0
        if dist < 1e-9 or toward_step or toward_now:
            return f"separation: {name} at {dist:.2f} m (< {min_separation_m:.2f} m)"
    return ""


def geofence_breach(
    position: npt.ArrayLike,
    velocity: npt.ArrayLike,
    u: npt.ArrayLike,
    yaw: float,
    box_min: npt.ArrayLike,
    box_max: npt.ArrayLike,
    model: GuardModel | None = None,
) -> str:
    """Why the command must be cut to hover for the geofence, or ``""``.

    Args:
        position: the slave, m, world.
        velocity: the slave's velocity, m/s, world.
        u: the command, body FLU.
        yaw: the slave's yaw, rad.
        box_min: the fence's lower corner, m, world.
        box_max: the fence's upper corner, m, world.
        model: the motion model.
    """
    model = model or GuardModel()
    p = np.asarray(position, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64).copy()
    a_xy, climb = command_world(u, yaw, model)
    t = model.reaction_s
    v_next = v.copy()
    v_next[:2] += a_xy * t
    v_next[2] = climb
    stop = p + v * t
    stop[:2] += 0.5 * a_xy * t**2
    stop[:2] += v_next[:2] * np.abs(v_next[:2]) / (2.0 * model.brake_mps2)
    stop[2] += v_next[2] * t
    lo = np.asarray(box_min, dtype=np.float64) + model.fence_margin_m
    hi = np.asarray(box_max, dtype=np.float64) - model.fence_margin_m
    for i, axis in enumerate("xyz"):
        heading = v_next[i] if abs(v_next[i]) > 1e-9 else v[i]
        if stop[i] > hi[i] and heading > 0.0:
            return f"geofence: would leave the box through +{axis} (stop {stop[i]:.2f} m)"
        if stop[i] < lo[i] and heading < 0.0:
            return f"geofence: would leave the box through -{axis} (stop {stop[i]:.2f} m)"
    return ""
