"""bench.offline's plant: the simulator's airframe, flown by u as gateway and firmware fly it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.offline import SimPlant
from services.sim.dynamics import SimAirframe
from shared.ardrone import float_to_int32, int32_to_float
from shared.fleet import SimDynamicsConfig

QUIET = SimDynamicsConfig(velocity_noise_m_s=0.0, drift_bias_m_s=0.0)


def plant(yaw: float = 0.0, params: SimDynamicsConfig = QUIET, seed: int = 0) -> SimPlant:
    return SimPlant((1.0, 2.0, 1.0), yaw, params, np.random.default_rng(seed))


def test_it_is_the_simulators_airframe_airborne_and_at_rest() -> None:
    p = plant(yaw=0.4)
    assert isinstance(p.airframe, SimAirframe)
    assert p.state.position == (1.0, 2.0, 1.0) and p.state.velocity == (0.0, 0.0, 0.0)
    assert p.state.yaw == pytest.approx(0.4) and p.hovering
    p.step(2.0)  # hovering: it stays put (no drift, no noise)
    assert p.state.position == pytest.approx((1.0, 2.0, 1.0), abs=1e-9)


@pytest.mark.parametrize("yaw_deg", [0.0, 120.0, -60.0])
def test_flu_u_moves_forward_left_up_and_turns_ccw(yaw_deg: float) -> None:
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    for u, direction in (((0.5, 0, 0, 0), (c, s)), ((0, 0.5, 0, 0), (-s, c))):
        p = plant(yaw)
        p.send("move", u)
        p.step(2.0)
        vx, vy, _ = p.state.velocity
        assert math.hypot(vx, vy) > 0.5
        assert vx * direction[0] + vy * direction[1] == pytest.approx(math.hypot(vx, vy))
    p = plant(yaw)
    p.send("move", (0.0, 0.0, 0.5, 0.5))
    p.step(3.0)
    assert p.state.velocity[2] > 0.3 and p.state.yaw_rate == pytest.approx(math.radians(50))


def test_dead_time_then_hover_brakes() -> None:
    p = plant()
    p.send("move", (1.0, 0.0, 0.0, 0.0))
    p.step(0.095)
    assert p.state.pitch == 0.0  # the command is still in the dead time
    p.step(1.0)
    assert p.state.pitch > 0.15 and not p.hovering
    p.send("hover")
    assert p.hovering
    p.step(3.0)
    assert abs(p.state.velocity[0]) < 0.01


def test_values_are_the_float32_the_wire_carries() -> None:
    p = plant()
    p.send("move", (0.1, 0.0, 0.0, 0.0))
    wire = int32_to_float(float_to_int32(-0.1))
    assert p._setpoint.pitch == wire and wire != -0.1


def test_an_all_zero_u_hovers_like_the_gateway() -> None:
    p = plant()
    p.send("move", (0.0, 0.0, 0.0, 0.0))
    assert p.hovering


def test_move_bias_is_a_world_acceleration_while_moving_only() -> None:
    p = SimPlant((0, 0, 1), 0.0, QUIET, np.random.default_rng(0), move_bias_mps2=(0.1, 0.0))
    p.step(1.0)
    assert p.state.velocity[0] == 0.0  # hovering: no bias
    p.send("move", (0.0, 0.0, 0.0, 1e-6))  # a move that does not tilt
    p.step(1.0)
    assert p.state.velocity[0] > 0.05


def test_seeded_and_repeatable() -> None:
    def fly(seed: int) -> tuple[float, ...]:
        p = plant(params=SimDynamicsConfig(), seed=seed)
        p.step(4.0)
        return p.state.position

    assert fly(3) == fly(3)
    assert fly(3) != fly(4)


def test_refuses_other_modes() -> None:
    with pytest.raises(ValueError):
        plant().send("takeoff")
