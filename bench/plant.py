"""An offline AR.Drone plant for tuning control laws without any process.

This is the simulator's model (after the tum_ardrone identification), stepped
by hand and seeded, so that a closed-loop run takes milliseconds and is exactly
repeatable:

* every command (mode and ``u``) takes effect ``dead_time_s`` (100 ms) after it
  is sent;
* pitch and roll follow the reference ``u_x·0.21 rad`` and ``u_y·0.21 rad``
  with a first-order lag of 0.14 s;
* horizontal acceleration is ``g·tan(tilt)`` in the body frame, rotated by the
  yaw into the world, minus ``v / 1.72 s`` (drag);
* vertical speed follows ``0.7 m/s · u_z`` with a lag of 0.7 s;
* yaw rate follows ``100 °/s · u_yaw`` with a lag of 0.05 s;
* in hover the drone's own loop brakes the horizontal velocity onto a small
  drift bias with a time constant of 0.5 s (each axis uniform in ±0.03 m/s,
  redrawn every 5 s from the seeded generator), holds its altitude and stops
  turning;
* white noise of 0.01 m/s per √s is added to the horizontal velocity.

Body frame FLU: a positive ``u_x`` tilts the nose down and accelerates forward,
a positive ``u_y`` accelerates to the left, a positive ``u_yaw`` turns CCW.
Pure Python floats inside, for speed; no clock, no I/O.

This module duplicates the simulator's dynamics until ``services/sim`` is on
main; then the bench switches to it and this file goes.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field

G = 9.81


@dataclass(frozen=True)
class PlantParams:
    """The identified AR.Drone model (SI units, rad)."""

    dead_time_s: float = 0.100
    tilt_per_unit_rad: float = 0.21
    tilt_tau_s: float = 0.14
    drag_tau_s: float = 1.72
    vz_per_unit_mps: float = 0.7
    vz_tau_s: float = 0.7
    yaw_rate_per_unit_rps: float = math.radians(100.0)
    yaw_tau_s: float = 0.05
    hover_drift_mps: float = 0.03
    """Each horizontal axis of the hover drift is uniform in ± this, m/s."""
    drift_period_s: float = 5.0
    hover_brake_tau_s: float = 0.5
    velocity_noise_mps: float = 0.01
    """White noise on the horizontal velocity, m/s per √s."""
    gravity_mps2: float = G
    move_bias_mps2: tuple[float, float] = (0.0, 0.0)
    """Not in the identified model (zero by default): a constant world-frame
    acceleration in move mode, to test a law against small-command drift."""
    substep_s: float = 0.002


@dataclass
class PlantState:
    """Where the drone is: m, m/s, rad, rad/s; world ENU, tilt in body FLU."""

    position: list[float]
    velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw: float = 0.0
    yaw_rate: float = 0.0
    pitch_tilt: float = 0.0
    """Forward tilt, rad: positive accelerates along +x_b."""
    roll_tilt: float = 0.0
    """Leftward tilt, rad: positive accelerates along +y_b."""


class Plant:
    """One simulated AR.Drone, airborne from the start.

    Args:
        position: start position, m, world.
        yaw: start yaw, rad, CCW from world +x.
        params: the model.
        seed: seeds the hover drift.
    """

    def __init__(
        self,
        position: tuple[float, float, float],
        yaw: float = 0.0,
        params: PlantParams | None = None,
        seed: int = 0,
    ) -> None:
        self.params = params or PlantParams()
        self.state = PlantState(position=list(position), yaw=yaw)
        self.time_s = 0.0
        self._rng = random.Random(seed)
        self._pending: deque[tuple[float, str, tuple[float, float, float, float]]] = deque()
        self._mode = "hover"
        self._u = (0.0, 0.0, 0.0, 0.0)
        self._drift = self._draw_drift()
        self._next_drift_s = self.params.drift_period_s
        self.commands_applied = 0

    @property
    def mode(self) -> str:
        """The mode in force now (after the dead time): 'move' or 'hover'."""
        return self._mode

    def send(self, mode: str, u: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)) -> None:
        """Send a command now; it takes effect after the dead time."""
        if mode not in ("move", "hover"):
            raise ValueError(f"the plant flies 'move' or 'hover', not {mode!r}")
        clipped = tuple(min(1.0, max(-1.0, float(x))) for x in u)
        self._pending.append((self.time_s + self.params.dead_time_s, mode, clipped))  # type: ignore[arg-type]

    def step(self, dt: float) -> None:
        """Advance by ``dt`` s (in substeps of at most ``substep_s``)."""
        end = self.time_s + dt
        while self.time_s < end - 1e-12:
            h = min(self.params.substep_s, end - self.time_s)
            if self.time_s + 1e-12 >= self._next_drift_s:
                self._drift = self._draw_drift()
                self._next_drift_s += self.params.drift_period_s
            while self._pending and self._pending[0][0] <= self.time_s + 1e-12:
                _, mode, u = self._pending.popleft()
                self._mode, self._u = mode, u
                self.commands_applied += 1
            self._integrate(h)
            self.time_s += h

    def _draw_drift(self) -> tuple[float, float]:
        b = self.params.hover_drift_mps
        return (self._rng.uniform(-b, b), self._rng.uniform(-b, b))

    def _integrate(self, h: float) -> None:
        p, s = self.params, self.state
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        vx, vy, vz = s.velocity
        if self._mode == "move":
            pitch_ref = self._u[0] * p.tilt_per_unit_rad
            roll_ref = self._u[1] * p.tilt_per_unit_rad
            vz_ref = self._u[2] * p.vz_per_unit_mps
            rate_ref = self._u[3] * p.yaw_rate_per_unit_rps
        else:
            # The onboard hover loop: brake the velocity onto the drift bias.
            ax = (self._drift[0] - vx) / p.hover_brake_tau_s + vx / p.drag_tau_s
            ay = (self._drift[1] - vy) / p.hover_brake_tau_s + vy / p.drag_tau_s
            bx, by = c * ax + sn * ay, -sn * ax + c * ay
            lim = p.tilt_per_unit_rad
            pitch_ref = min(lim, max(-lim, math.atan(bx / p.gravity_mps2)))
            roll_ref = min(lim, max(-lim, math.atan(by / p.gravity_mps2)))
            vz_ref = 0.0
            rate_ref = 0.0
        # Exact discretisation of each first-order lag over the substep.
        k_tilt = 1.0 - math.exp(-h / p.tilt_tau_s)
        s.pitch_tilt += (pitch_ref - s.pitch_tilt) * k_tilt
        s.roll_tilt += (roll_ref - s.roll_tilt) * k_tilt
        vz += (vz_ref - vz) * (1.0 - math.exp(-h / p.vz_tau_s))
        s.yaw_rate += (rate_ref - s.yaw_rate) * (1.0 - math.exp(-h / p.yaw_tau_s))
        ab_x = p.gravity_mps2 * math.tan(s.pitch_tilt)
        ab_y = p.gravity_mps2 * math.tan(s.roll_tilt)
        ax = c * ab_x - sn * ab_y - vx / p.drag_tau_s
        ay = sn * ab_x + c * ab_y - vy / p.drag_tau_s
        if self._mode == "move":
            ax += p.move_bias_mps2[0]
            ay += p.move_bias_mps2[1]
        vx += ax * h
        vy += ay * h
        if p.velocity_noise_mps > 0:
            scale = p.velocity_noise_mps * math.sqrt(h)
            vx += scale * self._rng.gauss(0.0, 1.0)
            vy += scale * self._rng.gauss(0.0, 1.0)
        s.position[0] += vx * h
        s.position[1] += vy * h
        s.position[2] += vz * h
        s.velocity = [vx, vy, vz]
        s.yaw = math.remainder(s.yaw + s.yaw_rate * h, 2.0 * math.pi)
