"""One controller process holding two drones, under ``wingman up --sim``: killed with
SIGKILL while both fly, both drones hover (the gateways' command staleness), the
launcher restarts the process, and both fly their formations again."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from services.client.swarm import Swarm
from shared.bus import Bus, ZenohOptions
from shared.fleet import Fleet
from shared.models import FormationSpec, Side
from shared.models.sim_events import SimEvent
from tests.support.fleets import ps, up_sim
from tests.support.procs import wait_for

pytestmark = pytest.mark.integration

#: The side each slave of the pointer flies on.
SIDES: dict[str, Side] = {"d1": "left", "d2": "right"}


class Events:
    """Every SimEvent, from a subscriber of this test's own."""

    def __init__(self) -> None:
        self.seen: list[SimEvent] = []
        self.lock = threading.Lock()

    def __call__(self, event: SimEvent) -> None:
        with self.lock:
            self.seen.append(event)

    def moving(self, body: str) -> bool:
        """Whether ``body``'s latest PCMD is a move (the simulator reports changes only: a
        slave of the default law, which never hovers of its own accord, stays on moves)."""
        with self.lock:
            mine = [e for e in self.seen if e.body == body and e.kind.startswith("pcmd")]
        return bool(mine) and mine[-1].kind == "pcmd_move"

    def first(self, body: str, kind: str, since_ns: int) -> SimEvent | None:
        with self.lock:
            return next(
                (
                    e
                    for e in self.seen
                    if e.body == body and e.kind == kind and e.stamp_ns > since_ns
                ),
                None,
            )


@pytest.fixture
def pooled(tmp_path: Path) -> Iterator[tuple[Fleet, dict[str, str]]]:
    with up_sim(tmp_path, "--no-record", "--drones-per-process", "2") as (fleet, env, _up):
        yield fleet, env


def test_a_killed_pooled_controller_takes_only_its_drones_down_and_comes_back(
    pooled: tuple[Fleet, dict[str, str]], tmp_path: Path
) -> None:
    fleet, env = pooled
    services = wait_for(lambda: ps(env).get("services"), timeout=60, what="the run state")
    assert services["controller-g1"]["drones"] == ["d1", "d2"]
    assert services["controller-d3"]["drones"] == ["d3"]
    swarm = wait_for(lambda: _swarm(f"http://127.0.0.1:{fleet.api.port}"), 90, what="the API")
    events = Events()
    with Bus(ZenohOptions(connect=tuple(fleet.zenoh.connect))) as bus:
        bus.subscribe(bus.keys.sim_events(), SimEvent, events)
        assert swarm.wait_linked(timeout_s=60), (tmp_path / "up.log").read_text()[-3000:]
        assert swarm.wait_flying(timeout_s=40, retry_s=3.0)

        def fly(distance: float) -> None:
            swarm.assign(
                {
                    d: FormationSpec(
                        master="pointer", shape="rectangle", distance_m=distance,
                        master_span_m=1.0, slave_span_m=1.0, side=side,
                    )
                    for d, side in SIDES.items()
                }
            )  # fmt: skip

        def far(drone: str) -> bool:
            """Whether its status is of the 4 m formation, still about 2 m from its goal."""
            status = (swarm[drone].status().get("formation_status") or {}).get("message") or {}
            return float(status.get("distance_m", 0.0)) > 1.0

        fly(2.0)
        assert swarm.wait_converged(timeout_s=60, drones=["d1", "d2"])
        # A new formation: both move, and the process dies while they do.
        before = ps(env)["services"]["controller-g1"]
        fly(4.0)
        wait_for(
            lambda: (
                all(far(d) for d in ("d1", "d2")) and events.moving("d1") and events.moving("d2")
            ),
            20,
            interval=0.005,
            what="d1 and d2 both moving to the new formation",
        )
        killed_ns = time.time_ns()
        os.kill(before["pid"], signal.SIGKILL)
        hovers = {
            d: wait_for(lambda d=d: events.first(d, "pcmd_hover", killed_ns), 10, what=f"{d} hover")  # type: ignore[misc]  # mypy: a lambda with a default
            for d in ("d1", "d2")
        }
        hover_ms = {d: (e.stamp_ns - killed_ns) / 1e6 for d, e in hovers.items()}
        print(f"hover after the kill: {hover_ms} ms")
        # The gateways' staleness is 300 ms; a loaded CI machine gets a margin.
        assert all(ms <= 1000 for ms in hover_ms.values()), hover_ms

        def restarted() -> dict[str, Any] | None:
            now = ps(env).get("services", {}).get("controller-g1", {})
            new = now.get("pid") not in (None, before["pid"]) and now.get("state") == "running"
            return now if new else None

        after = wait_for(restarted, timeout=15, interval=0.05, what="controller-g1 restarted")
        print(f"restarted after {after['started_at'] - killed_ns / 1e9:.2f} s")
        assert after["started_at"] - killed_ns / 1e9 <= 3.0
        for d in ("d1", "d2"):
            wait_for(
                lambda d=d: events.first(d, "pcmd_move", hovers[d].stamp_ns),  # type: ignore[misc]  # mypy: a lambda with a default
                30,
                what=f"{d} flying its formation again",
            )
        assert swarm.wait_converged(timeout_s=60, drones=["d1", "d2"])


def _swarm(url: str) -> Swarm | None:
    try:
        return Swarm(url)
    except Exception:  # the API is not up yet
        return None
