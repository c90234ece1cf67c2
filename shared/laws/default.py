r"""The ``default`` law: a model-based tracker for the AR.Drone under mocap.

The paper's Eq. 8 is a proportional law. On an AR.Drone it is slow (the
paper's trials took 4-6 s) and cannot follow a moving master without a
standing error, because three things in the plant (the drone's
:class:`~shared.airframe.Airframe`) defeat it:

1. **dead time** - a command takes effect ``dead_time_ms`` after it is sent;
2. **tilt, not velocity** - ``u_x``, ``u_y`` ask for a tilt
   (``euler_angle_max_rad`` per unit, reached with a ``tilt_tau_s`` lag); the
   tilt accelerates the drone, and air drag (``v / drag_tau_s``) is the only
   thing that slows it;
3. **drift on small commands** - near the goal the commands are small and
   the drone's own biases dominate.

This law answers each in turn. Every step it

* **predicts** (a Smith-style predictor) where the slave will be when this
  step's command takes effect: it replays the commands already in flight
  through the airframe model (tilt lag, drag, vertical and yaw lags) from the
  measured state, the measured velocity corrected by the estimator's lag;
* runs a **cascade** on that predicted state, in the world frame:
  position error -> desired velocity (proportional near the goal, a
  square-root brake curve farther out so that it arrives at the goal with zero
  speed at a constant deceleration, capped at ``v_max``), plus the
  **feed-forward** of the goal's velocity (estimated from the master's poses),
  plus a small **integral** term (only near the goal, clamped: anti-windup)
  against small-command drift; desired velocity -> desired acceleration
  (proportional, plus the drag it must overcome, capped at the drone's
  maximum tilt);
* turns the acceleration into a tilt (``atan(a/g)``), rotates it into the body
  frame at the **predicted** yaw, and leads the tilt lag with a state feedback
  on the modelled tilt;
* steers yaw proportionally on the predicted θ, **rate-limited**, plus the
  master's turn rate as feed-forward; and the altitude through the vertical
  speed lag, inverted with the measured vertical speed.

The goal's own motion is fed forward: its velocity ``v + ω × r`` in full and
half its acceleration ``a + α × r - ω² r`` (the tracker fits a parabola to the
master's recent poses, so neither lags nor differentiates the mocap noise
twice), both predicted over the dead time. The full acceleration halves the
first slave's error behind a swinging master but a chain of five then
amplifies it (last/first 7.6 against 1.7 at one half, bench.convergence's
chain), since each drone master's acceleration carries its own corrections.
The tilt limit is a box in the body
frame (each of pitch and roll up to ``euler_angle_max_rad``): the desired
acceleration is scaled into it keeping its direction, and the integral holds
while the tilt or the climb is at its limit (no wind-up).

The law never hovers: inside the band it keeps controlling, since the
drone's own hover drifts (up to ``drift_bias_m_s`` on the simulator) and
would walk it back out of the band. It hovers only when the controller's
failsafes say so: the master or the own pose lost, or the master holding
(``services/controller/safety.py``).

Conventions: world ENU, m, s, rad; body FLU; yaw CCW; ``u`` in [-1, 1]. Pure:
numpy in, numbers out; the caller passes ``dt``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from shared.airframe import Airframe
from shared.errors import GeometryError
from shared.geometry import FloatArray, FormationError
from shared.laws.paper import Tolerance

_MODEL_STEP_S = 0.04
"""s, the step of the model's replay (its lags are discretised exactly)."""


def check_gains(params: object) -> None:
    """Every field of a law's parameter dataclass but the models is a finite number >= 0.

    Raises:
        GeometryError: naming the first field that is not.
    """
    for f in fields(params):  # type: ignore[arg-type]  # a dataclass instance
        value = getattr(params, f.name)
        if isinstance(value, Airframe | Tolerance):
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise GeometryError(f"{f.name} must be a number, got {value!r}")
        if not math.isfinite(value) or value < 0:
            raise GeometryError(f"{f.name} must be finite and not negative, got {value!r}")


@dataclass(frozen=True)
class DefaultParams:
    """Gains and limits of :class:`DefaultLaw` (tuned on the simulator's model).

    Attributes:
        airframe: the plant the predictor replays (the drone's, from the fleet file).
        tolerance: Δ and δ, the permissible errors.
        velocity_lag_s: s, lag of the slave's velocity estimate (half its window).
        kp: 1/s, desired speed per m of position error near the goal.
        brake_mps2: m/s², deceleration the square-root approach curve plans for.
        v_max_mps: m/s, cap on the desired speed relative to the goal.
        kv: 1/s, desired acceleration per m/s of velocity error.
        accel_ff: share of the profile's own deceleration fed forward (0 to 1).
        goal_accel_ff: share of the goal's acceleration fed forward (0 to 1).
        tilt_lead: how much harder than the tilt error the tilt reference is
            pushed (1 = no lead), to hide the tilt lag.
        ki: 1/s, integral gain (desired speed per m·s of error).
        integral_zone_m: m, the integral only runs closer than this.
        integral_limit_mps: m/s, cap on the integral's contribution.
        kz: 1/s, desired climb per m of height error.
        kvz: 1/s, bandwidth of the vertical speed loop.
        vz_max_mps: m/s, cap on the desired climb rate relative to the goal.
        k_yaw: 1/s, desired yaw rate per rad of θ.
        yaw_rate_max_rps: rad/s, cap on the commanded yaw rate.
    """

    airframe: Airframe = field(default_factory=Airframe)
    tolerance: Tolerance = field(default_factory=Tolerance)
    velocity_lag_s: float = 0.05
    kp: float = 2.2
    brake_mps2: float = 1.9
    v_max_mps: float = 1.5
    kv: float = 4.4
    accel_ff: float = 0.5
    goal_accel_ff: float = 0.5
    tilt_lead: float = 1.5
    ki: float = 0.6
    integral_zone_m: float = 0.3
    integral_limit_mps: float = 0.1
    kz: float = 1.7
    kvz: float = 3.7
    vz_max_mps: float = 0.6
    k_yaw: float = 2.0
    yaw_rate_max_rps: float = math.radians(90.0)

    def __post_init__(self) -> None:
        check_gains(self)


@dataclass
class _Flight:
    """A command on its way to the drone: when it takes effect, and what it asks."""

    apply_at_s: float
    hover: bool
    u: tuple[float, float, float, float]


@dataclass
class _Sim:
    """The model's state during a replay (world ENU, tilt in body FLU)."""

    vx: float
    vy: float
    vz: float
    pitch: float
    roll: float
    yaw: float
    rate: float
    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0


@dataclass(frozen=True)
class Ahead:
    """The prediction at the moment this step's command takes effect (after the dead time).

    Attributes:
        slave: the slave's modelled state then; ``dx, dy, dz`` its displacement from now.
        error: m, world, the goal's position minus the slave's, then.
        goal_velocity: m/s, world, the goal's velocity then.
        goal_acceleration: m/s², world, the share of the goal's acceleration fed forward.
        theta: rad, θ then.
        dt: s, this step's (clamped) time since the previous.
        goal_yaw_rate: rad/s, the master's turn rate.
    """

    slave: _Sim
    error: tuple[float, float, float]
    goal_velocity: tuple[float, float, float]
    goal_acceleration: tuple[float, float, float]
    theta: float
    dt: float
    goal_yaw_rate: float


@lru_cache(maxsize=256)
def _decay(h: float, tau: float) -> float:
    """1 - exp(-h/τ): how far a first-order lag moves toward its reference in h s."""
    return 1.0 - math.exp(-h / tau)


def _clip(x: float, lim: float = 1.0) -> float:
    return min(lim, max(-lim, x))


def _finite3(v: npt.ArrayLike, name: str) -> tuple[float, float, float]:
    try:
        values: Sequence[float] = v.tolist() if isinstance(v, np.ndarray) else v  # type: ignore[assignment]  # not 3 numbers: raises below
        x, y, z = values
        x, y, z = float(x), float(y), float(z)
    except (TypeError, ValueError):
        raise GeometryError(f"{name} must be 3 numbers, got {v!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise GeometryError(f"{name} must be finite, got {(x, y, z)}")
    return x, y, z


def _frozen_u(*u: float) -> FloatArray:
    arr = np.array(u)
    arr.setflags(write=False)
    return arr


class DefaultLaw:
    """The ``default`` law, with its state (commands in flight, tilt, integral).

    One instance per slave and assignment; :meth:`reset` forgets everything.
    """

    def __init__(self, params: DefaultParams | None = None) -> None:
        self.params = params or DefaultParams()
        self.reset()

    def reset(self) -> None:
        """Forget the commands in flight, the modelled tilt and the integral."""
        self._t = 0.0
        self._flights: deque[_Flight] = deque()
        self._in_force = _Flight(0.0, True, (0.0, 0.0, 0.0, 0.0))
        self._pitch = 0.0
        self._roll = 0.0
        self._rate = 0.0
        self._integral = (0.0, 0.0, 0.0)
        self.converged = False
        """Always False: the law never asks to hover (see the module's docstring)."""

    # ------------------------------------------------------------------ model

    def _replay(self, s: _Sim, t0: float, t1: float, move: bool, consume: bool) -> _Flight:
        """Run the model from ``t0`` to ``t1`` through the commands in flight.

        Integrates in steps of at most ``_MODEL_STEP_S``, split where a command
        takes effect. ``move`` also integrates the motion (velocity, position,
        yaw); without it only the tilt and the yaw rate follow their references.
        ``consume`` drops the commands that took effect and keeps the last of
        them in force. Each lag is discretised exactly (``1 - exp(-h/τ)``).

        This runs several times per control step, so it works on local floats.
        """
        m = self.params.airframe
        tilt_unit, vz_unit, g = m.euler_angle_max_rad, m.vz_max_m_s, m.gravity_m_s2
        rate_unit = m.yaw_rate_max_rad_s
        drag, tilt_tau, yaw_tau, vz_tau = m.drag_tau_s, m.tilt_tau_s, m.yaw_tau_s, m.vz_tau_s
        # The hover's references: the drone's own brake decays the velocity with
        # hover_brake_tau_s; the tilt that does it is a = k·v, in the body frame.
        brake_k = 1.0 / m.drag_tau_s - 1.0 / m.hover_brake_tau_s
        pitch, roll, rate, yaw = s.pitch, s.roll, s.rate, s.yaw
        vx, vy, vz, dx, dy, dz = s.vx, s.vy, s.vz, s.dx, s.dy, s.dz
        cos, sin, tan, atan = math.cos, math.sin, math.tan, math.atan
        cmd = self._in_force
        flights = self._flights
        n = len(flights)
        i = 0
        t = t0
        while t < t1 - 1e-12:
            while i < n and flights[i].apply_at_s <= t + 1e-12:
                cmd = flights[i]
                i += 1
            nxt = flights[i].apply_at_s if i < n else math.inf
            step = min(_MODEL_STEP_S, t1 - t, max(nxt - t, 1e-6))
            h = round(step, 6)  # the lags' decay is cached by h
            if cmd.hover:
                ax, ay = brake_k * vx, brake_k * vy
                c, sn = cos(yaw), sin(yaw)
                pitch_ref = min(tilt_unit, max(-tilt_unit, atan((c * ax + sn * ay) / g)))
                roll_ref = min(tilt_unit, max(-tilt_unit, atan((-sn * ax + c * ay) / g)))
                vz_ref = rate_ref = 0.0
            else:
                u = cmd.u
                pitch_ref, roll_ref = u[0] * tilt_unit, u[1] * tilt_unit
                vz_ref, rate_ref = u[2] * vz_unit, u[3] * rate_unit
            k_tilt = _decay(h, tilt_tau)
            pitch += (pitch_ref - pitch) * k_tilt
            roll += (roll_ref - roll) * k_tilt
            rate += (rate_ref - rate) * _decay(h, yaw_tau)
            if move:
                vz += (vz_ref - vz) * _decay(h, vz_tau)
                c, sn = cos(yaw), sin(yaw)
                abx, aby = g * tan(pitch), g * tan(roll)
                vx += (c * abx - sn * aby - vx / drag) * h
                vy += (sn * abx + c * aby - vy / drag) * h
                dx += vx * h
                dy += vy * h
                dz += vz * h
                yaw += rate * h
            t += step
        while i < n and flights[i].apply_at_s <= t1 + 1e-12:
            cmd = flights[i]
            i += 1
        s.pitch, s.roll, s.rate, s.yaw = pitch, roll, rate, yaw
        s.vx, s.vy, s.vz, s.dx, s.dy, s.dz = vx, vy, vz, dx, dy, dz
        if consume:
            for _ in range(i):
                flights.popleft()
            self._in_force = cmd
        return cmd

    def _predict(
        self,
        error: FormationError,
        slave_velocity_world: npt.ArrayLike,
        goal_velocity_world: npt.ArrayLike,
        dt: float,
        goal_yaw_rate: float,
        goal_acceleration_world: npt.ArrayLike,
    ) -> Ahead:
        """Steps 1-3 of every step: the state when this step's command takes effect.

        Brings the modelled tilt and yaw rate up to now (dropping the commands that
        took effect), corrects the slave's velocity estimate for its lag, replays the
        commands in flight over the dead time, and moves the goal along with its
        velocity and ``goal_accel_ff`` of its acceleration.

        Raises:
            GeometryError: non-finite input.
        """
        p = self.params
        m = p.airframe
        g = m.gravity_m_s2
        tx, ty, tz = _finite3(error.translation, "translation T")
        vmx, vmy, vmz = _finite3(slave_velocity_world, "slave velocity")
        gx, gy, gz = _finite3(goal_velocity_world, "goal velocity")
        theta = float(error.theta)
        psi = float(error.slave_yaw)
        dist = float(error.distance_m)
        dt = float(dt)
        w_goal = float(goal_yaw_rate)
        if not all(math.isfinite(x) for x in (theta, psi, dist, dt, w_goal)):
            raise GeometryError(
                f"θ, ψ, |T|, dt and goal yaw rate must be finite: {theta, psi, dist, dt, w_goal}"
            )
        dt = min(max(dt, 0.0), 0.5)

        agx, agy, agz = _finite3(goal_acceleration_world, "goal acceleration")
        k_ff = p.goal_accel_ff
        agx, agy, agz = k_ff * agx, k_ff * agy, k_ff * agz

        # 1. Bring the modelled tilt and yaw rate up to now.
        state = _Sim(vmx, vmy, 0.0, self._pitch, self._roll, psi, self._rate)
        self._replay(state, self._t, self._t + dt, move=False, consume=True)
        self._t += dt
        self._pitch, self._roll, self._rate = state.pitch, state.roll, state.rate

        # 2. Correct the velocity estimate for its lag with the modelled acceleration.
        c, sn = math.cos(psi), math.sin(psi)
        abx, aby = g * math.tan(self._pitch), g * math.tan(self._roll)
        ax = c * abx - sn * aby - vmx / m.drag_tau_s
        ay = sn * abx + c * aby - vmy / m.drag_tau_s
        lag = p.velocity_lag_s
        pred = _Sim(vmx + ax * lag, vmy + ay * lag, vmz, self._pitch, self._roll, psi, self._rate)

        # 3. Predict to the moment this step's command takes effect.
        h = m.dead_time_s
        self._replay(pred, self._t, self._t + h, move=True, consume=False)
        ex = tx + gx * h + 0.5 * agx * h * h - pred.dx
        ey = ty + gy * h + 0.5 * agy * h * h - pred.dy
        ez = tz + gz * h + 0.5 * agz * h * h - pred.dz
        theta_p = math.remainder(theta - (pred.yaw - psi) + w_goal * h, 2.0 * math.pi)
        return Ahead(
            slave=pred,
            error=(ex, ey, ez),
            goal_velocity=(gx + agx * h, gy + agy * h, gz + agz * h),
            goal_acceleration=(agx, agy, agz),
            theta=theta_p,
            dt=dt,
            goal_yaw_rate=w_goal,
        )

    # ------------------------------------------------------------------ step

    def step(
        self,
        error: FormationError,
        slave_velocity_world: npt.ArrayLike,
        goal_velocity_world: npt.ArrayLike,
        dt: float,
        goal_yaw_rate: float = 0.0,
        goal_acceleration_world: npt.ArrayLike = (0.0, 0.0, 0.0),
        goal_offset_world: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> tuple[FloatArray, bool]:
        """One control step.

        Args:
            error: the slave's formation error now (T world m, θ rad, ψ rad).
            slave_velocity_world: the slave's velocity, m/s, world, from its poses.
            goal_velocity_world: the velocity of the slave's goal midpoint, m/s,
                world, from the master's poses (the master's velocity when it
                translates without turning).
            dt: s since the previous step (0 on the first).
            goal_yaw_rate: rad/s, CCW, the master's turn rate, from its poses.
            goal_acceleration_world: m/s², world, the goal midpoint's acceleration
                (with the turn's ``α × r - ω² r``), from the master's poses.

        Returns:
            ``(u, False)``: the command ``[vx, vy, vz, vyaw]`` (body FLU, each in
            [-1, 1], read-only). The law never asks to hover: it keeps
            controlling inside the band, where the drone's own hover would drift.

        Raises:
            GeometryError: non-finite input.
        """
        p = self.params
        m = p.airframe
        g = m.gravity_m_s2
        ahead = self._predict(
            error,
            slave_velocity_world,
            goal_velocity_world,
            dt,
            goal_yaw_rate,
            goal_acceleration_world,
        )
        pred, dt, w_goal = ahead.slave, ahead.dt, ahead.goal_yaw_rate
        ex, ey, ez = ahead.error
        gx, gy, gz = ahead.goal_velocity
        agx, agy, agz = ahead.goal_acceleration
        theta_p = ahead.theta

        # 4. Horizontal cascade on the predicted state.
        d = math.hypot(ex, ey)
        held = self._integral
        ix, iy, iz = held
        if d < p.integral_zone_m:
            ix, iy, iz = ix + ex * dt, iy + ey * dt, iz + ez * dt
            cap = p.integral_limit_mps / p.ki if p.ki > 0 else 0.0
            norm = math.sqrt(ix * ix + iy * iy + iz * iz)
            if norm > cap > 0:
                ix, iy, iz = ix * cap / norm, iy * cap / norm, iz * cap / norm
        else:
            ix = iy = iz = 0.0
        linear, curve = p.kp * d, math.sqrt(2.0 * p.brake_mps2 * d)
        speed = min(linear, curve, p.v_max_mps)
        # d(speed)/d(distance) along the profile, for the acceleration feed-forward.
        if speed >= p.v_max_mps:
            slope = 0.0
        elif linear <= curve:
            slope = p.kp
        else:
            slope = p.brake_mps2 / curve
        dx, dy = (ex / d, ey / d) if d > 1e-9 else (0.0, 0.0)
        vdx = gx + dx * speed + p.ki * ix
        vdy = gy + dy * speed + p.ki * iy
        closing = (pred.vx - gx) * dx + (pred.vy - gy) * dy
        ff = p.accel_ff * slope * closing
        adx = agx + p.kv * (vdx - pred.vx) - ff * dx + pred.vx / m.drag_tau_s
        ady = agy + p.kv * (vdy - pred.vy) - ff * dy + pred.vy / m.drag_tau_s
        # The tilt limit is per body axis (a box turning with the drone): scale the
        # acceleration into it, keeping its direction.
        cy, sy = math.cos(pred.yaw), math.sin(pred.yaw)
        a_fwd, a_left = cy * adx + sy * ady, -sy * adx + cy * ady
        a_max = g * math.tan(m.euler_angle_max_rad)
        over = max(abs(a_fwd), abs(a_left)) / a_max
        if over > 1.0:
            a_fwd, a_left = a_fwd / over, a_left / over
        pitch_des = math.atan(a_fwd / g)
        roll_des = math.atan(a_left / g)
        pitch_ref = pred.pitch + p.tilt_lead * (pitch_des - pred.pitch)
        roll_ref = pred.roll + p.tilt_lead * (roll_des - pred.roll)
        ux = _clip(pitch_ref / m.euler_angle_max_rad)
        uy = _clip(roll_ref / m.euler_angle_max_rad)

        # 5. Vertical: invert the climb-rate lag with the predicted vertical speed.
        vz_des = gz + _clip(p.kz * ez, p.vz_max_mps) + p.ki * iz
        vz_ref = pred.vz + m.vz_tau_s * (p.kvz * (vz_des - pred.vz) + agz)
        uz = _clip(vz_ref / m.vz_max_m_s)

        # No wind-up: the integral holds while a channel is at its limit.
        saturated = over > 1.0 or abs(vz_ref) > m.vz_max_m_s
        self._integral = held if saturated and d < p.integral_zone_m else (ix, iy, iz)

        # 6. Yaw: proportional on the predicted θ, rate-limited, with the turn feed-forward.
        rate_des = _clip(p.k_yaw * theta_p, p.yaw_rate_max_rps) + w_goal
        uyaw = _clip(rate_des / m.yaw_rate_max_rad_s)

        self._send(False, (ux, uy, uz, uyaw), m.dead_time_s)
        return _frozen_u(ux, uy, uz, uyaw), False

    def _send(self, hover: bool, u: tuple[float, float, float, float], horizon: float) -> None:
        self._flights.append(_Flight(self._t + horizon, hover, u))
