r"""The ``predictive`` law: short-horizon model-predictive control over the airframe model.

The ``default`` law's cascade reacts to the error; when the master moves
faster than the tilt allows for a while it cannot plan ahead of the limit.
This law plans: every step it predicts the slave's state when this step's
command takes effect (the ``default`` law's Smith predictor: the commands in
flight replayed through the :class:`~shared.airframe.Airframe` over the dead
time), predicts the goal over a short horizon (the master at constant
velocity and turn rate: the goal, at ``r`` from the master's midpoint, moves at
``v`` and turns round it at ``ω``; on top, the goal's acceleration from the
master's poses, held), and solves, over that horizon, for the
references that keep the slave on its goal within the airframe's limits:

* **horizontal** (x and y together): the tilt's acceleration follows its
  reference through ``tilt_tau_s``, the velocity ``v' = a - v / drag_tau_s``;
  the reference is bounded per *body* axis (pitch and roll each up to
  ``euler_angle_max_rad``: a box turning with the slave, whose heading is
  predicted to turn with the master's);
* **vertical**: the climb rate follows its reference through ``vz_tau_s``,
  bounded by ``vz_max_m_s``.

Each is a linear model discretised exactly (zero-order hold) at ``step_s``,
condensed over ``horizon_steps``: the cost is the squared position error plus a
share of the squared velocity error to the goal at each step, plus a penalty
on the change of the reference between steps; a convex QP with a box. Its
Hessian does not depend on the state, so it is factored once per law instance;
each step solves the unconstrained optimum (one matrix product) and, only if
that leaves the box, runs a few ADMM iterations (warm-started from the last
step's plan) on the box. Only the plan's first reference is sent; the next step
plans again (receding horizon). The same ADMM as ``bench/floor.py``'s floor,
over a horizon of about a second instead of the whole trajectory, and with the
goal predicted instead of known.

Yaw is the ``default`` law's: proportional on the predicted θ, rate-limited,
plus the master's turn rate. A clamped integral of the predicted position error
near the goal shifts the horizontal and vertical targets (no wind-up: it holds
while a reference is at its limit), against drift the model does not have. Like
the ``default`` law it never asks to hover.

What limits it is the prediction, not the plan: offline on the brisk master
at full speed (bench.convergence's path), \|T\| p50 / p95 is 0.22 / 1.19 m;
the causal floor (``bench/floor.py``: the same kind of plan over 2 s with the
true model and state, no noise, the master's past only) is 0.20 / 1.08 m with
this prediction and 0.68 / 2.20 m at constant velocity; the floor, which
knows the whole future, 0.011 / 0.20 m.

Cost: about 1 ms of CPU a step on a loaded 2-core host (the ``default`` law:
0.1-0.2 ms), most of it ADMM's small matrix products when the box binds.

Conventions: world ENU, m, s, rad; body FLU; yaw CCW; ``u`` in [-1, 1]. Pure:
numpy in, numbers out; the caller passes ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from shared.airframe import Airframe
from shared.errors import GeometryError
from shared.geometry import FloatArray, FormationError
from shared.laws.default import (
    Ahead,
    DefaultLaw,
    DefaultParams,
    _clip,
    _finite3,
    _frozen_u,
    check_gains,
)
from shared.laws.paper import Tolerance


@dataclass(frozen=True)
class PredictiveParams:
    """Horizon, weights and limits of :class:`PredictiveLaw`.

    Attributes:
        airframe: the plant the law plans with (the drone's, from the fleet file).
        tolerance: Δ and δ, the permissible errors.
        step_s: s, the plan's step (each reference is held this long).
        horizon_steps: steps in the plan (horizon = ``step_s × horizon_steps``).
        q_velocity: weight of the squared velocity error, per that of the position (s²).
        r_change: weight of the squared change of the horizontal reference between
            steps, per that of the position (m² per (m/s²)²).
        r_change_z: the same for the climb-rate reference (m² per (m/s)²).
        iterations: most ADMM iterations a step when the box binds.
        ki: 1/s, integral gain (target shift per m·s of error).
        integral_zone_m: m, the integral only runs closer than this.
        integral_limit_m: m, cap on the integral's target shift.
        k_yaw: 1/s, desired yaw rate per rad of θ.
        yaw_rate_max_rps: rad/s, cap on the commanded yaw rate.
    """

    airframe: Airframe = field(default_factory=Airframe)
    tolerance: Tolerance = field(default_factory=Tolerance)
    step_s: float = 0.1
    horizon_steps: int = 10
    q_velocity: float = 0.2
    r_change: float = 0.002
    r_change_z: float = 0.01
    iterations: int = 12
    ki: float = 0.6
    integral_zone_m: float = 0.3
    integral_limit_m: float = 0.15
    k_yaw: float = 2.0
    yaw_rate_max_rps: float = math.radians(90.0)

    def __post_init__(self) -> None:
        check_gains(self)
        if self.step_s <= 0 or not isinstance(self.horizon_steps, int) or self.horizon_steps < 2:
            raise GeometryError(
                f"step_s must be positive and horizon_steps an integer >= 2, got "
                f"{self.step_s!r}, {self.horizon_steps!r}"
            )


def expm(a: FloatArray) -> FloatArray:
    """Matrix exponential by scaling and squaring with a Taylor series (small matrices)."""
    norm = float(np.max(np.sum(np.abs(a), axis=1)))
    k = max(0, math.ceil(math.log2(norm)) + 4) if norm > 0 else 0
    m = a / 2.0**k
    out = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for i in range(1, 20):
        term = term @ m / i
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


@dataclass(frozen=True)
class _Horizon:
    """One channel condensed over the plan: positions and velocities from state and references.

    ``P = free_p @ x0 + gain_p @ u``, ``V = free_v @ x0 + gain_v @ u`` at steps 1..N.
    ``solve_to`` maps the cost's linear term to the unconstrained optimum,
    ``admm_to`` to ADMM's x-update (``(H + ρI)⁻¹``).
    """

    free_p: FloatArray
    free_v: FloatArray
    to_f_p: FloatArray
    to_f_v: FloatArray
    prev_f: FloatArray
    solve_to: FloatArray
    admm_to: FloatArray
    admm_block: FloatArray
    rho: float

    @classmethod
    def of(cls, a: FloatArray, b: FloatArray, h: float, n: int, q_v: float, r: float) -> _Horizon:
        k = a.shape[0]
        aug = np.zeros((k + 1, k + 1))
        aug[:k, :k] = a
        aug[:k, k] = b
        e = expm(aug * h)
        ad, bd = e[:k, :k], e[:k, k]
        free = np.empty((n, k, k))
        x = np.eye(k)
        impulse = np.empty((n, k))
        y = bd.copy()
        for i in range(n):
            x = ad @ x
            free[i] = x
            impulse[i] = y
            y = ad @ y
        gain = np.zeros((n, k, n))
        for i in range(n):
            for j in range(i + 1):
                gain[i, :, j] = impulse[i - j]
        gain_p, gain_v = gain[:, 0, :], gain[:, 1, :]
        d = np.eye(n) - np.eye(n, k=-1)
        hess = gain_p.T @ gain_p + q_v * gain_v.T @ gain_v + r * d.T @ d
        eig = np.linalg.eigvalsh(hess)
        rho = math.sqrt(max(float(eig[0]), 1e-12) * float(eig[-1]))
        prev = np.zeros(n)
        prev[0] = r  # D's first row pulls u[0] toward the reference in force
        admm = np.asarray(np.linalg.inv(hess + rho * np.eye(n)), dtype=np.float64)
        return cls(
            free_p=free[:, 0, :],
            free_v=free[:, 1, :],
            to_f_p=gain_p.T.copy(),
            to_f_v=q_v * gain_v.T,
            prev_f=prev,
            solve_to=np.asarray(np.linalg.inv(hess), dtype=np.float64),
            admm_to=admm,
            admm_block=np.asarray(np.kron(np.eye(2), admm), dtype=np.float64),
            rho=rho,
        )

    def linear(
        self, x0: FloatArray, target_p: FloatArray, target_v: FloatArray, u_prev: FloatArray
    ) -> FloatArray:
        """The cost's linear term (N, k) for states ``x0`` (state, k) and targets (N, k)."""
        return (
            self.to_f_p @ (target_p - self.free_p @ x0)
            + self.to_f_v @ (target_v - self.free_v @ x0)
            + np.outer(self.prev_f, u_prev)
        )


class PredictiveLaw(DefaultLaw):
    """The ``predictive`` law, with its state (commands in flight, tilt, integral, last plan).

    One instance per slave and assignment; :meth:`reset` forgets everything. It
    shares the ``default`` law's predictor (commands in flight replayed over the
    dead time) and its yaw loop.
    """

    def __init__(self, params: PredictiveParams | None = None) -> None:
        self.plan_params = params or PredictiveParams()
        pp = self.plan_params
        super().__init__(
            DefaultParams(
                airframe=pp.airframe,
                tolerance=pp.tolerance,
                goal_accel_ff=0.0,
                k_yaw=pp.k_yaw,
                yaw_rate_max_rps=pp.yaw_rate_max_rps,
            )
        )
        m = pp.airframe
        n, h = pp.horizon_steps, pp.step_s
        self._xy = _Horizon.of(
            np.array(
                [[0.0, 1.0, 0.0], [0.0, -1.0 / m.drag_tau_s, 1.0], [0.0, 0.0, -1.0 / m.tilt_tau_s]]
            ),
            np.array([0.0, 0.0, 1.0 / m.tilt_tau_s]),
            h,
            n,
            pp.q_velocity,
            pp.r_change,
        )
        self._z = _Horizon.of(
            np.array([[0.0, 1.0], [0.0, -1.0 / m.vz_tau_s]]),
            np.array([0.0, 1.0 / m.vz_tau_s]),
            h,
            n,
            pp.q_velocity,
            pp.r_change_z,
        )
        self._tau = h * np.arange(1, n + 1)
        self._half_tau2 = 0.5 * self._tau * self._tau
        self._a_max = m.gravity_m_s2 * math.tan(m.euler_angle_max_rad)
        self._eye_n = np.eye(n)
        self._to_body = np.zeros((2 * n, 2 * n))
        self._diag = np.arange(n)

    def reset(self) -> None:
        """Forget the commands in flight, the modelled tilt, the integral and the plan."""
        super().reset()
        n = self.plan_params.horizon_steps
        self._plan_xy = (np.zeros((n, 2)), np.zeros((n, 2)))
        self._plan_z = (np.zeros((n, 1)), np.zeros((n, 1)))
        self._ref_xy = np.zeros(2)
        self._ref_z = np.zeros(1)
        self.iterations_used = 0
        """ADMM iterations the last step needed (0: the unconstrained plan was in the box)."""

    def _admm(
        self,
        ch: _Horizon,
        f: FloatArray,
        to_box: FloatArray,
        lim: float,
        warm: tuple[FloatArray, FloatArray],
    ) -> tuple[FloatArray, tuple[FloatArray, FloatArray], int]:
        """The plan within ``|to_box @ u| ≤ lim`` (``to_box`` orthogonal).

        ``f`` and the plan are (N, k) with k = 1 or 2, flattened column by column
        (x's steps, then y's); ``to_box`` maps them to the box's axes (for the
        horizontal, per step the world-to-body rotation at the predicted yaw).
        The unconstrained optimum if it is in the box, else ADMM warm-started from
        the last plan shifted by one step. Returns (plan, ADMM state, iterations).
        """
        n, k = f.shape
        fv = f.T.reshape(-1)
        u = (ch.solve_to @ f).T.reshape(-1)
        if abs(to_box @ u).max() <= lim:
            plan = u.reshape(k, n).T
            return plan, (plan, np.zeros_like(plan)), 0

        def shifted(a: FloatArray) -> FloatArray:
            return np.concatenate([a[1:], a[-1:]]).T.reshape(-1)

        z, w = shifted(warm[0]), shifted(warm[1])
        rho = ch.rho
        to = ch.admm_block if k == 2 else ch.admm_to
        back = to_box.T
        tol = 1e-3 * lim
        i = 0
        maximum, minimum = np.maximum, np.minimum  # np.clip costs several times more
        for i in range(1, self.plan_params.iterations + 1):  # i is reported
            x = to @ (fv + rho * (z - w))
            z = back @ minimum(maximum(to_box @ (x + w), -lim), lim)
            w += x - z
            if i % 4 == 0 and abs(x - z).max() < tol:
                break
        plan = z.reshape(k, n).T
        return plan, (plan, w.reshape(k, n).T), i

    def _goal_horizon(
        self,
        ahead: Ahead,
        offset: tuple[float, float],
        acceleration: tuple[float, float, float],
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The goal's positions (relative to the slave's predicted position) and
        velocities at the plan's steps: horizontal (N, 2), vertical (N, 1).

        The master at constant velocity ``v = v_goal - ω × r`` and turn rate ω, the
        goal's offset ``r`` turning with it; the goal's acceleration, held over the
        horizon, on top.
        """
        ex, ey, ez = ahead.error
        gvx, gvy, gvz = ahead.goal_velocity
        w = ahead.goal_yaw_rate
        rx, ry = offset
        tau = self._tau
        vmx, vmy = gvx + w * ry, gvy - w * rx
        c, sn = np.cos(w * tau), np.sin(w * tau)
        rot_x, rot_y = c * rx - sn * ry, sn * rx + c * ry
        target_xy = np.empty((tau.size, 2))
        target_xy[:, 0] = ex + vmx * tau + rot_x - rx
        target_xy[:, 1] = ey + vmy * tau + rot_y - ry
        velocity_xy = np.empty((tau.size, 2))
        velocity_xy[:, 0] = vmx - w * rot_y
        velocity_xy[:, 1] = vmy + w * rot_x
        target_z = np.asarray((ez + gvz * tau)[:, None], dtype=np.float64)
        velocity_z = np.full((tau.size, 1), gvz)
        # The goal's acceleration a, held: Δv = a·τ, Δp = a·τ²/2. (Its turn's
        # -ω²r is in r's rotation.) Held rather than faded: offline on the brisk
        # master at full speed (horizon 1.2 s, q_velocity 0.3) a fade over 1 s gave
        # |T| p50 / p95 0.262 / 1.294 m, over 5 s 0.245 / 1.208 m, held 0.238 / 1.184 m.
        agx, agy, agz = acceleration
        agx, agy = agx + w * w * rx, agy + w * w * ry
        dp = self._half_tau2
        target_xy[:, 0] += agx * dp
        target_xy[:, 1] += agy * dp
        velocity_xy[:, 0] += agx * tau
        velocity_xy[:, 1] += agy * tau
        target_z[:, 0] += agz * dp
        velocity_z[:, 0] += agz * tau
        return target_xy, velocity_xy, target_z, velocity_z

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
        """One control step (the arguments as :meth:`DefaultLaw.step`'s).

        Args:
            goal_offset_world: m, world, the goal midpoint minus the master's
                midpoint (``r``): over the horizon the goal turns round the
                master at its turn rate. Zero: the goal translates only.

        Returns:
            ``(u, False)``: ``[vx, vy, vz, vyaw]``, body FLU, each in [-1, 1],
            read-only. It never asks to hover.

        Raises:
            GeometryError: non-finite input.
        """
        pp = self.plan_params
        m = pp.airframe
        g = m.gravity_m_s2
        rx, ry, _ = _finite3(goal_offset_world, "goal offset")
        agx, agy, agz = _finite3(goal_acceleration_world, "goal acceleration")
        ahead = self._predict(
            error, slave_velocity_world, goal_velocity_world, dt, goal_yaw_rate, (0.0, 0.0, 0.0)
        )
        s, dt, w = ahead.slave, ahead.dt, ahead.goal_yaw_rate
        ex, ey, ez = ahead.error

        target_xy, velocity_xy, target_z, velocity_z = self._goal_horizon(
            ahead, (rx, ry), (agx, agy, agz)
        )
        ix, iy, iz = self._integral
        d = math.sqrt(ex * ex + ey * ey + ez * ez)
        target_xy[:, 0] += ix
        target_xy[:, 1] += iy
        target_z[:, 0] += iz
        tau = self._tau

        # The slave's state then: tilt acceleration in the world frame at its yaw.
        cy, sy = math.cos(s.yaw), math.sin(s.yaw)
        abx, aby = g * math.tan(s.pitch), g * math.tan(s.roll)
        x0 = np.array([[0.0, 0.0], [s.vx, s.vy], [cy * abx - sy * aby, sy * abx + cy * aby]])
        f_xy = self._xy.linear(x0, target_xy, velocity_xy, self._ref_xy)

        yaw = s.yaw + w * (tau - self.plan_params.step_s)
        cyaw, syaw = np.cos(yaw), np.sin(yaw)
        to_body = self._to_body
        n = tau.size
        idx = self._diag
        to_body[idx, idx] = cyaw
        to_body[idx, idx + n] = syaw
        to_body[idx + n, idx] = -syaw
        to_body[idx + n, idx + n] = cyaw
        plan_xy, self._plan_xy, used = self._admm(
            self._xy, f_xy, to_body, self._a_max, self._plan_xy
        )
        vz_lim = m.vz_max_m_s
        f_z = self._z.linear(np.array([[0.0], [s.vz]]), target_z, velocity_z, self._ref_z)
        plan_z, self._plan_z, used_z = self._admm(self._z, f_z, self._eye_n, vz_lim, self._plan_z)
        self.iterations_used = used + used_z

        ax, ay = float(plan_xy[0, 0]), float(plan_xy[0, 1])
        vz_ref = float(plan_z[0, 0])
        self._ref_xy = plan_xy[0].copy()
        self._ref_z = plan_z[0].copy()
        a_fwd, a_left = cy * ax + sy * ay, -sy * ax + cy * ay
        ux = _clip(math.atan(a_fwd / g) / m.euler_angle_max_rad)
        uy = _clip(math.atan(a_left / g) / m.euler_angle_max_rad)
        uz = _clip(vz_ref / vz_lim)

        # The integral: near the goal, clamped, held while a reference is at its limit.
        saturated = used > 0 or used_z > 0
        if d < pp.integral_zone_m:
            if not saturated:
                ix, iy, iz = ix + pp.ki * ex * dt, iy + pp.ki * ey * dt, iz + pp.ki * ez * dt
                norm = math.sqrt(ix * ix + iy * iy + iz * iz)
                if norm > pp.integral_limit_m > 0:
                    k = pp.integral_limit_m / norm
                    ix, iy, iz = ix * k, iy * k, iz * k
        else:
            ix = iy = iz = 0.0
        self._integral = (ix, iy, iz)

        # Yaw: the default law's, on the predicted θ.
        rate_des = _clip(pp.k_yaw * ahead.theta, pp.yaw_rate_max_rps) + w
        uyaw = _clip(rate_des / m.yaw_rate_max_rad_s)

        self._send(False, (ux, uy, uz, uyaw), m.dead_time_s)
        return _frozen_u(ux, uy, uz, uyaw), False
