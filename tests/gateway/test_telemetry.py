"""Navdata -> Telemetry: units, signs, and agreement with the simulator's truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.gateway.telemetry import lost_telemetry, telemetry_from_navdata
from services.sim.drone import Phase, SimDrone
from shared.ardrone import (
    CtrlState,
    DroneState,
    Navdata,
    NavdataDemo,
    decode_navdata,
    encode_navdata,
    make_ctrl_state,
)
from shared.fleet import DroneConfig, SimDroneConfig


def test_units_and_signs_of_a_demo_packet() -> None:
    demo = NavdataDemo(
        ctrl_state=make_ctrl_state(CtrlState.FLYING),
        vbat_flying_percentage=87,
        theta=10_000.0,  # 10 deg nose up
        phi=-5_000.0,  # 5 deg left side down
        psi=90_000.0,  # 90 deg clockwise
        altitude=1234,
        vx=500.0,
        vy=250.0,  # to the right
        vz=-100.0,  # upward
    )
    state = DroneState.FLY | DroneState.VBAT_LOW | DroneState.COM_WATCHDOG | DroneState.NAVDATA_DEMO
    t = telemetry_from_navdata("d1", Navdata(state, 42, demo=demo), 7)
    assert t.link == "ok" and t.stamp_ns == 7 and t.navdata_seq == 42
    assert t.flying and t.low_battery and t.com_watchdog and not t.emergency
    assert t.ctrl_state == 3 << 16 and t.battery_pct == 87
    assert t.altitude_m == pytest.approx(1.234)
    assert t.pitch == pytest.approx(-math.radians(10))  # FLU: nose up is negative
    assert t.roll == pytest.approx(-math.radians(5))
    assert t.yaw == pytest.approx(-math.pi / 2)  # clockwise 90 deg = yaw -90 deg
    assert t.velocity_body == pytest.approx((0.5, -0.25, 0.1))


@pytest.mark.parametrize(("vz_mm_s", "up_m_s"), [(-300.0, 0.3), (450.0, -0.45), (0.0, 0.0)])
def test_navdata_vz_is_down_positive_and_telemetry_up_positive(
    vz_mm_s: float, up_m_s: float
) -> None:
    """The drone's z is down (ardrone_autonomy's odometry: linear.z = -vz / 1000)."""
    navdata = Navdata(DroneState.NAVDATA_DEMO, 1, demo=NavdataDemo(vz=vz_mm_s))
    assert telemetry_from_navdata("d1", navdata, 1).velocity_body[2] == pytest.approx(up_m_s)


def test_bootstrap_packet_gives_state_bits_only() -> None:
    t = telemetry_from_navdata("d2", Navdata(DroneState.EMERGENCY, 1), 5)
    assert t.emergency and t.altitude_m == 0.0 and t.ctrl_state == 0


def test_non_finite_demo_values_are_refused() -> None:
    bad = Navdata(DroneState(0), 1, demo=NavdataDemo(theta=math.nan))
    with pytest.raises(ValueError):
        telemetry_from_navdata("d1", bad, 1)


def test_yaw_is_wrapped_and_lost_has_defaults() -> None:
    t = telemetry_from_navdata("d1", Navdata(DroneState(0), 1, demo=NavdataDemo(psi=-180_000.0)), 1)
    assert -math.pi <= t.yaw <= math.pi and abs(t.yaw) == pytest.approx(math.pi)
    lost = lost_telemetry("d1", 9)
    assert lost.link == "lost" and not lost.flying and lost.stamp_ns == 9


@pytest.mark.parametrize("yaw_deg", [0.0, 75.0, -150.0])
def test_telemetry_of_simulated_navdata_equals_the_simulated_truth(yaw_deg: float) -> None:
    """The simulator's sign conventions and the gateway's are each other's inverse."""
    config = DroneConfig.model_validate(
        {"id": "d1", "address": "127.0.0.1", "start": {"position": [0, 0, 0], "yaw_deg": yaw_deg}}
    )
    drone = SimDrone(config, SimDroneConfig(), np.random.default_rng(0))
    drone.demo = True
    drone.phase = Phase.FLYING
    st = drone.airframe.state
    st.position = (1.0, 2.0, 1.3)
    st.velocity = (0.4, -0.7, 0.2)
    st.roll, st.pitch = 0.12, -0.08
    packet = decode_navdata(encode_navdata(drone.navdata()))
    t = telemetry_from_navdata("d1", packet, 1)
    assert t.roll == pytest.approx(0.12, abs=1e-6)
    assert t.pitch == pytest.approx(-0.08, abs=1e-6)
    assert t.yaw == pytest.approx(math.radians(yaw_deg), abs=1e-6)
    assert t.altitude_m == pytest.approx(1.3)
    assert t.velocity_body == pytest.approx(drone.airframe.body_velocity(), abs=1e-5)
    c, s = math.cos(st.yaw), math.sin(st.yaw)
    fwd, left, up = t.velocity_body
    assert (c * fwd - s * left, s * fwd + c * left, up) == pytest.approx(st.velocity, abs=1e-5)
    assert t.flying and (t.ctrl_state >> 16) == CtrlState.HOVERING
