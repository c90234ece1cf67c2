"""The scripting facade against a real ``wingman api`` and a real router."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.client.swarm import Swarm
from shared.bus import Bus, ZenohOptions
from shared.models import FlightCommand, FormationAssignment, FormationSpec, FormationStatus
from tests.support.api import TOKEN, api_process, gateways_alive, write_fleet
from tests.support.procs import wait_for

pytestmark = pytest.mark.integration


def test_group_and_single_calls_share_names(tmp_path: Path, zenoh_router: str) -> None:
    fleet_file = write_fleet(
        tmp_path / "fleet.yaml", drones=3, connect=zenoh_router, db_path=tmp_path / "api.db"
    )
    commands: list[FlightCommand] = []
    assignments: list[FormationAssignment] = []
    with Bus(ZenohOptions(connect=(zenoh_router,))) as bus:
        bus.subscribe(bus.keys.command("*"), FlightCommand, commands.append)
        bus.subscribe(bus.keys.formation("*"), FormationAssignment, assignments.append)
        with (
            api_process(tmp_path, fleet_file) as api,
            gateways_alive(zenoh_router, api.base, ("d1", "d2", "d3")),
        ):
            swarm = Swarm(api.base, TOKEN)
            assert [d.id for d in swarm] == ["d1", "d2", "d3"]

            swarm.takeoff()
            wait_for(lambda: len(commands) >= 3, what="a takeoff per drone")
            assert sorted(c.drone for c in commands) == ["d1", "d2", "d3"]
            assert {(c.mode, c.source) for c in commands} == {("takeoff", "api")}

            swarm["d2"].land()
            wait_for(lambda: any(c.mode == "land" for c in commands), what="d2's land")
            assert [c.drone for c in commands if c.mode == "land"] == ["d2"]

            stored = swarm["d1"].follow("pointer", shape="rectangle", distance_m=2.0)
            assert stored.revision == 1 and stored.spec.length_m == 2.0
            plan = swarm.assign(
                {
                    "d2": FormationSpec(master="d1", shape="square"),
                    "d3": FormationSpec(master="d2", shape="square"),
                }
            )
            assert plan["applied"] and plan["graph"]["chains"] == [["pointer", "d1", "d2", "d3"]]
            wait_for(lambda: len(assignments) >= 3, what="three assignments on the bus")

            assert not swarm["d3"].converged()
            bus.put(
                bus.keys.formation_status("d3"),
                FormationStatus(
                    drone="d3", stamp_ns=1, revision=1, state="holding", converged=True
                ),
            )
            assert swarm["d3"].wait_converged(timeout_s=10)

            swarm["d3"].clear()
            assert "d3" not in swarm.formations()["assignments"]
