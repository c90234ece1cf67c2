"""bench/floor.py: the offline optimal control's channels and its ADMM solver, and the
causal floor (the same problem re-solved each step from the master's past), on cases
with a known answer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.floor import STEP_S, Channel, FloorError, _solve, causal_floor, floor, horizontal
from shared.airframe import Airframe


def integrator(h: float, limit: float) -> Channel:
    """Position from a velocity reference with no lag: y[k+1] = y[k] + h·u[k]."""
    return Channel(np.array([[1.0]]), np.array([h]), limit)


def test_unconstrained_target_is_met() -> None:
    ch = integrator(0.1, 10.0)
    n = 30
    target = np.sin(np.arange(1, n + 1) * 0.2)[:, None]  # slope at most 2 m/s: inside the box
    out = _solve(ch, target, [np.zeros(1)], lambda u: np.clip(u, -10.0, 10.0), 1e-8, 20000)
    np.testing.assert_allclose(out, target, atol=1e-3)


def test_the_box_binds_where_the_target_outruns_it() -> None:
    # A ramp at twice the limit: every gradient pushes u up, so u = limit at every
    # step is the optimum (KKT), and the output is the limit's own ramp.
    h, limit, n = 0.1, 0.5, 25
    ch = integrator(h, limit)
    target = (2.0 * limit * h * np.arange(1, n + 1, dtype=np.float64))[:, None]
    out = _solve(ch, target, [np.zeros(1)], lambda u: np.clip(u, -limit, limit), 1e-4, 20000)
    np.testing.assert_allclose(out[:, 0], limit * h * np.arange(1, n + 1), atol=1e-3)


def test_horizontal_channel_holds_a_steady_speed_with_drag() -> None:
    # x' = v, v' = a - v/τ, a' = (u - a)/τ_tilt: at a steady speed v the reference
    # that holds it is v/τ_drag, and the state (x, v, v/τ_drag) stays on the line.
    m = Airframe()
    ch = horizontal(m)
    v = 0.8
    x = np.array([0.0, v, v / m.drag_tau_s])
    for _ in range(50):
        x = ch.a @ x + ch.b * (v / m.drag_tau_s)
    assert x[0] == pytest.approx(50 * STEP_S * v, rel=1e-9)
    assert x[1] == pytest.approx(v, rel=1e-9)


def test_floor_of_a_goal_at_constant_velocity_is_zero() -> None:
    t = np.arange(0.0, 4.0 + 1e-9, STEP_S)
    goal = np.stack([0.6 * t, -0.3 * t, 1.0 + 0.2 * t], axis=1)
    yaw = np.full(t.size, 0.4)
    got = floor(t, goal, yaw)
    _p50, p95, th95 = got.percentiles(0.0)
    assert p95 < 2e-3 and th95 < 1e-4


def test_floor_of_a_jump_converges_and_respects_the_tilt() -> None:
    # The goal jumps 3 m along x at 2 s. Knowing it in advance, the optimum sets off
    # early, but it cannot cover the distance faster than the tilt allows (from
    # rest, at most a_max·t²/2), so the error at the jump is large; after it the
    # error falls to nothing (the solver converges: no residual left).
    t = np.arange(0.0, 8.0 + 1e-9, STEP_S)
    goal = np.zeros((t.size, 3))
    goal[t >= 2.0, 0] = 3.0
    got = floor(t, goal, np.zeros(t.size))
    a_max = 9.81 * math.tan(Airframe().euler_angle_max_rad)
    position = np.where(got.t >= 2.0, 3.0 - got.distance, got.distance)
    reach = 0.5 * a_max * got.t**2
    assert np.all(np.abs(position) <= reach + 1e-9)
    at_jump = got.distance[np.searchsorted(got.t, 2.0)]
    assert 0.5 < at_jump < 3.0 - 0.5 * a_max * 0.5**2
    assert got.percentiles(4.5)[1] < 2e-3


def test_a_solver_that_runs_out_of_iterations_says_so() -> None:
    t = np.arange(0.0, 8.0 + 1e-9, STEP_S)
    goal = np.zeros((t.size, 3))
    goal[t >= 2.0, 0] = 3.0
    with pytest.raises(FloorError):
        floor(t, goal, np.zeros(t.size), iterations=5)


CONTROL_S = 1.0 / 30.0


def crabbing(t: np.ndarray, v: float, w: float) -> tuple[np.ndarray, np.ndarray]:
    """A master at ``v`` along x (and climbing at v/4) while it turns at ``w``."""
    return np.stack([v * t, np.zeros_like(t), 1.0 + 0.25 * v * t], axis=1), w * t


def test_causal_floor_tracks_a_master_its_extrapolation_predicts() -> None:
    # At constant velocity and turn rate (the goal, 1.5 m to the left, swinging round
    # it) the extrapolation is the future: once the start-up (from rest onto a
    # moving goal) is over, nothing is left.
    t = np.arange(0.0, 8.0 + 1e-9, CONTROL_S)
    master, yaw = crabbing(t, 0.5, 0.3)
    got = causal_floor(t, master, yaw, (0.0, 1.5, 0.0))
    _p50, p95, th95 = got.percentiles(4.0)
    assert p95 < 2e-3 and th95 < 1e-3
    assert got.distance[:5].max() > 0.005  # it did start from rest


def test_causal_floor_pays_for_what_it_cannot_foresee() -> None:
    # The master sets off at 1 m/s at 2 s. The floor knows and leaves early; the
    # causal floor sees it only as it happens and acts a dead time later, by when
    # the goal is about v·(dead time + a step) ahead; handed 1 s of the future it
    # is nearly as good as the floor.
    t = np.arange(0.0, 6.0 + 1e-9, CONTROL_S)
    master = np.zeros((t.size, 3))
    master[:, 2] = 1.0
    master[:, 0] = np.maximum(t - 2.0, 0.0)
    yaw = np.zeros(t.size)
    offset = (0.0, 1.5, 0.0)
    causal = causal_floor(t, master, yaw, offset)
    foreseen = causal_floor(t, master, yaw, offset, preview_s=1.0)
    known = floor(t, master + np.array(offset), yaw)
    late = float(causal.distance.max())
    dead_s = Airframe().dead_time_s
    assert late > 1.0 * dead_s
    assert float(foreseen.distance.max()) < 0.3 * late
    assert float(known.distance.max()) < 0.3 * late
    assert causal.percentiles(5.0)[1] < 2e-3  # and it catches up
