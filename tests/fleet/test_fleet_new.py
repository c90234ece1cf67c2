"""``wingman fleet new``: a generated fleet validates, starts in formation, and its plan
is a batch the API takes."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from shared.fleet import load_fleet
from shared.fleet_layout import chain_depth, drone_address, new_fleet
from shared.geometry import formation_error, segment_from_pose
from shared.models import FormationSpec
from tests.support.procs import ROOT, env_for_child, wingman_command


def test_addresses_fill_blocks_of_250() -> None:
    assert drone_address(0) == "127.0.1.1"
    assert drone_address(249) == "127.0.1.250"
    assert drone_address(250) == "127.0.2.1"


@pytest.mark.parametrize("drones", [1, 2, 7, 50])
def test_line_layout_starts_every_drone_under_its_goal(drones: int) -> None:
    plan = new_fleet(drones, spacing_m=1.5)
    poses = {d["id"]: d for d in plan.fleet["drones"]} | {b["id"]: b for b in plan.fleet["bodies"]}

    def segment(body: str) -> np.ndarray:
        entry = poses[body]
        x, y, _ = entry["start"]["position"]
        # every drone at take-off height, the pointer where it stands
        z = entry["start"]["position"][2] if body == "pointer" else 1.0
        axis = entry["segment_axis"]
        return segment_from_pose(
            np.array([x, y, z]),
            math.radians(entry["start"]["yaw_deg"]),
            entry["marker_span_m"],
            axis,
        )

    for item in plan.batch:
        spec = FormationSpec.model_validate(item["spec"])
        slave = item["drone"]
        err = formation_error(
            segment(spec.master), segment(slave), spec.geometry, poses[slave]["segment_axis"]
        )
        assert err.distance_m < 1e-6 and abs(err.theta) < 1e-6, (slave, err)
    positions = [tuple(d["start"]["position"][:2]) for d in plan.fleet["drones"]]
    assert len(set(positions)) == drones
    assert plan.fleet["control"]["max_chain_depth"] >= chain_depth(drones)


def test_grid_layout_parks_drones_apart() -> None:
    plan = new_fleet(10, layout="grid", spacing_m=1.5)
    xy = np.array([d["start"]["position"][:2] for d in plan.fleet["drones"]])
    gaps = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1) + np.eye(10) * 99
    assert gaps.min() == pytest.approx(1.5)


@pytest.mark.parametrize("bad", [{"drones": 0}, {"drones": 3, "spacing_m": -1.0}])
def test_bad_sizes_are_refused(bad: dict[str, float]) -> None:
    drones = int(bad.pop("drones"))
    with pytest.raises(ValueError):
        new_fleet(drones, **bad)  # type: ignore[arg-type]  # a float where the test says


def test_cli_writes_a_valid_fleet_and_plan_and_never_overwrites(tmp_path: Path) -> None:
    fleet_file, plan_file = tmp_path / "fleet.yaml", tmp_path / "plan.json"
    command = wingman_command(
        "fleet",
        "new",
        "--drones",
        "12",
        "--layout",
        "grid",
        "-o",
        str(fleet_file),
        "--plan",
        str(plan_file),
    )
    done = subprocess.run(command, env=env_for_child(), cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    fleet = load_fleet(fleet_file)
    assert [d.id for d in fleet.drones] == [f"d{i}" for i in range(1, 13)]
    assert len({d.address for d in fleet.drones}) == 12
    batch = json.loads(plan_file.read_text())
    assert [b["drone"] for b in batch] == [d.id for d in fleet.drones]
    for item in batch:
        FormationSpec.model_validate(item["spec"])
    again = subprocess.run(command, env=env_for_child(), cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 2 and "exists" in again.stderr
