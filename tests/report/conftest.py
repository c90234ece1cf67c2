"""A short recorded run with known answers: a pointer, and a chain d1 -> d2 behind it.

Everything is at 10 Hz on the recorder's clock, from t = -1 s to t = 6.5 s
(``T0`` is t = 0). The pointer stands still, O = (0, 0, 1), p = (0.5, 0, 1).

Each slave is placed relative to its *current* goal (from
:func:`shared.geometry.goal_segment` on its master's current segment): its
midpoint is ``pm - r(t) u`` for a fixed world direction ``u``, and its segment
is the goal's direction turned by ``-θ(t)``. So ``T = r(t) u`` and the yaw
error is ``θ(t)`` exactly, whatever the master does, and the statuses, computed
from the poses with :func:`shared.geometry.formation_error` as a controller
would, have answers known in closed form:

d1 follows the pointer (rectangle, L = 1 m), revision 2 from t = 0 (revision 1,
with Δ = 0.3 m, was at t = -1 s). r = 1 - 0.4 t down to -0.04 m at 2.6 s (past
the goal), back to 0.03 m at 3.0 s, then still. θ = 8 - 4t degrees until 0 at
2 s. Lands from 6.1 s to 6.5 s (descending). So: |T| ≤ Δ from 2.3 s, |θ| ≤ δ
from 1.3 s, converged at 2.3 s, overshoot 0.04 m, steady error 0.03 m, 0.4 s
landing.

d2 follows d1 (trapezoid, L = 1 m, Lq = 0.4 m), revision 1 from t = 0.
r = 1.5 - 0.5 t; failsafe hover from 1.0 s to 1.5 s at r = 1 m; then
r = 1 - 0.4 (t - 1.5) down to 0.05 m. θ = -5 + 3t degrees until 0. So: |θ| ≤ δ
from 0.7 s but the failsafe breaks it: yaw settled from 1.5 s; |T| ≤ Δ from
3.8 s; converged at 3.8 s; no overshoot; steady error 0.05 m; 0.5 s failsafe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel

from shared.geometry import FormationShape, formation_error, goal_segment
from shared.keys import Keys
from shared.models import (
    BodyPose,
    BodyTruth,
    FormationAssignment,
    FormationSpec,
    FormationState,
    FormationStatus,
    SimTruth,
)
from shared.recording import FlightRecorder

T0 = 1_700_000_000_000_000_000
DT_NS = 100_000_000
FIRST_STEP, LAST_STEP, LAND_FROM = -10, 65, 61

POINTER = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]])
SPEC_D1_OLD = FormationSpec(
    master="pointer", shape="rectangle", distance_m=1.5, position_tolerance_m=0.3
)
SPEC_D1 = FormationSpec(master="pointer", shape="rectangle", distance_m=1.0)
SPEC_D2 = FormationSpec(master="d1", shape="trapezoid", distance_m=1.0, slave_span_m=0.4)
U1 = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
U2 = np.array([0.6, -0.8, 0.0])


def shape(spec: FormationSpec) -> FormationShape:
    return FormationShape(
        distance_m=spec.length_m,
        master_span_m=spec.master_span_m,
        slave_span_m=spec.slave_length_m,
        side=spec.side,
    )


def r1(t: float) -> float:
    if t < 2.6:
        return 1.0 - 0.4 * max(t, 0.0)
    return min(-0.04 + 0.175 * (t - 2.6), 0.03)


def theta1_deg(t: float) -> float:
    return max(8.0 - 4.0 * max(t, 0.0), 0.0)


def r2(t: float) -> float:
    if t < 1.0:
        return 1.5 - 0.5 * max(t, 0.0)
    if t < 1.5:
        return 1.0
    return max(1.0 - 0.4 * (t - 1.5), 0.05)


def theta2_deg(t: float) -> float:
    return min(-5.0 + 3.0 * max(t, 0.0), 0.0)


def placed(goal: np.ndarray, r: float, u: np.ndarray, theta_deg: float, span: float) -> np.ndarray:
    """A slave segment with T = r u and yaw error θ relative to ``goal``."""
    pm = goal.mean(axis=0)
    qm = pm - r * u
    d = (goal[1] - goal[0])[:2]
    d = d / np.linalg.norm(d)
    a = -math.radians(theta_deg)
    e = np.array([math.cos(a) * d[0] - math.sin(a) * d[1], math.sin(a) * d[0] + math.cos(a) * d[1]])
    half = np.array([*(span / 2.0 * e), 0.0])
    return np.array([qm - half, qm + half])


def pose(body: str, step: int, segment: np.ndarray, *, tracked: bool = True) -> BodyPose:
    centre = segment.mean(axis=0)
    direction = segment[1] - segment[0]
    return BodyPose(
        body=body,
        frame_seq=step - FIRST_STEP,
        stamp_ns=T0 + step * DT_NS,
        position=tuple(centre.tolist()),
        quaternion=(0.0, 0.0, 0.0, 1.0),
        yaw=math.atan2(float(direction[1]), float(direction[0])),
        segment=(tuple(segment[0].tolist()), tuple(segment[1].tolist())),
        tracked=tracked,
        quality="ok" if tracked else "stale",
    )


def status(
    drone: str,
    step: int,
    master: np.ndarray,
    slave: np.ndarray,
    spec: FormationSpec,
    revision: int,
    state: FormationState | None = None,
) -> FormationStatus:
    err = formation_error(master, slave, shape(spec))
    in_band = (
        err.distance_m <= spec.position_tolerance_m and abs(err.theta) <= spec.yaw_tolerance_rad
    )
    return FormationStatus(
        drone=drone,
        stamp_ns=T0 + step * DT_NS,
        revision=revision,
        state=state or ("holding" if in_band else "tracking"),
        translation=tuple(err.translation.tolist()),
        distance_m=err.distance_m,
        theta=err.theta,
        converged=in_band,
    )


@dataclass
class RecordedRun:
    path: Path
    #: Per slave: metric name -> expected value.
    expected: dict[str, dict[str, float | int | str | None]] = field(default_factory=dict)


EXPECTED: dict[str, dict[str, float | int | str | None]] = {
    "d1": {
        "master": "pointer",
        "shape": "rectangle",
        "revision": 2,
        "start_s": 1.0,
        "time_to_converge_s": 2.3,
        "translation_converge_s": 2.3,
        "yaw_converge_s": 1.3,
        "overshoot_m": 0.04,
        "yaw_overshoot_deg": 0.0,
        "steady_error_mean_m": 0.03,
        "steady_error_rms_m": 0.03,
        "steady_yaw_error_deg": 0.0,
        "failsafe_s": 0.4,
        "failsafe_hover_s": 0.0,
        "landing_s": 0.4,
        "failsafe_episodes": 1,
        "initial_distance_m": 1.0,
        "initial_theta_deg": 8.0,
        "samples": 66,
        "flight_samples": 61,
    },
    "d2": {
        "master": "d1",
        "shape": "trapezoid",
        "revision": 1,
        "start_s": 1.0,
        "time_to_converge_s": 3.8,
        "translation_converge_s": 3.8,
        "yaw_converge_s": 1.5,
        "overshoot_m": 0.0,
        "yaw_overshoot_deg": 0.0,
        "steady_error_mean_m": 0.05,
        "steady_error_rms_m": 0.05,
        "steady_yaw_error_deg": 0.0,
        "failsafe_s": 0.5,
        "failsafe_hover_s": 0.5,
        "landing_s": 0.0,
        "failsafe_episodes": 1,
        "initial_distance_m": 1.5,
        "initial_theta_deg": -5.0,
        "samples": 61,
        "flight_samples": 61,
    },
}


def write_run(path: Path) -> RecordedRun:
    """Write the run described in the module docstring to ``path``."""
    keys = Keys()
    with FlightRecorder(path, keys=keys, fsync=False) as rec:

        def put(key: str, message: BaseModel, step: int) -> None:
            assert rec.write(key, message.model_dump_json().encode(), T0 + step * DT_NS)

        def assign(drone: str, revision: int, spec: FormationSpec, step: int) -> None:
            put(
                keys.formation(drone),
                FormationAssignment(
                    drone=drone,
                    revision=revision,
                    spec=spec,
                    assigned_at_ns=T0 + step * DT_NS,
                    assigned_by="test",
                ),
                step,
            )

        for step in range(FIRST_STEP, LAST_STEP + 1):
            t = step / 10
            if step == FIRST_STEP:
                assign("d1", 1, SPEC_D1_OLD, step)
            if step == 0:
                assign("d1", 2, SPEC_D1, step)
                assign("d2", 1, SPEC_D2, step)
            if step == 30:  # the API's queryable answering a late joiner: same revision
                assign("d1", 2, SPEC_D1, step)
            d1 = placed(goal_segment(POINTER, shape(SPEC_D1)), r1(t), U1, theta1_deg(t), 0.5)
            if step >= LAND_FROM:
                d1[:, 2] = 1.0 - 2.0 * (t - 6.0)
            put(keys.body_pose("pointer"), pose("pointer", step, POINTER), step)
            put(keys.body_pose("d1"), pose("d1", step, d1), step)
            if step == 20:  # a stale pose far away, never to be drawn
                put(keys.body_pose("d1"), pose("d1", step, d1 + 50.0, tracked=False), step)
            if step < 0:
                put(
                    keys.formation_status("d1"),
                    status("d1", step, POINTER, d1, SPEC_D1_OLD, 1),
                    step,
                )
            else:
                state: FormationState | None = "landing" if step >= LAND_FROM else None
                put(
                    keys.formation_status("d1"),
                    status("d1", step, POINTER, d1, SPEC_D1, 2, state),
                    step,
                )
            if step <= 60:
                d2 = placed(goal_segment(d1, shape(SPEC_D2)), r2(t), U2, theta2_deg(t), 0.4)
                put(keys.body_pose("d2"), pose("d2", step, d2), step)
                if step >= 0:
                    state = "failsafe_hover" if 10 <= step < 15 else None
                    put(
                        keys.formation_status("d2"),
                        status("d2", step, d1, d2, SPEC_D2, 1, state),
                        step,
                    )
            truth = SimTruth(
                stamp_ns=T0 + step * DT_NS,
                bodies=[
                    BodyTruth(body="d1", position=(9.0, 9.0, 1.0), velocity=(0, 0, 0), yaw=0.0),
                    BodyTruth(
                        body="d9", position=(-1.0, 0.1 * t, 0.5), velocity=(0, 0.1, 0), yaw=0.0
                    ),
                ],
            )
            put(keys.sim_truth(), truth, step)
    return RecordedRun(path=path, expected=EXPECTED)


@pytest.fixture(scope="session")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> RecordedRun:
    """The run, written once per test session (per xdist worker)."""
    return write_run(tmp_path_factory.mktemp("report-run") / "chain.mcap")
