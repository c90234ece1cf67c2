"""``wingman gateway`` configures the drone on link-up, whatever state the drone is in.

A fake drone on real UDP (tests/support/ardrone.py) in each of four states: just
booted (bootstrap packets), already sending demo packets, left in full-navdata
mode by another client, and one that never acknowledges. The gateway is a real
subprocess on a real Zenoh router, its fleet file with per-drone flight limits.
"""

from __future__ import annotations

import itertools
import math
import struct
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from services.gateway.configuration import WINGMAN_IDS
from shared.ardrone import (
    Config,
    ConfigIds,
    Ctrl,
    CtrlState,
    DroneState,
    NavdataDemo,
    NavdataTag,
    Ref,
    make_ctrl_state,
)
from shared.bus import Bus
from shared.host import loopback_block
from shared.models import FlightCommand, Telemetry
from tests.support.ardrone import FakeDrone, write_fleet
from tests.support.procs import running, wait_for, wingman_command

pytestmark = pytest.mark.integration

DEMO = NavdataDemo(ctrl_state=make_ctrl_state(CtrlState.LANDED), vbat_flying_percentage=77)
LIMITS = {
    "altitude_max_m": 2.0,
    "euler_angle_max_deg": 10.0,
    "vz_max_m_s": 0.8,
    "yaw_rate_max_deg_s": 90.0,
    "hull": "outdoor",
}
EXPECTED = [
    ("custom:session_id", WINGMAN_IDS.session_id),
    ("custom:profile_id", WINGMAN_IDS.user_id),
    ("custom:application_id", WINGMAN_IDS.application_id),
    ("general:navdata_demo", "TRUE"),
    ("control:altitude_max", "2000"),
    ("control:euler_angle_max", repr(round(math.radians(10.0), 6))),
    ("control:control_vz_max", "800.0"),
    ("control:control_yaw", repr(round(math.radians(90.0), 6))),
    ("control:outdoor", "FALSE"),
    ("control:flight_without_shell", "TRUE"),
]
#: Full-navdata mode: the demo option and more (time, euler angles), at 200 Hz.
FULL_OPTIONS = [
    (int(NavdataTag.TIME), struct.pack("<I", 12345)),
    (int(NavdataTag.EULER_ANGLES), struct.pack("<ff", 0.0, 0.0)),
]


@pytest.fixture
def fake() -> Iterator[FakeDrone]:
    (address,) = loopback_block(1)
    drone = FakeDrone(address)
    try:
        yield drone
    finally:
        drone.close()


@pytest.fixture
def telemetry(fake: FakeDrone, zenoh_router: str, tmp_path: Path, bus: Bus) -> Iterator[list]:
    """The gateway running against ``fake``; every Telemetry it publishes."""
    got: list[Telemetry] = []
    bus.subscribe(bus.keys.telemetry("d1"), Telemetry, got.append)
    path, _ = write_fleet(tmp_path, zenoh_connect=zenoh_router, drone_extra={"limits": LIMITS})
    log = tmp_path / "gateway.log"
    argv = wingman_command(
        "gateway", "--config", str(path), "--drone", "d1", "--address", fake.address,
        "--at-bind", "127.0.0.1:0",
    )  # fmt: skip
    with running(argv, log=log) as proc:
        yield got
        assert proc.poll() is None, log.read_text()


def configs(fake: FakeDrone) -> list[Config]:
    return [c for _, _, c in fake.commands() if isinstance(c, Config)]


def check_sequence(fake: FakeDrone) -> None:
    """Each key once, in order, right behind CONFIG_IDS, and the next only after CTRL 5."""
    commands = [c for _, _, c in fake.commands() if isinstance(c, Config | ConfigIds | Ctrl)]
    assert [(c.key, c.value) for c in configs(fake)] == EXPECTED
    for i, command in enumerate(commands):
        if isinstance(command, Config):
            assert commands[i - 1] == WINGMAN_IDS
    at = [i for i, c in enumerate(commands) if isinstance(c, Config)]
    for a, b in itertools.pairwise(at):
        assert Ctrl(5, 0) in commands[a:b]


_SEQ = itertools.count(1)


def take_off(bus: Bus) -> float:
    sent = time.monotonic()
    command = FlightCommand(
        drone="d1", seq=next(_SEQ), stamp_ns=time.time_ns(), mode="takeoff", source="t"
    )
    bus.put(bus.keys.command("d1"), command)
    return sent


def takeoff_refs(fake: FakeDrone, since: float) -> list[Ref]:
    return [c for t, _, c in fake.commands(since) if isinstance(c, Ref) and c.takeoff]


def configured(telemetry: list[Telemetry]) -> Telemetry:
    return wait_for(
        lambda: next((t for t in reversed(telemetry) if t.config == "ok"), None),
        timeout=20,
        what="telemetry config ok",
    )


def test_a_drone_in_bootstrap_mode_is_configured_then_flies(
    fake: FakeDrone, telemetry: list[Telemetry], bus: Bus
) -> None:
    fake.state, fake.demo, fake.streaming = DroneState.NAVDATA_BOOTSTRAP, None, True
    pending = wait_for(lambda: [t for t in telemetry if t.link == "ok"], timeout=20)[0]
    assert pending.config == "pending" and pending.config_key is not None
    fake.demo = DEMO  # what the drone sends once it follows navdata_demo
    ok = configured(telemetry)
    assert ok.battery_pct == 77
    check_sequence(fake)
    since = take_off(bus)
    wait_for(lambda: takeoff_refs(fake, since), what="REF takeoff once configured")


def test_a_drone_already_sending_demo_packets_is_configured_all_the_same(
    fake: FakeDrone, telemetry: list[Telemetry]
) -> None:
    fake.state, fake.demo, fake.streaming = DroneState.NAVDATA_DEMO, DEMO, True
    configured(telemetry)
    check_sequence(fake)


def test_a_drone_in_full_navdata_mode_is_switched_to_demo(
    fake: FakeDrone, telemetry: list[Telemetry]
) -> None:
    fake.state, fake.demo, fake.options = DroneState(0), DEMO, FULL_OPTIONS
    fake.rate_hz, fake.streaming = 200.0, True
    full = wait_for(lambda: [t for t in telemetry if t.link == "ok"], timeout=20)[0]
    assert full.battery_pct == 77  # the demo option of a full packet is read
    configured(telemetry)
    check_sequence(fake)
    assert fake.navdata_demo  # the drone was told, and now sends demo packets


def test_a_drone_that_never_acknowledges_is_reported_and_refuses_take_off(
    fake: FakeDrone, telemetry: list[Telemetry], bus: Bus
) -> None:
    fake.acknowledges = False
    fake.state, fake.demo, fake.streaming = DroneState.NAVDATA_DEMO, DEMO, True
    failed = wait_for(
        lambda: next((t for t in reversed(telemetry) if t.config == "failed"), None),
        timeout=20,
        what="telemetry config failed",
    )
    assert failed.config_key == "custom:session_id" and failed.link == "ok"
    tries = [c for c in configs(fake) if c.key == "custom:session_id"]
    assert len(tries) >= 5 and {c.key for c in configs(fake)} == {"custom:session_id"}
    since = take_off(bus)
    wait_for(lambda: len([c for t, _, c in fake.commands(since) if isinstance(c, Ref)]) > 20)
    assert takeoff_refs(fake, since) == []
    # A late acknowledgement still ends the configuration, and take-off is allowed.
    fake.acknowledges = True
    configured(telemetry)
    since = take_off(bus)
    wait_for(lambda: takeoff_refs(fake, since), what="REF takeoff once configured")


def test_the_simulated_drone_ends_with_the_limits_the_controller_assumes(
    zenoh_router: str, tmp_path: Path, bus: Bus
) -> None:
    from services.sim.arena import Arena

    got: list[Telemetry] = []
    bus.subscribe(bus.keys.telemetry("d1"), Telemetry, got.append)
    path, fleet = write_fleet(tmp_path, zenoh_connect=zenoh_router, drone_extra={"limits": LIMITS})
    argv = wingman_command(
        "gateway", "--config", str(path), "--drone", "d1", "--at-bind", "127.0.0.1:0"
    )  # fmt: skip
    with Arena(fleet) as arena, running(argv, log=tmp_path / "gateway.log"):
        arena.start()
        configured(got)
        drone = arena.drone("d1")
        assert [(k, drone.settings[k]) for k, _ in EXPECTED] == EXPECTED
        assert drone.demo and not drone.full_navdata and drone.altitude_max_m == 2.0
        expected = fleet.airframe("d1")
        assert expected.euler_angle_max_rad == pytest.approx(math.radians(10.0))
        assert drone.airframe.params.euler_angle_max_rad == pytest.approx(
            expected.euler_angle_max_rad, abs=1e-6
        )
        assert drone.airframe.params.vz_max_m_s == pytest.approx(expected.vz_max_m_s)
        assert drone.airframe.params.yaw_rate_max_deg_s == pytest.approx(
            expected.yaw_rate_max_deg_s, abs=1e-3
        )
