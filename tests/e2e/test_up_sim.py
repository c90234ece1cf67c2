"""End to end: `wingman up --sim` with the default graph, a formation over HTTP, a
controller killed with SIGKILL and restarted, and a shutdown that leaves nothing.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from services.client.swarm import Swarm
from shared.bus import Bus, ZenohOptions
from shared.fleet import Fleet
from shared.geometry import formation_error, segment_from_pose
from shared.models import FormationSpec, SimTruth
from tests.support.fleets import ps, up_sim
from tests.support.procs import wait_for

pytestmark = pytest.mark.integration


class Truth:
    """The latest SimTruth, from a subscriber of this test's own."""

    def __init__(self) -> None:
        self.latest: SimTruth | None = None
        self.lock = threading.Lock()

    def __call__(self, truth: SimTruth) -> None:
        with self.lock:
            self.latest = truth

    def error(self, fleet: Fleet, slave: str, spec: FormationSpec) -> tuple[float, float] | None:
        """(|T| m, |theta| rad) of ``slave`` from the simulator's truth, or None yet."""
        with self.lock:
            truth = self.latest
        if truth is None:
            return None
        bodies = {b.body: b for b in truth.bodies}
        spans = {d.id: (d.marker_span_m, d.segment_axis) for d in fleet.drones}
        spans |= {b.id: (b.marker_span_m, b.segment_axis) for b in fleet.bodies}

        def segment(body: str) -> np.ndarray:
            span, axis = spans[body]
            return segment_from_pose(np.array(bodies[body].position), bodies[body].yaw, span, axis)

        err = formation_error(segment(spec.master), segment(slave), spec.geometry, spans[slave][1])
        return err.distance_m, abs(err.theta)


def converged(truth: Truth, fleet: Fleet, slave: str, spec: FormationSpec) -> bool:
    found = truth.error(fleet, slave, spec)
    return found is not None and found[0] <= 0.1 and found[1] <= math.radians(3.0)


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


@pytest.fixture
def fleet_up(tmp_path: Path) -> Iterator[tuple[Fleet, dict[str, str], subprocess.Popen[bytes]]]:
    with up_sim(tmp_path) as graph:
        yield graph


def test_up_sim_flies_restarts_a_killed_controller_and_leaves_nothing(
    fleet_up: tuple[Fleet, dict[str, str], subprocess.Popen[bytes]], tmp_path: Path
) -> None:
    fleet, env, up = fleet_up
    url = f"http://127.0.0.1:{fleet.api.port}"
    swarm = wait_for(lambda: _swarm(url), timeout=90, interval=0.5, what="the API")
    truth = Truth()
    with Bus(ZenohOptions(connect=tuple(fleet.zenoh.connect))) as bus:
        bus.subscribe(bus.keys.sim_truth(), SimTruth, truth)
        assert swarm.wait_linked(timeout_s=60), (tmp_path / "up.log").read_text()[-3000:]
        assert swarm.wait_flying(timeout_s=40, retry_s=3.0)

        left = FormationSpec(
            master="pointer", shape="rectangle", distance_m=2.0, master_span_m=1.0, slave_span_m=1.0
        )
        swarm["d1"].follow("pointer", **left.model_dump(exclude={"master"}))
        wait_for(
            lambda: converged(truth, fleet, "d1", left),
            timeout=40,
            interval=0.1,
            what="d1 converged (sim truth)",
        )

        before = ps(env)["services"]["controller-d1"]
        killed_at = time.time()
        os.kill(before["pid"], signal.SIGKILL)

        def restarted() -> dict[str, Any] | None:
            now = ps(env).get("services", {}).get("controller-d1", {})
            new = now.get("pid") not in (None, before["pid"]) and now.get("state") == "running"
            return now if new else None

        after = wait_for(restarted, timeout=10, interval=0.05, what="controller-d1 restarted")
        # The launcher's own start stamp, not when this poll (a `wingman ps` each) saw it.
        assert after["started_at"] - killed_at <= 2.0
        assert after["restarts"] == before["restarts"] + 1

        right = left.model_copy(update={"side": "right"})
        swarm["d1"].follow("pointer", **right.model_dump(exclude={"master"}))
        wait_for(
            lambda: converged(truth, fleet, "d1", right),
            timeout=60,
            interval=0.1,
            what="d1 converged on the right, under the restarted controller",
        )

    pids = [s["pid"] for s in ps(env)["services"].values() if s.get("pid")]
    assert pids
    up.send_signal(signal.SIGTERM)
    assert up.wait(60) == 0
    wait_for(lambda: not any(alive(p) for p in pids), timeout=10, what="every service gone")


def _swarm(url: str) -> Swarm | None:
    try:
        return Swarm(url)
    except Exception:  # the API is not up yet
        return None
