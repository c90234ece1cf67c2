"""Tests of bench.plant: the offline plant is the simulator's identified model."""

from __future__ import annotations

import math

import pytest

from bench.plant import G, Plant, PlantParams

STILL = PlantParams(hover_drift_mps=0.0, velocity_noise_mps=0.0)
"""No hover drift and no noise, so that the start is exactly at rest."""


def test_dead_time_then_tilt_lag() -> None:
    p = Plant((0.0, 0.0, 1.0), params=STILL)
    p.send("move", (1.0, 0.0, 0.0, 0.0))
    p.step(0.099)
    assert p.state.pitch_tilt == 0.0 and p.mode == "hover"
    p.step(0.001 + 0.14)
    # One time constant after the dead time: 63 % of 0.21 rad.
    assert p.state.pitch_tilt == pytest.approx(0.21 * (1 - math.exp(-1)), rel=0.02)
    assert p.mode == "move"


def test_terminal_speed_is_tilt_against_drag() -> None:
    p = Plant((0.0, 0.0, 1.0), yaw=math.pi / 2, params=STILL)  # nose along world +y
    p.send("move", (0.5, 0.0, 0.0, 0.0))
    p.step(15.0)
    v = G * math.tan(0.5 * 0.21) * 1.72
    assert p.state.velocity[1] == pytest.approx(v, rel=1e-3)
    assert p.state.velocity[0] == pytest.approx(0.0, abs=1e-9)


def test_roll_moves_left_in_the_body() -> None:
    p = Plant((0.0, 0.0, 1.0), yaw=0.0, params=STILL)
    p.send("move", (0.0, 0.5, 0.0, 0.0))
    p.step(3.0)
    assert p.state.velocity[1] > 0.5 and abs(p.state.velocity[0]) < 1e-9


def test_climb_and_yaw_rate() -> None:
    p = Plant((0.0, 0.0, 1.0), params=STILL)
    p.send("move", (0.0, 0.0, 1.0, 0.5))
    p.step(0.1 + 0.7)
    assert p.state.velocity[2] == pytest.approx(0.7 * (1 - math.exp(-1)), rel=0.02)
    assert p.state.yaw_rate == pytest.approx(math.radians(50.0), rel=1e-3)
    p.step(5.0)
    assert p.state.velocity[2] == pytest.approx(0.7, rel=1e-3)


def test_hover_brakes_to_a_small_drift() -> None:
    quiet = PlantParams(velocity_noise_mps=0.0)
    for seed in range(10):
        p = Plant((0.0, 0.0, 1.0), params=quiet, seed=seed)
        p.send("move", (1.0, -1.0, 0.5, 1.0))
        p.step(2.0)
        p.send("hover")
        p.step(2.8)  # before the drift is redrawn at 5 s
        vx, vy, vz = p.state.velocity
        assert abs(vx) <= 0.03 + 1e-3 and abs(vy) <= 0.03 + 1e-3
        assert abs(vz) < 0.02 and abs(p.state.yaw_rate) < 1e-6


def test_hover_brake_time_constant() -> None:
    p = Plant((0.0, 0.0, 1.0), params=STILL)
    p.send("move", (1.0, 0.0, 0.0, 0.0))
    p.step(1.0)
    p.send("hover")
    p.step(0.1 + 0.2)  # dead time, then the tilt swings over
    v0 = p.state.velocity[0]
    p.step(0.5)
    assert p.state.velocity[0] == pytest.approx(v0 * math.exp(-1), rel=0.15)


def test_seeded_and_repeatable() -> None:
    def fly(seed: int) -> list[float]:
        p = Plant((0.0, 0.0, 1.0), seed=seed)
        p.send("hover")
        p.step(5.0)
        return list(p.state.position)

    assert fly(3) == fly(3)
    assert fly(3) != fly(4)


def test_refuses_other_modes() -> None:
    with pytest.raises(ValueError):
        Plant((0.0, 0.0, 0.0)).send("takeoff")


def test_params_are_the_identified_ones() -> None:
    p = PlantParams()
    assert (p.dead_time_s, p.tilt_per_unit_rad, p.tilt_tau_s, p.drag_tau_s) == (
        0.1,
        0.21,
        0.14,
        1.72,
    )
    assert (p.vz_per_unit_mps, p.vz_tau_s, p.yaw_tau_s) == (0.7, 0.7, 0.05)
    assert p.yaw_rate_per_unit_rps == pytest.approx(math.radians(100))
