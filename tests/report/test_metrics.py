"""The report's metrics on synthetic series with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.report.metrics import (
    ErrorSeries,
    Tolerances,
    compute_metrics,
    flight_length,
    settling_time,
    state_durations,
    translation_overshoot,
    yaw_overshoot_deg,
)

TOL = Tolerances(position_m=0.1, yaw_deg=3.0)


def times(n: int, dt: float = 0.1) -> np.ndarray:
    """0, dt, 2 dt, ... (i / 10 is the double nearest to i * 0.1)."""
    return np.arange(n) / round(1 / dt)


def along_x(distance: np.ndarray) -> np.ndarray:
    """T = (d, 0, 0): the goal straight ahead along +x."""
    return np.column_stack([distance, np.zeros_like(distance), np.zeros_like(distance)])


def approach_series(states: list[str] | None = None) -> ErrorSeries:
    """|T| falls from 1.0 m and enters Δ at t = 2.0 s; θ is 6° until 1.5 s, then 2°."""
    t = times(51)
    d = np.where(t < 2.0, 1.0 - 0.47 * t, 0.06)
    theta = np.radians(np.where(t < 1.5, 6.0, 2.0))
    return ErrorSeries.of(t, d, theta, along_x(d), states)


def test_converges_at_two_seconds() -> None:
    m = compute_metrics(approach_series(), TOL)
    assert m.converged
    assert m.time_to_converge_s == pytest.approx(2.0)
    assert m.translation_converge_s == pytest.approx(2.0)
    assert m.yaw_converge_s == pytest.approx(1.5)
    assert m.overshoot_m == 0.0  # never passes the goal
    assert m.yaw_overshoot_deg == 0.0
    assert m.steady_error_mean_m == pytest.approx(0.06)
    assert m.steady_error_rms_m == pytest.approx(0.06)
    assert m.steady_yaw_error_deg == pytest.approx(2.0)
    assert m.initial_distance_m == pytest.approx(1.0)
    assert m.initial_theta_deg == pytest.approx(6.0)
    assert m.final_distance_m == pytest.approx(0.06)
    assert m.failsafe_s == 0.0 and m.failsafe_episodes == 0
    assert m.samples == m.flight_samples == 51
    assert m.flight_duration_s == pytest.approx(5.0)


def test_a_later_excursion_moves_the_settling_time_unless_a_hold_window_is_given() -> None:
    base = approach_series()
    d = base.distance_m.copy()
    d[30:33] = 0.2  # out of the band at t = 3.0, 3.1, 3.2 s
    series = ErrorSeries.of(base.t_s, d, base.theta, along_x(d))
    assert compute_metrics(series, TOL).time_to_converge_s == pytest.approx(3.3)
    held = compute_metrics(series, TOL, hold_s=0.5)
    assert held.time_to_converge_s == pytest.approx(2.0)
    assert held.hold_s == 0.5
    # A hold longer than the first in-band run (2.0 .. 2.9 s) skips to the next.
    assert compute_metrics(series, TOL, hold_s=1.0).time_to_converge_s == pytest.approx(3.3)
    assert compute_metrics(series, TOL, hold_s=2.0).time_to_converge_s is None


def test_overshoot_of_five_centimetres() -> None:
    tx = np.array([1.0, 0.7, 0.4, 0.15, 0.02, -0.03, -0.05, -0.04, -0.02, 0.0, 0.0, 0.0])
    t = times(tx.size)
    m = compute_metrics(ErrorSeries.of(t, np.abs(tx), np.zeros_like(tx), along_x(tx)), TOL)
    assert m.overshoot_m == pytest.approx(0.05)
    assert m.time_to_converge_s == pytest.approx(0.4)


def test_overshoot_is_measured_along_the_approach_whatever_its_direction() -> None:
    tx = np.array([1.0, 0.5, 0.08, -0.05, -0.01, 0.0])
    a = math.radians(130.0)
    rotation = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    translation = along_x(tx) @ rotation.T
    # A sideways error (perpendicular to the approach) is not overshoot.
    translation[4] += 0.03 * np.array([-math.sin(a), math.cos(a), 0.0])
    d = np.linalg.norm(translation, axis=1)
    m = compute_metrics(ErrorSeries.of(times(tx.size), d, np.zeros_like(d), translation), TOL)
    assert m.overshoot_m == pytest.approx(0.05)


def test_yaw_overshoot_in_degrees() -> None:
    theta_deg = np.array([10.0, 6.0, 2.0, -1.0, -4.0, -2.0, 0.0, 0.0])
    d = np.full(theta_deg.size, 0.05)
    m = compute_metrics(
        ErrorSeries.of(times(theta_deg.size), d, np.radians(theta_deg), along_x(d)), TOL
    )
    assert m.yaw_overshoot_deg == pytest.approx(4.0)
    # Out of δ at t = 0.4 s: settles for good at 0.5 s.
    assert m.time_to_converge_s == pytest.approx(0.5)


def test_a_failsafe_episode_of_half_a_second() -> None:
    states = ["tracking"] * 31
    states[10:15] = ["failsafe_hover"] * 5  # t = 1.0 .. 1.4 s; tracking again at 1.5 s
    t = times(31)
    d = np.full(31, 0.05)
    m = compute_metrics(ErrorSeries.of(t, d, np.zeros(31), along_x(d), states), TOL)
    assert m.failsafe_s == pytest.approx(0.5)
    assert m.failsafe_hover_s == pytest.approx(0.5)
    assert m.landing_s == 0.0
    assert m.failsafe_episodes == 1
    # Failsafe samples are out of the band, whatever their numbers say.
    assert m.time_to_converge_s == pytest.approx(1.5)


def test_never_converges() -> None:
    t = times(51)
    d = np.full(51, 0.3)
    m = compute_metrics(ErrorSeries.of(t, d, np.radians(np.full(51, 1.0)), along_x(d)), TOL)
    assert not m.converged
    assert m.time_to_converge_s is None
    assert m.translation_converge_s is None
    assert m.yaw_converge_s == pytest.approx(0.0)
    assert m.overshoot_m is None  # never within Δ
    assert m.steady_error_mean_m == pytest.approx(0.3)


def test_landing_at_the_end_ends_the_flight_but_counts_as_failsafe_time() -> None:
    series = approach_series()
    states = ["tracking"] * 41 + ["landing"] * 10  # from t = 4.1 s
    d = series.distance_m.copy()
    d[41:] = np.linspace(0.2, 1.0, 10)  # descending: |T| grows
    landing = ErrorSeries.of(series.t_s, d, series.theta, along_x(d), states)
    m = compute_metrics(landing, TOL)
    assert m.time_to_converge_s == pytest.approx(2.0)
    assert m.flight_samples == 41
    assert m.steady_error_mean_m == pytest.approx(0.06)
    assert m.landing_s == pytest.approx(0.9)
    assert m.failsafe_s == pytest.approx(0.9)


def test_a_failsafe_at_the_end_is_no_convergence() -> None:
    series = approach_series()
    states = ["tracking"] * 40 + ["failsafe_hover"] * 6 + ["landing"] * 5
    m = compute_metrics(
        ErrorSeries.of(series.t_s, series.distance_m, series.theta, series.translation, states),
        TOL,
        end_s=5.5,
    )
    assert m.time_to_converge_s is None
    assert m.flight_samples == 46
    assert m.failsafe_hover_s == pytest.approx(0.6)
    assert m.landing_s == pytest.approx(0.5 + 0.4)  # the last sample holds until end_s
    assert m.failsafe_episodes == 1


def test_pieces() -> None:
    assert flight_length(["tracking", "idle", "holding", "landing", "idle"]) == 3
    assert flight_length(["idle", "idle"]) == 0
    t = times(5)
    ok = np.array([False, True, True, False, True])
    assert settling_time(t, ok) == pytest.approx(0.4)
    assert settling_time(t, ok, hold_s=0.1) == pytest.approx(0.1)
    assert settling_time(t, ok, hold_s=0.0) == pytest.approx(0.1)
    assert settling_time(t, np.zeros(5, dtype=bool)) is None
    with pytest.raises(ValueError):
        settling_time(t, ok, hold_s=-1.0)
    assert state_durations(t, ["a", "b", "b", "a", "a"]) == pytest.approx({"a": 0.2, "b": 0.2})
    assert translation_overshoot(np.zeros((0, 3)), np.zeros(0), 0.1) is None
    assert translation_overshoot(np.zeros((2, 3)), np.zeros(2), 0.1) is None
    assert yaw_overshoot_deg(np.zeros(3), 0.05) is None


def test_an_empty_or_idle_episode_has_no_numbers() -> None:
    m = compute_metrics(ErrorSeries.of([], [], []), TOL)
    assert m.samples == 0 and not m.converged and m.initial_distance_m is None
    idle = compute_metrics(ErrorSeries.of(times(3), [0.0] * 3, [0.0] * 3, states=["idle"] * 3), TOL)
    assert idle.flight_samples == 0 and idle.time_to_converge_s is None
    assert idle.steady_error_mean_m is None


def test_bad_series_and_tolerances_are_refused() -> None:
    with pytest.raises(ValueError, match="one value per sample"):
        ErrorSeries.of([0, 1], [0.1], [0.0, 0.0])
    with pytest.raises(ValueError, match="non-finite"):
        ErrorSeries.of([0, 1], [0.1, math.nan], [0.0, 0.0])
    with pytest.raises(ValueError, match="non-decreasing"):
        ErrorSeries.of([1, 0], [0.1, 0.1], [0.0, 0.0])
    with pytest.raises(ValueError):
        Tolerances(position_m=0.0, yaw_deg=3.0)
    with pytest.raises(ValueError):
        compute_metrics(ErrorSeries.of([0], [0.1], [0.0]), TOL, steady_window_s=0.0)
