"""A three-drone trajectory plot that can be read (issue 15, item 12), through ``wingman
report`` on a real MCAP file.

A chain pointer -> d1 -> d2 -> d3 (rectangles on the left, L = 1.5, 1 and 2 m)
behind a pointer that walks along +x at 0.1 m/s; each slave starts 1 m behind
its goal and closes in at 0.4 m/s. d2 is re-assigned at 3 s from the left of d1
to its right (revision 2) and crosses over, closing in on its new goal from
where it is. The figure gets a panel of every body's path and one per
slave over its own episode: d1's panel shows d1 and the pointer only, d2's
d2 and d1 from its re-assignment on, d3's d3 and d2; each with its start
formation grey and dashed and its end formation in its colour.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.image import imread
from pydantic import BaseModel

from services.report.figures import DPI, trajectory_grid, trajectory_size_in
from shared.geometry import formation_error, goal_segment
from shared.keys import Keys
from shared.models import BodyPose, FormationAssignment, FormationSpec, FormationStatus
from shared.recording import FlightRecorder
from tests.support.procs import ROOT, env_for_child, wingman_command

T0 = 1_700_000_000_000_000_000
STEP_NS = 100_000_000
STEPS = 80  # 8 s at 10 Hz
REASSIGN_STEP = 30
SPAN = 0.5
LEFT = FormationSpec(master="d1", shape="rectangle", distance_m=1.0)
SPECS = {
    "d1": FormationSpec(master="pointer", shape="rectangle", distance_m=1.5),
    "d2": LEFT,
    "d3": FormationSpec(master="d2", shape="rectangle", distance_m=2.0),
}
RIGHT = LEFT.model_copy(update={"side": "right"})
#: The matplotlib colours of the bodies, in the report's order (sorted: d1, d2, d3, pointer).
COLOUR = {"d1": "C0", "d2": "C1", "d3": "C2", "pointer": "C3"}


def _pose(body: str, step: int, segment: np.ndarray) -> BodyPose:
    direction = segment[1] - segment[0]
    return BodyPose(
        body=body,
        frame_seq=step,
        stamp_ns=T0 + step * STEP_NS,
        position=tuple(segment.mean(axis=0).tolist()),
        quaternion=(0.0, 0.0, 0.0, 1.0),
        yaw=math.atan2(float(direction[1]), float(direction[0])),
        segment=(tuple(segment[0].tolist()), tuple(segment[1].tolist())),
        tracked=True,
        quality="ok",
    )


def _record(path: Path) -> None:
    keys = Keys()
    with FlightRecorder(path, keys=keys, fsync=False) as rec:

        def put(key: str, message: BaseModel, step: int) -> None:
            assert rec.write(key, message.model_dump_json().encode(), T0 + step * STEP_NS)

        def assign(drone: str, revision: int, spec: FormationSpec, step: int) -> None:
            put(
                keys.formation(drone),
                FormationAssignment(
                    drone=drone,
                    revision=revision,
                    spec=spec,
                    assigned_at_ns=T0 + step * STEP_NS,
                    assigned_by="test",
                ),
                step,
            )

        for drone, spec in SPECS.items():
            assign(drone, 1, spec, 0)
        assign("d2", 2, RIGHT, REASSIGN_STEP)
        #: Each slave's offset from its goal when it was (re)assigned, and since when.
        offset = {d: (np.array([-1.0, 0.0, 0.0]), 0.0) for d in SPECS}
        centre: dict[str, np.ndarray] = {}  # each slave's, at the step before
        for step in range(STEPS + 1):
            t = step / 10
            pointer = np.array([[0.1 * t, 0.0, 1.0], [0.1 * t + SPAN, 0.0, 1.0]])
            segments = {"pointer": pointer}
            reassigned = step >= REASSIGN_STEP
            for drone, spec in SPECS.items():
                if drone == "d2" and reassigned:
                    spec = RIGHT
                master = segments[spec.master]
                goal = goal_segment(master, spec.geometry)
                if drone == "d2" and step == REASSIGN_STEP:
                    offset[drone] = (centre[drone] - goal.mean(axis=0), t)
                start, since = offset[drone]
                segments[drone] = goal + start * max(1.0 - 0.4 * (t - since), 0.0)
                centre[drone] = segments[drone].mean(axis=0)
                err = formation_error(master, segments[drone], spec.geometry)
                put(
                    keys.formation_status(drone),
                    FormationStatus(
                        drone=drone,
                        stamp_ns=T0 + step * STEP_NS,
                        revision=2 if drone == "d2" and reassigned else 1,
                        state="tracking",
                        translation=tuple(err.translation.tolist()),
                        distance_m=err.distance_m,
                        theta=err.theta,
                    ),
                    step,
                )
            for body, segment in segments.items():
                put(keys.body_pose(body), _pose(body, step, segment), step)


def _has(cell: np.ndarray, colour: str) -> bool:
    """Whether some pixels of ``cell`` (an RGB(A) image) are ``colour``."""
    rgb = np.array(to_rgb(colour))
    return bool(np.any(np.all(np.abs(cell[..., :3] - rgb) < 0.04, axis=-1)))


def test_one_panel_per_slave_start_and_end_apart_the_reassignment_in_its_own(
    tmp_path: Path,
) -> None:
    recording = tmp_path / "chain3.mcap"
    _record(recording)
    out = tmp_path / "report"
    done = subprocess.run(
        wingman_command("report", str(recording), "-o", str(out)),
        env=env_for_child(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    panels = summary["trajectory_panels"]
    assert [p["slave"] for p in panels] == [None, "d1", "d2", "d3"]
    assert [p["master"] for p in panels[1:]] == ["pointer", "d1", "d2"]
    for panel in panels[1:]:
        assert panel["formations"] == ["start", "end"]
        assert panel["to_s"] == pytest.approx(8.0)
    # d2's panel is its last assignment's: it starts at the re-assignment.
    assert [p["from_s"] for p in panels[1:]] == pytest.approx([0.0, 3.0, 0.0])
    assert "revision 2" in panels[2]["title"]

    image = imread(out / "trajectory.png")
    width_in, height_in = trajectory_size_in(4)
    assert image.shape[:2] == (round(height_in * DPI), round(width_in * DPI))
    rows, cols = trajectory_grid(4)
    h, w = image.shape[0] // rows, image.shape[1] // cols

    def cell(k: int) -> np.ndarray:
        return image[(k // cols) * h : (k // cols + 1) * h, (k % cols) * w : (k % cols + 1) * w]

    assert all(_has(cell(0), COLOUR[b]) for b in COLOUR)  # the overview: every body
    start_grey = "0.45"
    for k, (slave, master) in enumerate((("d1", "pointer"), ("d2", "d1"), ("d3", "d2")), start=1):
        drawn = {b for b in COLOUR if _has(cell(k), COLOUR[b])}
        assert drawn == {slave, master}, (slave, drawn)  # nobody else's path or polygon
        assert _has(cell(k), start_grey), slave  # the start formation, grey
