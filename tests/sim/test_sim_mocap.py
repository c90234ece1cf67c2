"""``wingman sim`` seen through motion capture: its NatNet server read by ``wingman mocap``.

The whole simulated loop as the lab runs it: a gateway flies a simulated drone
over UDP, the arena serves every body over NatNet, ``wingman mocap`` reads it
through libmotioncapture and publishes ``BodyPose``; the pointer follows a
``--pointer`` script, and a ``PointerSet`` moves it live.
"""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import pytest

from shared.bus import Bus
from shared.models import BodyPose, FlightCommand, Telemetry
from shared.models.pointer import PointerSet
from tests.support.ardrone import write_fleet
from tests.support.procs import running, wait_for, wingman_command

pytestmark = pytest.mark.integration


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_mocap_sees_the_simulated_drone_fly_and_the_pointer_move(
    tmp_path: Path, zenoh_router: str, bus: Bus
) -> None:
    command_port = free_udp_port()
    mocap = {
        "source": "optitrack",
        "host": "127.0.0.1",
        "options": {"port_command": command_port},
        "rate_hz": 120,
    }
    path, _ = write_fleet(
        tmp_path, yaws_deg=[45.0], zenoh_connect=zenoh_router, extra={"mocap": mocap}
    )
    poses: dict[str, list[BodyPose]] = {}
    bus.subscribe(
        bus.keys.body_pose("*"), BodyPose, lambda p: poses.setdefault(p.body, []).append(p)
    )
    telemetry: list[Telemetry] = []
    bus.subscribe(bus.keys.telemetry("d1"), Telemetry, telemetry.append)

    def latest(body: str) -> BodyPose | None:
        got = poses.get(body)
        return got[-1] if got and got[-1].tracked else None

    sim = wingman_command(
        "sim", "--config", str(path), "--natnet-data-port", str(free_udp_port()),
        "--pointer", "line:dir=x,length=1,speed=0.5", "--live",
    )  # fmt: skip
    with (
        running(sim, log=tmp_path / "sim.log"),
        running(wingman_command("mocap", "--config", str(path)), log=tmp_path / "mocap.log"),
        running(
            wingman_command(
                "gateway", "--config", str(path), "--drone", "d1", "--at-bind", "127.0.0.1:0"
            ),
            log=tmp_path / "gw.log",
        ),
    ):
        try:
            landed = wait_for(lambda: latest("d1"), timeout=30, what="a mocap pose of d1")
        except AssertionError:
            raise AssertionError((tmp_path / "mocap.log").read_text()[-3000:]) from None
        assert landed.position == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
        assert landed.yaw == pytest.approx(math.radians(45), abs=1e-3)
        # The scripted pointer moves back and forth along world x from its start.
        moving = wait_for(
            lambda: p if (p := latest("pointer")) and p.position[0] > -0.6 else None,
            what="pointer moving",
        )
        assert -1.0 <= moving.position[0] <= 0.0 and moving.position[1:] == pytest.approx((0, 1))
        # Fly: the take-off is seen by mocap.
        wait_for(lambda: telemetry and telemetry[-1].config == "ok", timeout=20, what="configured")
        pub = bus.publisher(bus.keys.command("d1"), block=True)
        pub.put(
            FlightCommand(drone="d1", seq=1, stamp_ns=time.time_ns(), mode="takeoff", source="t")
        )
        flying = wait_for(
            lambda: p if (p := latest("d1")) and p.position[2] > 0.9 else None,
            timeout=15,
            what="airborne",
        )
        assert flying.position[2] < 1.15
        # A live PointerSet parks the pointer.
        bus.put(bus.keys.sim_pointer_set(), PointerSet(position=(2.0, -1.0, 1.5), yaw=0.5))
        parked = wait_for(
            lambda: p if (p := latest("pointer")) and abs(p.position[0] - 2.0) < 1e-3 else None,
            what="the pointer parked",
        )
        assert parked.position == pytest.approx((2.0, -1.0, 1.5), abs=1e-3)
        assert parked.yaw == pytest.approx(0.5, abs=1e-3)
