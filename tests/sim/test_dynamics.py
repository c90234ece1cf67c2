"""The airframe model, stepped by hand: signs, time constants, hover, repeatability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim.dynamics import OFF, Setpoint, SimAirframe, quaternion_from_euler
from shared.fleet import SimDynamicsConfig

DT = 0.005
HOVER = Setpoint(motors=True)


def quiet(**changes: float) -> SimDynamicsConfig:
    """Default parameters without noise or drift, so that tests see the bare model."""
    return SimDynamicsConfig(**{"velocity_noise_m_s": 0.0, "drift_bias_m_s": 0.0, **changes})


def airborne(
    params: SimDynamicsConfig | None = None, yaw: float = 0.0, seed: int = 0
) -> SimAirframe:
    """An airframe hovering at 1 m, the hover setpoint already through the dead time."""
    air = SimAirframe(params or quiet(), np.random.default_rng(seed), (0.0, 0.0, 0.0), yaw)
    air.state.position = (0.0, 0.0, 1.0)
    while air.applied != HOVER:
        air.step(DT, HOVER)
        air.state.position, air.state.velocity = (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    return air


def run(air: SimAirframe, setpoint: Setpoint, seconds: float) -> None:
    for _ in range(round(seconds / DT)):
        air.step(DT, setpoint)


def fly(roll: float = 0.0, pitch: float = 0.0, gaz: float = 0.0, yaw: float = 0.0) -> Setpoint:
    return Setpoint(True, True, roll, pitch, gaz, yaw)


def test_landed_with_motors_off_nothing_moves() -> None:
    air = SimAirframe(SimDynamicsConfig(), np.random.default_rng(1), (1.0, 2.0, 0.0), 0.3)
    run(air, OFF, 2.0)
    assert air.state.position == (1.0, 2.0, 0.0)
    assert air.state.velocity == (0.0, 0.0, 0.0)
    assert air.on_ground and air.state.yaw == pytest.approx(0.3)


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, -135.0, 30.0])
def test_pitch_down_flies_forward_along_the_heading(yaw_deg: float) -> None:
    yaw = math.radians(yaw_deg)
    air = airborne(yaw=yaw)
    run(air, fly(pitch=-0.5), 2.0)  # nose down (AR.Drone pitch < 0)
    vx, vy, _ = air.state.velocity
    assert math.hypot(vx, vy) > 0.5
    assert math.atan2(vy, vx) == pytest.approx(yaw, abs=1e-6)
    forward, left, _ = air.body_velocity()
    assert forward > 0.5 and abs(left) < 1e-9
    assert air.state.pitch > 0  # FLU: nose down


def test_roll_right_moves_right_and_pitch_up_moves_back() -> None:
    air = airborne(yaw=0.7)
    run(air, fly(roll=0.5), 2.0)
    forward, left, _ = air.body_velocity()
    assert left < -0.5 and abs(forward) < 1e-9
    assert air.state.roll > 0  # right side down lifts the left side
    air = airborne(yaw=-2.0)
    run(air, fly(pitch=0.5), 2.0)
    forward, left, _ = air.body_velocity()
    assert forward < -0.5 and abs(left) < 1e-9


def test_positive_yaw_turns_clockwise_at_the_configured_rate() -> None:
    air = airborne(yaw=0.0)
    run(air, fly(yaw=1.0), 1.0)
    assert air.state.yaw_rate == pytest.approx(-math.radians(100.0), rel=1e-3)
    start = air.state.yaw
    run(air, fly(yaw=1.0), 0.5)
    turned = math.remainder(air.state.yaw - start, math.tau)
    assert turned == pytest.approx(-math.radians(50.0), rel=1e-3)  # clockwise: yaw falls


def test_gaz_climbs_at_vz_max_with_its_lag() -> None:
    air = airborne()
    run(air, fly(gaz=1.0), 0.7 + 0.1)  # one time constant after the dead time
    assert air.state.velocity[2] == pytest.approx(0.7 * (1 - math.exp(-1)), rel=0.02)
    run(air, fly(gaz=1.0), 5.0)
    assert air.state.velocity[2] == pytest.approx(0.7, rel=1e-3)
    run(air, fly(gaz=-1.0), 6.0)
    assert air.state.velocity[2] == pytest.approx(-0.7, rel=1e-2) or air.on_ground


def test_dead_time_then_first_order_tilt() -> None:
    air = airborne()
    run(air, fly(roll=1.0), 0.095)
    assert air.state.roll == 0.0  # nothing before the 100 ms dead time
    run(air, fly(roll=1.0), 0.005 + 0.14)  # dead time + one tilt time constant
    assert air.state.roll == pytest.approx(0.21 * (1 - math.exp(-1)), rel=0.05)
    run(air, fly(roll=1.0), 2.0)
    assert air.state.roll == pytest.approx(0.21, rel=1e-4)


def test_terminal_speed_is_g_tan_tilt_times_drag() -> None:
    air = airborne()
    run(air, fly(pitch=-1.0), 15.0)
    forward, _, _ = air.body_velocity()
    assert forward == pytest.approx(9.81 * math.tan(0.21) * 1.72, rel=0.01)


def test_hover_brakes_to_the_drift_bias() -> None:
    air = airborne(SimDynamicsConfig(velocity_noise_m_s=0.0), seed=3)
    run(air, fly(pitch=-1.0), 3.0)
    assert math.hypot(*air.state.velocity[:2]) > 1.5
    run(air, HOVER, 4.0)
    vx, vy, _ = air.state.velocity
    assert abs(vx - air.drift[0]) < 0.05 and abs(vy - air.drift[1]) < 0.05
    assert max(map(abs, air.drift)) <= 0.03


def test_drift_is_redrawn_every_period_and_noise_stays_small() -> None:
    air = airborne(SimDynamicsConfig(), seed=11)
    drifts = set()
    speeds = []
    for _ in range(4):
        run(air, HOVER, 5.0)
        drifts.add(air.drift)
        speeds.append(math.hypot(*air.state.velocity[:2]))
    assert len(drifts) == 4
    assert all(abs(d) <= 0.03 for pair in drifts for d in pair)
    assert max(speeds) < 0.15


def test_a_seed_makes_runs_repeatable() -> None:
    def trajectory(seed: int) -> list[tuple[float, float, float]]:
        air = airborne(SimDynamicsConfig(), seed=seed)
        out = []
        for setpoint in (fly(roll=0.3, yaw=0.2), HOVER, fly(pitch=-0.4, gaz=0.2)):
            run(air, setpoint, 3.0)
            out.append(air.state.position)
        return out

    assert trajectory(5) == trajectory(5)
    assert trajectory(5) != trajectory(6)


def test_motors_cut_in_the_air_it_falls_to_its_floor() -> None:
    air = airborne()
    run(air, fly(pitch=-1.0), 2.0)
    run(air, OFF, 0.1)  # dead time
    run(air, OFF, 0.3)
    assert air.state.velocity[2] < -2.0  # free fall
    run(air, OFF, 1.0)
    assert air.on_ground
    assert air.state.velocity == (0.0, 0.0, 0.0)


def test_climb_setpoint_lifts_off_and_sinks_back() -> None:
    air = SimAirframe(quiet(), np.random.default_rng(0), (0.0, 0.0, 0.5), 0.0)
    run(air, Setpoint(motors=True, climb_m_s=0.5), 2.1)
    assert air.altitude == pytest.approx(0.9, abs=0.1)
    assert air.ground_z == 0.5
    run(air, Setpoint(motors=True, climb_m_s=-0.5), 4.0)
    assert air.on_ground and air.state.position[2] == 0.5


def test_quaternion_matches_yaw_and_tilt_conventions() -> None:
    x, y, z, w = quaternion_from_euler(0.0, 0.0, math.pi / 2)
    assert (x, y, z, w) == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))
    # Pitch > 0 (FLU) turns the nose (body +x) downward: its world z component < 0.
    x, y, z, w = quaternion_from_euler(0.0, 0.3, 0.0)
    nose_z = 2 * (x * z - w * y)
    assert nose_z == pytest.approx(-math.sin(0.3))
    # Roll > 0 lifts the left side (body +y gets a positive world z).
    x, y, z, w = quaternion_from_euler(0.3, 0.0, 0.0)
    left_z = 2 * (y * z + w * x)
    assert left_z == pytest.approx(math.sin(0.3))


def test_bad_dt_is_refused() -> None:
    air = airborne()
    for dt in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(ValueError):
            air.step(dt, HOVER)
