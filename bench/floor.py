r"""The floor: the best tracking the airframe allows on a known goal trajectory.

An offline optimal-control computation on the airframe's own model
(:class:`~shared.airframe.Airframe`) and its limits, with the whole goal
trajectory known in advance. Each channel is a linear time-invariant model,
discretised exactly (zero-order hold) at ``step_s``:

* **horizontal** (x and y together): the world acceleration ``a`` follows its
  reference ``u`` through the tilt lag (``tilt_tau_s``), the velocity obeys
  ``v' = a - v / drag_tau_s``; the reference is bounded in the *body* frame
  of a slave that holds its goal's heading: each body axis within
  ``g·tan(euler_angle_max_rad)`` (the tilt limit, per axis: a box turning with
  the goal's heading);
* **vertical**: the climb rate follows its reference through ``vz_tau_s``,
  ``|u| ≤ vz_max_m_s``;
* **yaw**: the yaw rate follows its reference through ``yaw_tau_s``,
  ``|u| ≤ yaw_rate_max``.

It minimises the sum of squared position (or heading) errors plus a small
penalty on the change of ``u`` between steps, subject to the box: a convex QP.
It is solved by ADMM (the alternating direction method of multipliers): the
quadratic part's normal equations ``(GᵀG + εDᵀD + ρI) x = ...`` are
inverted once (``G`` is the lower-triangular Toeplitz map from the
references to the positions, so one matrix serves both horizontal axes), the
box is a projection per step, and the iteration stops when the two copies of
``u`` agree to 1e-5 of the limit.

**Dead time.** With the trajectory known in advance the optimal references
are simply sent ``dead_time_ms`` early: the floor is the same with or without
the dead time. A law cannot do that: it knows the master's motion only up to
now, and must predict it over the dead time. The gap between a law and this
floor therefore holds the cost of the dead time (prediction), of estimating
the master's and the slave's motion from noisy poses, and of the law's own
design. The drag and the lags are modelled linearly (``a`` for ``g·tan(tilt)``:
under 1.5 % apart at the tilt limit).

The percentiles the bench reports come from this least-squares optimum; it
minimises the mean square, so its p95 is not a strict lower bound on every
law's p95, but no law on this airframe gets far below it.

**The causal floor** (:func:`causal_floor`) takes the preview away: the same
problem re-solved at every control step over a finite horizon, from the
slave's exact state, knowing the master's true poses up to now only and
extrapolating them (constant velocity and turn rate, or acceleration too). It
is what a law with a perfect model, perfect state and no noise would reach
with that prediction; a law's gap to it is the law's, its gap to the floor
the prediction's. Like the floor's, its percentiles are not a strict bound: a
law that predicts differently may beat it on a stretch.

Pure numpy: arrays in, arrays out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from shared.airframe import Airframe
from shared.errors import WingmanError
from shared.geometry import FloatArray
from shared.laws.predictive import expm

#: share of the limit to which ADMM's two copies of u must agree.
TOLERANCE = 1e-5

#: s, the discretisation step (the lags' 0.05-0.7 s are resolved exactly by the ZOH).
STEP_S = 0.04


class FloorError(WingmanError):
    """The floor's solver did not converge."""

    def __init__(self, iterations: int) -> None:
        super().__init__(f"the floor's ADMM did not converge in {iterations} iterations")


def _discrete(a: FloatArray, b: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation of ``x' = a x + b u``."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    e = expm(aug * h)
    return e[:n, :n], e[:n, n]


@dataclass(frozen=True)
class Channel:
    """One linear channel: ``x[k+1] = A x[k] + B u[k]``, output ``x[0]`` (position or heading).

    Attributes:
        a: (n, n) state transition over one step.
        b: (n,) input vector.
        limit: ``|u|`` bound (per body axis for the horizontal channel).
    """

    a: FloatArray
    b: FloatArray
    limit: float

    def response(self, n: int) -> FloatArray:
        """The output's impulse response: ``h[k]`` = output at step k+1 per unit u at step 0."""
        out = np.empty(n)
        x = self.b.copy()
        for k in range(n):
            out[k] = x[0]
            x = self.a @ x
        return out

    def free(self, x0: FloatArray, n: int) -> FloatArray:
        """The output at steps 1..n with u = 0 from state ``x0``."""
        out = np.empty(n)
        x = np.asarray(x0, dtype=float).copy()
        for k in range(n):
            x = self.a @ x
            out[k] = x[0]
        return out


def horizontal(m: Airframe, h: float = STEP_S) -> Channel:
    """Position, velocity, acceleration; u = the acceleration's reference."""
    a = np.array(
        [[0.0, 1.0, 0.0], [0.0, -1.0 / m.drag_tau_s, 1.0], [0.0, 0.0, -1.0 / m.tilt_tau_s]]
    )
    b = np.array([0.0, 0.0, 1.0 / m.tilt_tau_s])
    ad, bd = _discrete(a, b, h)
    return Channel(ad, bd, m.gravity_m_s2 * math.tan(m.euler_angle_max_rad))


def vertical(m: Airframe, h: float = STEP_S) -> Channel:
    """Height and climb rate; u = the climb rate's reference."""
    a = np.array([[0.0, 1.0], [0.0, -1.0 / m.vz_tau_s]])
    b = np.array([0.0, 1.0 / m.vz_tau_s])
    ad, bd = _discrete(a, b, h)
    return Channel(ad, bd, m.vz_max_m_s)


def heading(m: Airframe, h: float = STEP_S) -> Channel:
    """Yaw and yaw rate; u = the yaw rate's reference."""
    a = np.array([[0.0, 1.0], [0.0, -1.0 / m.yaw_tau_s]])
    b = np.array([0.0, 1.0 / m.yaw_tau_s])
    ad, bd = _discrete(a, b, h)
    return Channel(ad, bd, m.yaw_rate_max_rad_s)


def _toeplitz(resp: FloatArray) -> FloatArray:
    n = resp.size
    idx = np.arange(n)
    lag = idx[:, None] - idx[None, :]
    return np.where(lag >= 0, resp[np.clip(lag, 0, n - 1)], 0.0)


def _solve(
    ch: Channel,
    targets: FloatArray,
    x0s: list[FloatArray],
    project: Callable[[FloatArray], FloatArray],
    smooth: float,
    iterations: int,
) -> FloatArray:
    """ADMM on ``min Σ ||G u_j + free_j - target_j||² + smooth·||D u_j||²`` s.t. ``project``.

    ``targets`` is (n, k): k channels sharing the model (the horizontal's x and y).
    Returns the outputs (n, k).
    """
    n, k = targets.shape
    g = _toeplitz(ch.response(n))
    free = np.stack([ch.free(x0s[j], n) for j in range(k)], axis=1)
    d = np.eye(n) - np.eye(n, k=-1)
    hess = g.T @ g + smooth * (d.T @ d)
    # ADMM converges fastest with ρ near the geometric mean of the Hessian's extreme
    # eigenvalues; a tenth of it did best here (a 3 m jump: 622 iterations against
    # 4952 with ρ = 1e-3·trace/n, which had stopped short at 3000 with 1.6 cm of
    # error left where the optimum has none).
    eig = np.linalg.eigvalsh(hess)
    rho = 0.1 * math.sqrt(max(float(eig[0]), 1e-12) * float(eig[-1]))
    inv = np.linalg.inv(hess + rho * np.eye(n))
    rhs0 = g.T @ (targets - free)
    z = np.zeros((n, k))
    w = np.zeros((n, k))
    x = z
    tol = TOLERANCE
    for _ in range(iterations):
        x = inv @ (rhs0 + rho * (z - w))
        z_new = project(x + w)
        w = w + x - z_new
        moved = float(np.max(np.abs(z_new - z)))
        z = z_new
        if float(np.max(np.abs(x - z))) < tol * ch.limit and moved < tol * ch.limit:
            break
    else:
        raise FloorError(iterations)
    return g @ z + free


@dataclass(frozen=True)
class Floor:
    """The optimum's errors at each step (after the first).

    Attributes:
        t: s, (n,).
        distance: |T| m, (n,).
        theta: rad, (n,).
    """

    t: FloatArray
    distance: FloatArray
    theta: FloatArray

    def percentiles(self, after_s: float) -> tuple[float, float, float]:
        """(|T| p50 m, |T| p95 m, |θ| p95 rad) from ``after_s`` on."""
        keep = self.t >= after_s
        d, th = self.distance[keep], np.abs(self.theta[keep])
        return (
            float(np.percentile(d, 50)),
            float(np.percentile(d, 95)),
            float(np.percentile(th, 95)),
        )


def floor(
    t: npt.ArrayLike,
    goal: npt.ArrayLike,
    goal_yaw: npt.ArrayLike,
    airframe: Airframe | None = None,
    *,
    smooth: float = 1e-4,
    iterations: int = 20000,
) -> Floor:
    """The best tracking of ``goal`` (m, world, (n, 3)) and ``goal_yaw`` (rad, (n,)).

    ``t`` (s, (n,)) must be evenly spaced at about :data:`STEP_S`; the slave
    starts on its goal with the goal's velocity (from the first two samples) and
    no acceleration.
    """
    m = airframe or Airframe()
    t = np.asarray(t, dtype=float)
    goal = np.asarray(goal, dtype=float)
    yaw = np.unwrap(np.asarray(goal_yaw, dtype=float))
    h = float(t[1] - t[0])
    v0 = (goal[1] - goal[0]) / h
    w0 = (yaw[1] - yaw[0]) / h

    ch_h = horizontal(m, h)
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    lim = ch_h.limit

    def box_in_body(u: FloatArray) -> FloatArray:
        fwd = np.clip(c * u[:, 0] + s * u[:, 1], -lim, lim)
        left = np.clip(-s * u[:, 0] + c * u[:, 1], -lim, lim)
        return np.stack([c * fwd - s * left, s * fwd + c * left], axis=1)

    x0s = [np.array([goal[0, i], v0[i], v0[i] / m.drag_tau_s]) for i in range(2)]
    xy = _solve(ch_h, goal[1:, :2], x0s, box_in_body, smooth, iterations)

    ch_v = vertical(m, h)

    def box(u: FloatArray, limit: float) -> FloatArray:
        return np.clip(u, -limit, limit)

    z = _solve(
        ch_v,
        goal[1:, 2:3],
        [np.array([goal[0, 2], v0[2]])],
        lambda u: box(u, ch_v.limit),
        smooth,
        iterations,
    )
    ch_y = heading(m, h)
    psi = _solve(
        ch_y,
        yaw[1:, None],
        [np.array([yaw[0], w0])],
        lambda u: box(u, ch_y.limit),
        smooth,
        iterations,
    )
    err = goal[1:] - np.concatenate([xy, z], axis=1)
    return Floor(
        t=t[1:],
        distance=np.linalg.norm(err, axis=1),
        theta=np.remainder(yaw[1:] - psi[:, 0] + math.pi, 2 * math.pi) - math.pi,
    )


# ------------------------------------------------------------------ the causal floor

#: s, the causal floor's horizon (longer changes nothing: ``docs/benchmarks.md``).
CAUSAL_HORIZON_S = 2.0
#: most ADMM iterations per channel and step of the causal floor (warm-started).
CAUSAL_ITERATIONS = 400


class _Receding:
    """One channel's finite-horizon problem, re-solved every step from a given state.

    ``min ||G u + F x0 - target||² + smooth·||u - shift(u, u_prev)||²`` within
    ``project``: the floor's problem over ``n`` steps, the change of ``u``
    counted from the reference already sent.
    """

    def __init__(self, ch: Channel, n: int, smooth: float) -> None:
        self.ch = ch
        self.g = _toeplitz(ch.response(n))
        k = ch.a.shape[0]
        free = np.empty((n, k))
        x = np.eye(k)
        for i in range(n):
            x = ch.a @ x
            free[i] = x[0]
        self.free = free
        d = np.eye(n) - np.eye(n, k=-1)
        hess = self.g.T @ self.g + smooth * (d.T @ d)
        eig = np.linalg.eigvalsh(hess)
        self.rho = 0.1 * math.sqrt(max(float(eig[0]), 1e-12) * float(eig[-1]))
        self.unconstrained = np.linalg.inv(hess)
        self.inv = np.linalg.inv(hess + self.rho * np.eye(n))
        self.smooth = smooth
        self.n = n
        self.capped = 0
        """steps whose ADMM stopped at the iteration cap (its plan projected into the box)."""

    def solve(
        self,
        x0: FloatArray,
        targets: FloatArray,
        u_prev: FloatArray,
        project: Callable[[FloatArray], FloatArray],
        warm: tuple[FloatArray, FloatArray] | None,
    ) -> tuple[FloatArray, tuple[FloatArray, FloatArray]]:
        """The plan (n, k) from states ``x0`` (state, k) to ``targets`` (n, k).

        Returns the plan and ADMM's state (for the next step's warm start).
        """
        rhs = self.g.T @ (targets - self.free @ x0)
        rhs[0] += self.smooth * u_prev
        u = self.unconstrained @ rhs
        if np.allclose(project(u), u, rtol=0.0, atol=1e-9):
            return u, (u, np.zeros_like(u))
        if warm is None:
            z, w = project(u), np.zeros_like(u)
        else:
            z = np.concatenate([warm[0][1:], warm[0][-1:]])
            w = np.concatenate([warm[1][1:], warm[1][-1:]])
        tol = 1e-4 * self.ch.limit
        rho = self.rho
        for _ in range(CAUSAL_ITERATIONS):
            x = self.inv @ (rhs + rho * (z - w))
            z_new = project(x + w)
            w = w + x - z_new
            moved = float(np.max(np.abs(z_new - z)))
            z = z_new
            if float(np.max(np.abs(x - z))) < tol and moved < tol:
                break
        else:
            self.capped += 1
        return z, (z, w)


def _body_box(yaw: FloatArray, lim: float) -> Callable[[FloatArray], FloatArray]:
    c, s = np.cos(yaw), np.sin(yaw)

    def project(u: FloatArray) -> FloatArray:
        fwd = np.clip(c * u[:, 0] + s * u[:, 1], -lim, lim)
        left = np.clip(-s * u[:, 0] + c * u[:, 1], -lim, lim)
        return np.stack([c * fwd - s * left, s * fwd + c * left], axis=1)

    return project


def _rate(x: FloatArray, k: int, h: float) -> tuple[FloatArray, FloatArray]:
    """Velocity and acceleration at sample ``k`` from samples ``k-2..k`` only (backward)."""
    if k >= 2:
        v = (3.0 * x[k] - 4.0 * x[k - 1] + x[k - 2]) / (2.0 * h)
        a = (x[k] - 2.0 * x[k - 1] + x[k - 2]) / (h * h)
    elif k == 1:
        v, a = (x[1] - x[0]) / h, np.zeros_like(x[0])
    else:
        v, a = np.zeros_like(x[0]), np.zeros_like(x[0])
    return v, a


@dataclass(frozen=True)
class CausalFloor(Floor):
    """:class:`Floor`'s errors, and the steps whose ADMM stopped at its cap.

    Attributes:
        capped: (horizontal, vertical, yaw) steps at :data:`CAUSAL_ITERATIONS`.
    """

    capped: tuple[int, int, int] = (0, 0, 0)


def causal_floor(
    t: npt.ArrayLike,
    master: npt.ArrayLike,
    master_yaw: npt.ArrayLike,
    offset: npt.ArrayLike,
    airframe: Airframe | None = None,
    *,
    horizon_s: float = CAUSAL_HORIZON_S,
    accel_fade_s: float = 0.0,
    preview_s: float = 0.0,
    smooth: float = 1e-4,
) -> CausalFloor:
    """The best tracking without preview: the floor's problem re-solved every step.

    ``t`` (s, (n,), evenly spaced: the control step), ``master`` (m, world,
    (n, 3)) and ``master_yaw`` (rad, (n,)) are the master's true poses at each
    control step; the goal is the master's position plus ``offset`` (m, (3,),
    in the master's frame: x forward, y left) turned by its yaw, the goal's
    heading the master's. At step k the solver knows the master's poses up to
    t[k] only (no noise): its velocity and turn rate (and, with
    ``accel_fade_s`` > 0, its acceleration and turn-rate change fading with
    that time constant; ``math.inf``: held) from its last three poses, extrapolated over the
    dead time and ``horizon_s``. The slave is the airframe's linear model
    (the floor's channels) with its dead time rounded to whole steps, its
    state known exactly: the state when this step's reference takes effect is
    the replay of the references in flight. The horizontal box turns with the
    slave's planned heading. The first reference of each plan is sent.

    ``preview_s`` > 0 hands the solver the master's true future that far ahead
    (extrapolated from there on): how much foresight a target needs.

    The slave starts on its goal at rest with the master (the brisk path
    starts at rest).
    """
    m = airframe or Airframe()
    t = np.asarray(t, dtype=float)
    pos = np.asarray(master, dtype=float)
    yaw = np.unwrap(np.asarray(master_yaw, dtype=float))
    r = np.asarray(offset, dtype=float)
    h = float(t[1] - t[0])
    n_plan = max(2, round(horizon_s / h))
    delay = round(m.dead_time_s / h)

    def goal(p: FloatArray, psi: FloatArray) -> FloatArray:
        c, s = np.cos(psi), np.sin(psi)
        return np.stack(
            [p[..., 0] + c * r[0] - s * r[1], p[..., 1] + s * r[0] + c * r[1], p[..., 2] + r[2]],
            axis=-1,
        )

    true_goal = goal(pos, yaw)
    ch_h, ch_v, ch_y = horizontal(m, h), vertical(m, h), heading(m, h)
    rh, rv, ry = (_Receding(ch, n_plan, smooth) for ch in (ch_h, ch_v, ch_y))
    lim_v, lim_y = ch_v.limit, ch_y.limit

    def clip_v(u: FloatArray) -> FloatArray:
        return np.clip(u, -lim_v, lim_v)

    def clip_y(u: FloatArray) -> FloatArray:
        return np.clip(u, -lim_y, lim_y)

    # States: horizontal (3, 2) = position, velocity, acceleration per x/y column.
    xh = np.zeros((3, 2))
    xh[0] = true_goal[0, :2]
    xv = np.array([[true_goal[0, 2]], [0.0]])
    xy = np.array([[yaw[0]], [0.0]])
    flight: list[tuple[FloatArray, FloatArray, FloatArray]] = [
        (np.zeros(2), np.zeros(1), np.zeros(1)) for _ in range(delay)
    ]
    warm_h = warm_v = warm_y = None
    sent_h, sent_v, sent_y = np.zeros(2), np.zeros(1), np.zeros(1)
    steps = np.arange(1, n_plan + 1)
    n = t.size
    dist = np.empty(n - 1)
    theta = np.empty(n - 1)
    preview = round(preview_s / h)
    for k in range(n - 1):
        known = min(k + preview, n - 1)
        v, a = _rate(pos, known, h)
        w, dw = _rate(yaw, known, h)
        index = k + delay + steps
        tau = np.maximum(index - known, 0) * h
        if math.isinf(accel_fade_s):
            dp = 0.5 * tau * tau
        elif accel_fade_s > 0:
            e = 1.0 - np.exp(-tau / accel_fade_s)
            dp = accel_fade_s * (tau - accel_fade_s * e)
        else:
            dp = np.zeros_like(tau)
        p_pred = pos[known] + np.outer(tau, v) + np.outer(dp, a)
        psi_pred = yaw[known] + w * tau + dw * dp
        seen = index <= known
        p_pred[seen] = pos[index[seen]]
        psi_pred[seen] = yaw[index[seen]]
        g_pred = goal(p_pred, psi_pred)
        # The state when this step's reference takes effect.
        ph, pv, py = xh.copy(), xv.copy(), xy.copy()
        for uh, uv, uy in flight:
            ph = ch_h.a @ ph + np.outer(ch_h.b, uh)
            pv = ch_v.a @ pv + np.outer(ch_v.b, uv)
            py = ch_y.a @ py + np.outer(ch_y.b, uy)
        plan_y, warm_y = ry.solve(py, psi_pred[:, None], sent_y, clip_y, warm_y)
        headings = np.concatenate([py[0], (ry.g @ plan_y + ry.free @ py)[:-1, 0]])
        plan_h, warm_h = rh.solve(
            ph, g_pred[:, :2], sent_h, _body_box(headings, ch_h.limit), warm_h
        )
        plan_v, warm_v = rv.solve(pv, g_pred[:, 2:3], sent_v, clip_v, warm_v)
        sent_h, sent_v, sent_y = plan_h[0].copy(), plan_v[0].copy(), plan_y[0].copy()
        flight.append((sent_h, sent_v, sent_y))
        uh, uv, uy = flight.pop(0)
        uh = _body_box(xy[0], ch_h.limit)(uh[None, :])[0]
        xh = ch_h.a @ xh + np.outer(ch_h.b, uh)
        xv = ch_v.a @ xv + np.outer(ch_v.b, uv)
        xy = ch_y.a @ xy + np.outer(ch_y.b, uy)
        err = true_goal[k + 1] - np.array([xh[0, 0], xh[0, 1], xv[0, 0]])
        dist[k] = float(np.linalg.norm(err))
        theta[k] = math.remainder(float(yaw[k + 1] - xy[0, 0]), 2 * math.pi)
    return CausalFloor(
        t=t[1:], distance=dist, theta=theta, capped=(rh.capped, rv.capped, ry.capped)
    )
