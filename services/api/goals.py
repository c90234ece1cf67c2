"""Where each slave should be: its goal segment, from its master's latest pose.

The live page draws these ghosted on its map (the stream's ``goals``), and
previews those of a formation before it is applied (a dry run's ``goals``).
The maths is :func:`shared.geometry.goal_segment`; this only pairs assignments
with the poses the API heard.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from services.api.live import Snapshot
from services.api.schemas import GoalOut
from shared.errors import GeometryError
from shared.geometry import goal_segment
from shared.models import BodyPose, FormationSpec


def goals_of(
    specs: Iterable[tuple[str, FormationSpec]], poses: Mapping[str, BodyPose]
) -> list[GoalOut]:
    """The goal of each (drone, spec) whose master has a tracked pose; the rest are left out."""
    out: list[GoalOut] = []
    for drone, spec in specs:
        master = poses.get(spec.master)
        if master is None or not master.tracked:
            continue
        try:
            goal = goal_segment(master.segment, spec.geometry)
        except GeometryError:  # a degenerate master segment gives no direction: no goal
            continue
        (x1, y1, z1), (x2, y2, z2) = goal.tolist()
        out.append(
            GoalOut(
                drone=drone,
                master=spec.master,
                segment=((x1, y1, z1), (x2, y2, z2)),
                master_segment=master.segment,
                master_frame_seq=master.frame_seq,
            )
        )
    return out


def poses_of(snap: Snapshot) -> dict[str, BodyPose]:
    """The latest pose of each body in ``snap``."""
    return {body: seen.message for body, seen in snap.poses.items()}
