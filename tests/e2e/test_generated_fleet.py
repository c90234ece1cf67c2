"""``wingman fleet new --drones 10 --plan``: the generated fleet and its batch fly under
``wingman up --sim``, the drones pooled two processes a role on this 2-core host."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from services.client.swarm import Swarm
from tests.support.fleets import ps, up_sim
from tests.support.procs import ROOT, env_for_child, wait_for, wingman_command

pytestmark = pytest.mark.integration


def test_ten_generated_drones_take_off_and_converge(tmp_path: Path) -> None:
    generated, plan = tmp_path / "generated.yaml", tmp_path / "plan.json"
    done = subprocess.run(
        wingman_command(
            "fleet", "new", "--drones", "10", "-o", str(generated), "--plan", str(plan)
        ),
        env=env_for_child(), cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    options = ("--no-record", "--drones-per-process", "5")
    with up_sim(tmp_path, *options, source=generated) as (fleet, env, _up):
        services = wait_for(lambda: ps(env).get("services"), timeout=60, what="the run state")
        pooled = {n: s["drones"] for n, s in services.items() if s["drones"]}
        assert pooled == {
            "gateway-g1": ["d1", "d2", "d3", "d4", "d5"],
            "gateway-g2": ["d6", "d7", "d8", "d9", "d10"],
            "controller-g1": ["d1", "d2", "d3", "d4", "d5"],
            "controller-g2": ["d6", "d7", "d8", "d9", "d10"],
        }
        swarm = wait_for(lambda: _swarm(f"http://127.0.0.1:{fleet.api.port}"), 120, what="the API")
        assert swarm.wait_linked(timeout_s=90), (tmp_path / "up.log").read_text()[-3000:]
        assert swarm.wait_flying(timeout_s=60, retry_s=3.0)
        swarm.api.put("/api/v1/formations", json.loads(plan.read_text()))
        drones = [f"d{i}" for i in range(1, 11)]
        assert swarm.wait_converged(timeout_s=60, drones=drones), [
            (d, swarm[d].status().get("formation_status")) for d in drones
        ]


def _swarm(url: str) -> Swarm | None:
    try:
        return Swarm(url)
    except Exception:  # the API is not up yet
        return None
