"""The paper's control law (Eq. 8): proportional, saturated, with a dead band.

``u = [vx, vy, vz, vyaw]`` is the normalised AR.Drone command in the slave's
body frame (FLU), each element in [-1, 1]:

* ``vx = kx · T_b,x``  - pitch command, a fraction of the maximum tilt; moves
  the slave forward (+x_b) when positive.
* ``vy = ky · T_b,y``  - roll command, a fraction of the maximum tilt; moves
  the slave left (+y_b) when positive.
* ``vz = kz · T_z``    - a fraction of the maximum climb rate; up when positive.
* ``vyaw = kyaw · θ``  - a fraction of the maximum yaw rate; CCW when positive.

Here T_b is the body-frame translation and θ the signed yaw error of a
:class:`~shared.geometry.FormationError`. When ``|T| ≤ Δ`` and ``|θ| ≤ δ``
(the paper's permissible errors) the slave is *converged* and the command is
all zeros, i.e. hover. Note that AR.Drone firmware conventions (its roll and
yaw signs) are the codec's business, not this module's: everything here is
FLU with CCW-positive yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

import numpy as np

from shared.errors import GeometryError
from shared.geometry import FloatArray, FormationError


def _non_negative(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise GeometryError(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out) or out < 0.0:
        raise GeometryError(f"{name} must be finite and not negative, got {out!r}")
    return out


@dataclass(frozen=True)
class PaperGains:
    """Proportional gains of Eq. 8 (the paper's κ), normalised command per unit error.

    The defaults suit an AR.Drone 2.0 with typical indoor limits (the default
    :class:`~shared.airframe.Airframe`'s maximum tilt, climb and yaw rate; they
    are the drone's ``control:euler_angle_max``, ``control_vz_max`` and
    ``control_yaw`` settings, so re-tune if those change), commanded every 1/6 s
    as in the paper:

    * ``kx = ky = 0.5`` per m: full tilt only from 2 m away (the paper's
      trials start 1-2 m off), half tilt at 1 m, and 0.05 at the 0.1 m band,
      which is still a command the drone acts on. Tilt acts through the
      airframe's drag rather than as a velocity, so the lateral gains are kept
      soft to avoid overshoot.
    * ``kz = 0.8`` per m: the climb channel is a well-damped velocity loop in
      the firmware, so it can be stiffer; 1 m of altitude error asks for 0.8
      of the maximum climb, a time constant of about 1.8 s.
    * ``kyaw = 1.0`` per rad: full yaw rate from 1 rad (57°) of error, so the
      yaw loop crosses over near 1.75 rad/s; with 1/6 s updates and Wi-Fi
      latency that leaves a comfortable phase margin. The paper reports its
      yaw loop as the unstable one, so this is deliberately not higher.

    Attributes:
        kx: per m, forward command per metre of body-x error.
        ky: per m, left command per metre of body-y error.
        kz: per m, climb command per metre of z error.
        kyaw: per rad, CCW yaw-rate command per radian of θ.

    Raises:
        GeometryError: a gain is negative or not finite.
    """

    kx: float = 0.5
    ky: float = 0.5
    kz: float = 0.8
    kyaw: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kx", "ky", "kz", "kyaw"):
            object.__setattr__(self, name, _non_negative(getattr(self, name), name))


@dataclass(frozen=True)
class Tolerance:
    """The paper's permissible errors Δ and δ (its trials used 0.1 m and 3°).

    Attributes:
        position_m: Δ, m: the largest |T| counted as converged.
        yaw_rad: δ, rad: the largest |θ| counted as converged.

    Raises:
        GeometryError: a tolerance is negative or not finite.
    """

    position_m: float = 0.1
    yaw_rad: float = math.radians(3.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _non_negative(self.position_m, "position_m"))
        object.__setattr__(self, "yaw_rad", _non_negative(self.yaw_rad, "yaw_rad"))


@dataclass(frozen=True, eq=False)
class PaperCommand:
    """The normalised flight command of Eq. 7-8.

    Attributes:
        u: ``[vx, vy, vz, vyaw]``, shape (4,), read-only, each in [-1, 1]:
            body FLU velocity commands (forward, left, up) and the yaw-rate
            command (CCW positive), as fractions of the drone's limits.
        converged: True when ``|T| ≤ Δ`` and ``|θ| ≤ δ``; then ``u`` is zero.
    """

    u: FloatArray
    converged: bool


def _saturate(value: float) -> float:
    return min(1.0, max(-1.0, value))


def paper_command(
    error: FormationError,
    gains: PaperGains | None = None,
    tolerance: Tolerance | None = None,
) -> PaperCommand:
    """Eq. 8 with the paper's dead band: the command that moves the slave to its goal.

    Args:
        error: the slave's formation error (body translation m FLU, θ rad CCW).
        gains: proportional gains; :class:`PaperGains` defaults when omitted.
        tolerance: permissible errors; :class:`Tolerance` defaults when omitted.

    Returns:
        The saturated command; all zeros (hover) when converged.

    Raises:
        GeometryError: the error holds non-finite values.
    """
    gains = gains if gains is not None else PaperGains()
    tolerance = tolerance if tolerance is not None else Tolerance()

    t_body = np.asarray(error.translation_body, dtype=np.float64)
    values = [error.distance_m, error.theta]
    if t_body.shape != (3,) or not np.all(np.isfinite(t_body)):
        raise GeometryError(f"body translation must be 3 finite numbers, got {t_body.tolist()}")
    if not all(math.isfinite(float(v)) for v in values):
        raise GeometryError(f"distance and θ must be finite, got {values}")

    converged = (
        abs(float(error.distance_m)) <= tolerance.position_m
        and abs(float(error.theta)) <= tolerance.yaw_rad
    )
    if converged:
        u = np.zeros(4)
    else:
        tx, ty, tz = (float(v) for v in t_body)
        u = np.array(
            [
                _saturate(gains.kx * tx),
                _saturate(gains.ky * ty),
                _saturate(gains.kz * tz),
                _saturate(gains.kyaw * float(error.theta)),
            ]
        )
    u.setflags(write=False)
    return PaperCommand(u=u, converged=converged)
