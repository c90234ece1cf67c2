"""The configuration sequence with a hand-driven clock: order, ACKs, retries, failure."""

from __future__ import annotations

import math

import pytest

from services.gateway.configuration import (
    WINGMAN_IDS,
    DroneConfiguration,
    drone_settings,
    multiconfig_id,
)
from shared.airframe import Airframe
from shared.ardrone import Config, Ctrl, DroneState
from shared.fleet import FlightLimits

IDLE = DroneState.NAVDATA_DEMO
ACKED = DroneState.NAVDATA_DEMO | DroneState.COMMAND
NAVDATA_DEMO = Config("general:navdata_demo", "TRUE")


def test_ids_are_eight_hex_digits_and_stable() -> None:
    for ident in (WINGMAN_IDS.session_id, WINGMAN_IDS.user_id, WINGMAN_IDS.application_id):
        assert len(ident) == 8 and int(ident, 16) >= 0
    assert multiconfig_id("wingman") == WINGMAN_IDS.application_id
    assert len({WINGMAN_IDS.session_id, WINGMAN_IDS.user_id, WINGMAN_IDS.application_id}) == 3


def test_settings_are_the_limits_in_the_drones_units() -> None:
    limits = FlightLimits(altitude_max_m=2.5, outdoor=True, hull="outdoor")
    airframe = Airframe(euler_angle_max_rad=0.25, vz_max_m_s=1.0, yaw_rate_max_deg_s=120.0)
    settings = {c.key: c.value for c in drone_settings(limits, airframe)}
    assert settings == {
        "general:navdata_demo": "TRUE",
        "control:altitude_max": "2500",
        "control:euler_angle_max": "0.25",
        "control:control_vz_max": "1000.0",
        "control:control_yaw": repr(round(math.radians(120.0), 6)),
        "control:outdoor": "TRUE",
        "control:flight_without_shell": "TRUE",
    }
    assert next(c.key for c in drone_settings(FlightLimits(), Airframe())) == "general:navdata_demo"


def test_each_key_behind_config_ids_and_the_next_only_once_the_ack_is_cleared() -> None:
    conf = DroneConfiguration([NAVDATA_DEMO])
    ids = WINGMAN_IDS
    assert conf.on_navdata(IDLE, 0.0) == [ids, Config("custom:session_id", ids.session_id)]
    assert conf.on_navdata(IDLE, 0.1) == []  # not yet acknowledged, not yet retried
    assert conf.on_navdata(ACKED, 0.2) == [Ctrl(5, 0)]
    assert conf.on_navdata(ACKED, 0.25) == []  # CTRL 5 not yet seen by the drone
    assert conf.on_navdata(IDLE, 0.3) == [ids, Config("custom:profile_id", ids.user_id)]
    assert conf.on_navdata(ACKED, 0.4) == [Ctrl(5, 0)]
    assert conf.on_navdata(IDLE, 0.5) == [ids, Config("custom:application_id", ids.application_id)]
    assert conf.on_navdata(ACKED, 0.6) == [Ctrl(5, 0)]
    assert conf.on_navdata(IDLE, 0.7) == [ids, NAVDATA_DEMO]
    assert conf.state == "pending" and conf.key == "general:navdata_demo"
    assert conf.on_navdata(ACKED, 0.8) == [Ctrl(5, 0)]
    assert conf.on_navdata(IDLE, 0.9) == []
    assert conf.state == "ok" and conf.done and conf.key is None
    # Done: another client's ACK is still cleared.
    assert conf.on_navdata(ACKED, 1.0) == [Ctrl(5, 0)]


def test_an_ack_already_set_is_cleared_before_the_first_key() -> None:
    conf = DroneConfiguration([NAVDATA_DEMO])
    assert conf.on_navdata(ACKED, 0.0) == [Ctrl(5, 0)]
    assert conf.on_navdata(ACKED, 0.1) == []
    assert conf.on_navdata(ACKED, 0.6) == [Ctrl(5, 0)]  # retried
    assert conf.on_navdata(IDLE, 0.7)[1] == Config("custom:session_id", WINGMAN_IDS.session_id)


def test_unacknowledged_key_is_retried_then_failed_and_a_late_ack_still_ends_ok() -> None:
    conf = DroneConfiguration([NAVDATA_DEMO], retry_s=0.5, max_tries=3)
    sent = []
    t = 0.0
    while t < 3.0:
        sent += [(t, c) for c in conf.on_navdata(IDLE, t) if isinstance(c, Config)]
        t = round(t + 0.1, 1)
    times = [t for t, _ in sent]
    assert times[:3] == pytest.approx([0.0, 0.5, 1.0])
    assert conf.state == "failed" and conf.key == "custom:session_id" and conf.failures == 1
    assert len(sent) >= 5  # it goes on trying
    assert conf.on_navdata(ACKED, 3.0) == [Ctrl(5, 0)]
    for step in range(3):
        conf.on_navdata(IDLE, 3.1 + step * 0.2)
        conf.on_navdata(ACKED, 3.2 + step * 0.2)
    conf.on_navdata(IDLE, 4.0)
    assert conf.state == "ok"


def test_restart_begins_again_from_the_ids() -> None:
    conf = DroneConfiguration([NAVDATA_DEMO])
    for step in range(4):
        conf.on_navdata(IDLE, step * 0.2)
        conf.on_navdata(ACKED, step * 0.2 + 0.1)
    conf.on_navdata(IDLE, 1.0)
    assert conf.state == "ok"
    conf.restart()
    assert conf.state == "pending" and conf.key == "custom:session_id"
    assert conf.on_navdata(IDLE, 2.0)[1].key == "custom:session_id"
