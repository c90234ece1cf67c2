"""``wingman fleet new --drones 10 --plan``: the generated fleet and its batch fly under
``wingman up --sim``, the drones pooled two processes a role on this 2-core host."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import pytest

from services.client.swarm import Swarm
from tests.support.fleets import isolated_fleet, ps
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
    fleet_file, fleet = isolated_fleet(tmp_path, source=generated)
    env = env_for_child({"WINGMAN_STATE_DIR": str(tmp_path / "state")})
    (tmp_path / "project").mkdir()
    with open(tmp_path / "up.log", "wb") as log:
        up = subprocess.Popen(
            wingman_command(
                "up", "--sim", "--no-record", "--fleet", str(fleet_file), "--no-color",
                "--drones-per-process", "5", "--project-directory", str(tmp_path / "project"),
            ),
            env=env, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
        )  # fmt: skip
        try:
            services = wait_for(lambda: ps(env).get("services"), timeout=60, what="the run state")
            pooled = {n: s["drones"] for n, s in services.items() if s["drones"]}
            assert pooled == {
                "gateway-g1": ["d1", "d2", "d3", "d4", "d5"],
                "gateway-g2": ["d6", "d7", "d8", "d9", "d10"],
                "controller-g1": ["d1", "d2", "d3", "d4", "d5"],
                "controller-g2": ["d6", "d7", "d8", "d9", "d10"],
            }
            swarm = wait_for(
                lambda: _swarm(f"http://127.0.0.1:{fleet.api.port}"), 120, what="the API"
            )
            assert swarm.wait_linked(timeout_s=90), (tmp_path / "up.log").read_text()[-3000:]
            assert swarm.wait_flying(timeout_s=60, retry_s=3.0)
            swarm.api.put("/api/v1/formations", json.loads(plan.read_text()))
            drones = [f"d{i}" for i in range(1, 11)]
            assert swarm.wait_converged(timeout_s=60, drones=drones), [
                (d, swarm[d].status().get("formation_status")) for d in drones
            ]
        finally:
            up.send_signal(signal.SIGTERM)
            try:
                up.wait(60)
            except subprocess.TimeoutExpired:
                up.kill()
                up.wait()


def _swarm(url: str) -> Swarm | None:
    try:
        return Swarm(url)
    except Exception:  # the API is not up yet
        return None
