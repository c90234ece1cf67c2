"""The simulated AR.Drone airframe: pure, stepped with an explicit ``dt``.

No clock and no I/O: :meth:`SimAirframe.step` advances the state by ``dt``
seconds under a :class:`Setpoint`, drawing noise from the numpy ``Generator``
it was given, so a seed and a sequence of steps make a run repeatable.

The model is the one tum_ardrone identified on real AR.Drones, as first-order
lags (``docs/protocol.md``, "Simulator"); the airframe numbers are the
drone's :class:`~shared.airframe.Airframe`, which its controller assumes too:

* the whole setpoint reaches the airframe ``dead_time_ms`` late;
* tilt reference = PCMD roll/pitch x ``euler_angle_max_rad``, reached with lag
  ``tilt_tau_s``;
* horizontal acceleration = g tan(tilt), rotated by yaw into the world, minus
  v / ``drag_tau_s``;
* climb-rate reference = gaz x ``vz_max_m_s``, lag ``vz_tau_s`` (the
  firmware's own take-off and landing climb, ``Setpoint.climb_m_s``, is tracked
  with the shorter lag ``climb_tau_s``);
* yaw-rate reference = PCMD yaw x ``yaw_rate_max_deg_s``, lag ``yaw_tau_s``;
* hover mode (PCMD flag 0) brakes the horizontal velocity to a drift bias
  (each axis uniform in +-``drift_bias_m_s``, redrawn every ``drift_period_s``)
  with time constant ``hover_brake_tau_s``; white velocity noise is added while
  airborne.

Signs. A :class:`Setpoint` carries the PCMD values in the AR.Drone's own
convention (roll > 0 banks right, pitch > 0 raises the nose, gaz > 0 climbs,
yaw > 0 turns clockwise). The state is kept in Wingman's frames: world z up,
body FLU, roll > 0 lifts the left side, pitch > 0 lowers the nose, yaw CCW.
Hence ``roll_flu_ref = +roll``, ``pitch_flu_ref = -pitch``, ``yaw_rate_ref =
-yaw``; a forward (FLU +x) acceleration is ``g tan(pitch_flu)`` and a leftward
(+y) one ``-g tan(roll_flu)``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from shared.fleet import SimDynamicsConfig

__all__ = ["HOVER", "OFF", "AirframeState", "Setpoint", "SimAirframe", "quaternion_from_euler"]

_EPS = 1e-9
#: Velocity-noise draws taken from the generator at a time.
NOISE_BLOCK = 256
#: Below this height above its floor, the airframe is on the ground, m.
GROUND_EPS_M = 1e-4


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What the firmware asks of the airframe.

    Args:
        motors: False = motors off (landed, or cut in an emergency: it falls).
        progressive: True flies ``roll, pitch, gaz, yaw``; False hovers (brakes).
        roll: PCMD roll in [-1, 1]; > 0 banks right (AR.Drone convention).
        pitch: PCMD pitch in [-1, 1]; > 0 raises the nose, flying backward.
        gaz: PCMD gaz in [-1, 1]; > 0 climbs.
        yaw: PCMD yaw in [-1, 1]; > 0 turns clockwise seen from above.
        climb_m_s: if set, the climb-rate reference in m/s (up), overriding
            gaz: the firmware's take-off and landing.
    """

    motors: bool = False
    progressive: bool = False
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0
    climb_m_s: float | None = None


OFF = Setpoint()
"""Motors off."""
HOVER = Setpoint(motors=True)
"""Motors on, hovering (PCMD flag 0)."""


@dataclass(slots=True)
class AirframeState:
    """The true state, in Wingman's frames.

    Attributes:
        position: (x, y, z), m, world frame, z up.
        velocity: (vx, vy, vz), m/s, world frame.
        roll: rad, FLU: > 0 lifts the left side (banks right).
        pitch: rad, FLU: > 0 lowers the nose.
        yaw: rad, CCW from world x, in [-pi, pi].
        yaw_rate: rad/s, CCW.
        t: seconds stepped so far.
    """

    position: tuple[float, float, float]
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    yaw_rate: float = 0.0
    t: float = 0.0


def quaternion_from_euler(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation yaw about z, then pitch about y, then roll about x.

    Angles in rad, FLU / world z up (so pitch > 0 lowers the nose).
    """
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


class _Step:
    """The per-step numbers of one parameter set and one ``dt``, worked out once."""

    __slots__ = (
        "brake",
        "climb_decay",
        "drag",
        "dt",
        "g",
        "inv_g",
        "noise",
        "params",
        "tilt_decay",
        "tilt_max",
        "vz_decay",
        "vz_max",
        "yaw_decay",
        "yaw_rate_max",
    )

    def __init__(self, params: SimDynamicsConfig, dt: float) -> None:
        self.params = params
        self.dt = dt
        self.tilt_decay = math.exp(-dt / params.tilt_tau_s)
        self.yaw_decay = math.exp(-dt / params.yaw_tau_s)
        self.vz_decay = math.exp(-dt / params.vz_tau_s)
        self.climb_decay = math.exp(-dt / params.climb_tau_s)
        self.drag = 1.0 / params.drag_tau_s
        self.brake = 1.0 / params.hover_brake_tau_s
        self.g = params.gravity_m_s2
        self.inv_g = 1.0 / params.gravity_m_s2
        self.tilt_max = params.euler_angle_max_rad
        self.yaw_rate_max = params.yaw_rate_max_rad_s
        self.vz_max = params.vz_max_m_s
        self.noise = params.velocity_noise_m_s * math.sqrt(dt)


def _wrap(angle: float) -> float:
    return math.remainder(angle, math.tau)


class SimAirframe:
    """One simulated AR.Drone body.

    Args:
        params: the model's parameters (``sim.drone.dynamics`` of the fleet file).
        rng: the random source of the drift bias and the velocity noise.
        position: start position, m, world; its z is the floor under the drone.
        yaw: start heading, rad, CCW.
    """

    def __init__(
        self,
        params: SimDynamicsConfig,
        rng: np.random.Generator,
        position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
    ) -> None:
        self.params = params
        self.rng = rng
        self.ground_z = float(position[2])
        x, y, z = position
        self.state = AirframeState(position=(float(x), float(y), float(z)), yaw=_wrap(yaw))
        self._queue: deque[tuple[float, Setpoint]] = deque()
        self._applied = OFF
        self._k: _Step | None = None
        self._noise_block: list[list[float]] = []
        self._noise_next = 0
        self.drift: tuple[float, float] = self._draw_drift()
        self._next_drift_t = params.drift_period_s

    # ------------------------------------------------------------------ queries

    @property
    def altitude(self) -> float:
        """Height above the floor, m."""
        return self.state.position[2] - self.ground_z

    @property
    def on_ground(self) -> bool:
        """Whether it stands on its floor."""
        return self.altitude <= GROUND_EPS_M

    @property
    def applied(self) -> Setpoint:
        """The setpoint acting now (the one commanded ``dead_time_ms`` ago)."""
        return self._applied

    def body_velocity(self) -> tuple[float, float, float]:
        """(forward, left, up), m/s: the world velocity in the yaw-only body frame."""
        vx, vy, vz = self.state.velocity
        c, s = math.cos(self.state.yaw), math.sin(self.state.yaw)
        return c * vx + s * vy, -s * vx + c * vy, vz

    def quaternion(self) -> tuple[float, float, float, float]:
        """Orientation (x, y, z, w), world frame."""
        return quaternion_from_euler(self.state.roll, self.state.pitch, self.state.yaw)

    # ------------------------------------------------------------------ stepping

    def _draw_drift(self) -> tuple[float, float]:
        bias = self.params.drift_bias_m_s
        dx, dy = self.rng.uniform(-bias, bias, size=2) if bias > 0 else (0.0, 0.0)
        return float(dx), float(dy)

    def _noise(self) -> tuple[float, float]:
        """Two standard normal draws, taken from a block drawn ahead (one numpy call per 256)."""
        if self._noise_next >= len(self._noise_block):
            self._noise_block = self.rng.standard_normal((NOISE_BLOCK, 2)).tolist()
            self._noise_next = 0
        nx, ny = self._noise_block[self._noise_next]
        self._noise_next += 1
        return nx, ny

    def _delayed(self, setpoint: Setpoint) -> Setpoint:
        """Note ``setpoint`` as commanded now; return the one commanded ``dead_time_s`` ago.

        Only changes are queued: a setpoint equal to the last one queued changes
        nothing that is due later.
        """
        now = self.state.t
        queue = self._queue
        if not queue or (setpoint is not queue[-1][1] and setpoint != queue[-1][1]):
            queue.append((now, setpoint))
        due = now - self.params.dead_time_s + _EPS
        while len(queue) >= 2 and queue[1][0] <= due:
            queue.popleft()
        if queue[0][0] <= due:
            self._applied = queue[0][1]
        return self._applied

    def _hover_tilt(self, k: _Step) -> tuple[float, float]:
        """(roll, pitch) FLU references that brake the velocity to the drift bias."""
        vx, vy, _ = self.state.velocity
        ax = (self.drift[0] - vx) * k.brake + vx * k.drag
        ay = (self.drift[1] - vy) * k.brake + vy * k.drag
        c, s = math.cos(self.state.yaw), math.sin(self.state.yaw)
        forward, left = c * ax + s * ay, -s * ax + c * ay
        limit = k.tilt_max
        pitch = max(-limit, min(limit, math.atan(forward * k.inv_g)))
        roll = max(-limit, min(limit, math.atan(-left * k.inv_g)))
        return roll, pitch

    def _constants(self, dt: float) -> _Step:
        k = self._k
        if k is None or k.params is not self.params or k.dt != dt:
            k = self._k = _Step(self.params, dt)
        return k

    def step(self, dt: float, setpoint: Setpoint) -> AirframeState:
        """Advance by ``dt`` seconds with ``setpoint`` commanded now; return the new state.

        Raises:
            ValueError: ``dt`` is not a positive finite number.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be positive and finite, got {dt!r}")
        k = self._constants(dt)
        sp = self._delayed(setpoint)
        st = self.state
        if st.t + _EPS >= self._next_drift_t:
            self.drift = self._draw_drift()
            self._next_drift_t += k.params.drift_period_s
        x, y, z = st.position
        vx, vy, vz = st.velocity
        g = k.g
        on_ground = z - self.ground_z <= GROUND_EPS_M

        if not sp.motors:
            st.roll *= k.tilt_decay
            st.pitch *= k.tilt_decay
            st.yaw_rate *= k.yaw_decay
            if on_ground and vz <= 0.0:
                vx = vy = vz = 0.0
                st.roll = st.pitch = st.yaw_rate = 0.0
            else:
                vz -= g * dt
                vx -= vx * k.drag * dt
                vy -= vy * k.drag * dt
        else:
            if sp.progressive:
                roll_ref = sp.roll * k.tilt_max
                pitch_ref = -sp.pitch * k.tilt_max
                yaw_rate_ref = -sp.yaw * k.yaw_rate_max
                vz_ref = sp.gaz * k.vz_max
            else:
                roll_ref, pitch_ref = self._hover_tilt(k)
                yaw_rate_ref = 0.0
                vz_ref = 0.0
            vz_decay = k.vz_decay
            if sp.climb_m_s is not None:
                vz_ref, vz_decay = sp.climb_m_s, k.climb_decay
            if on_ground and vz_ref <= 0.0:
                # Motors idle on the floor: nothing moves.
                vx = vy = vz = 0.0
                st.roll = st.pitch = st.yaw_rate = 0.0
            else:
                # Exact first-order lags: reference + (value - reference) e^(-dt/tau).
                st.roll = roll_ref + (st.roll - roll_ref) * k.tilt_decay
                st.pitch = pitch_ref + (st.pitch - pitch_ref) * k.tilt_decay
                st.yaw_rate = yaw_rate_ref + (st.yaw_rate - yaw_rate_ref) * k.yaw_decay
                vz = vz_ref + (vz - vz_ref) * vz_decay
                forward = g * math.tan(st.pitch)
                left = -g * math.tan(st.roll)
                c, s = math.cos(st.yaw), math.sin(st.yaw)
                ax = c * forward - s * left
                ay = s * forward + c * left
                vx += (ax - vx * k.drag) * dt
                vy += (ay - vy * k.drag) * dt
                if k.noise > 0:
                    nx, ny = self._noise()
                    vx += k.noise * nx
                    vy += k.noise * ny
                st.yaw = _wrap(st.yaw + st.yaw_rate * dt)

        x += vx * dt
        y += vy * dt
        z += vz * dt
        if z < self.ground_z:
            z = self.ground_z
            vz = max(vz, 0.0)
            if not sp.motors:
                vx = vy = 0.0
        st.position = (x, y, z)
        st.velocity = (vx, vy, vz)
        st.t += dt
        return st
