"""One ``wingman gateway`` process holding two drones: each drone keeps its own link,
commands, telemetry and liveliness token, and a bad drone id is refused up front."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from shared.ardrone import CtrlState, DroneState, NavdataDemo, Pcmd, make_ctrl_state
from shared.bus import Bus
from shared.models import FlightCommand, Telemetry
from tests.support.ardrone import FakeDrone, write_fleet
from tests.support.procs import env_for_child, running, wait_for, wingman_command

pytestmark = pytest.mark.integration

FLYING = DroneState.NAVDATA_DEMO | DroneState.FLY


@pytest.fixture
def fakes(tmp_path: Path, zenoh_router: str) -> Iterator[tuple[Path, list[FakeDrone]]]:
    path, fleet = write_fleet(tmp_path, drones=2, zenoh_connect=zenoh_router)
    drones = [FakeDrone(d.address) for d in fleet.drones]
    try:
        yield path, drones
    finally:
        for drone in drones:
            drone.close()


def test_two_drones_in_one_process_fly_independently(
    fakes: tuple[Path, list[FakeDrone]], tmp_path: Path, bus: Bus
) -> None:
    fleet_file, (one, two) = fakes
    seen: dict[str, list[Telemetry]] = {"d1": [], "d2": []}
    bus.subscribe(bus.keys.telemetry("*"), Telemetry, lambda t: seen[t.drone].append(t))
    argv = wingman_command("gateway", "--config", str(fleet_file), "--drone", "d1,d2")
    with running(argv, log=tmp_path / "gateway.log") as proc:
        for fake, battery in ((one, 61), (two, 72)):
            wait_for(lambda f=fake: f.starts, timeout=20, what="a start packet")  # type: ignore[misc]  # mypy: a lambda with a default
            fake.demo = NavdataDemo(
                ctrl_state=make_ctrl_state(CtrlState.HOVERING), vbat_flying_percentage=battery
            )
            fake.state, fake.streaming = FLYING, True
        for drone, battery in (("d1", 61), ("d2", 72)):
            wait_for(
                lambda d=drone, b=battery: [  # type: ignore[misc]  # mypy: a lambda with a default
                    t for t in seen[d] if t.link == "ok" and t.battery_pct == b
                ],
                timeout=20,
                what=f"{drone}'s own telemetry",
            )

        def two_tokens() -> list[str]:
            tokens = bus.alive_now(bus.keys.alive("gateway", "*"))
            return tokens if len(tokens) == 2 else []

        tokens = wait_for(two_tokens, what="two liveliness tokens")
        assert [t.rsplit("/", 1)[-1] for t in tokens] == ["d1", "d2"]
        # A move command to d2 reaches d2 only; d1 keeps hovering.
        pub = bus.publisher(bus.keys.command("d2"), block=True)
        since = time.monotonic()

        def moving() -> bool:
            pub.put(
                FlightCommand(
                    drone="d2", seq=int(time.monotonic_ns() // 1000), stamp_ns=time.time_ns(),
                    mode="move", u=(0.5, 0.0, 0.0, 0.0), source="t",
                )
            )  # fmt: skip
            return any(
                isinstance(c, Pcmd) and c.progressive and c.pitch < 0
                for _, _, c in two.commands(since)
            )

        wait_for(moving, timeout=10, interval=0.05, what="d2 flies the move")
        ones = [c for _, _, c in one.commands(since) if isinstance(c, Pcmd)]
        assert ones and not any(c.progressive for c in ones)
        assert proc.poll() is None


def test_an_unknown_drone_is_refused_with_its_name(tmp_path: Path) -> None:
    path, _ = write_fleet(tmp_path, drones=1)
    done = subprocess.run(
        wingman_command("gateway", "--config", str(path), "--drone", "d1", "--drone", "d9"),
        env=env_for_child(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "no drone 'd9'" in done.stderr
