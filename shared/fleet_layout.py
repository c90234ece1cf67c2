"""Generated fleets: N drones behind one pointer, and the formation batch that flies them.

Pure: no file, no clock. ``wingman fleet new`` (``services/fleet/main.py``) writes
what :func:`new_fleet` returns.

The batch is two chains along the pointer's normal (world +y and -y, since the
pointer's segment lies along world +x): d1 on the pointer's left, d2 on its
right, d3 behind d1 on the left, d4 behind d2 on the right, and so on, each a
rectangle at ``spacing_m``. With ``layout="line"`` every drone starts on the
floor under its own goal, so that it is in formation right after take-off;
``layout="grid"`` parks them in a compact grid instead (a lab floor), and the
batch flies them from there to the two chains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from shared.geometry import AXIS_ANGLE, FormationShape, goal_segment, segment_from_pose

Layout = Literal["line", "grid"]

#: Where the pointer stands: m, world ENU; its yaw, rad.
POINTER_POSITION = (0.0, 0.0, 1.0)
POINTER_YAW = 0.0
#: Drones per /24 of loopback addresses: 127.0.B.1 .. 127.0.B.250.
ADDRESSES_PER_BLOCK = 250


@dataclass(frozen=True)
class FleetPlan:
    """A generated fleet file's data and its formation batch."""

    fleet: dict[str, Any]
    batch: list[dict[str, Any]]


def drone_address(index: int, first_block: int = 1) -> str:
    """The loopback address of drone ``index`` (0-based): 127.0.1.1, 127.0.1.2, ..."""
    block, host = divmod(index, ADDRESSES_PER_BLOCK)
    return f"127.0.{first_block + block}.{host + 1}"


def master_of(index: int) -> str:
    """The master of drone ``index`` (0-based) in the two chains: the pointer for d1 and
    d2, else the drone two places ahead (the same chain)."""
    return "pointer" if index < 2 else f"d{index - 1}"


def side_of(index: int) -> Literal["left", "right"]:
    """Even indices (d1, d3, ...) chain on the left, odd ones on the right."""
    return "left" if index % 2 == 0 else "right"


def chain_depth(drones: int) -> int:
    """The longest chain of :func:`master_of` for ``drones`` drones."""
    return (drones + 1) // 2


def _goal_pose(
    master_position: tuple[float, float, float],
    index: int,
    spacing_m: float,
    span_m: float,
    axis: str,
) -> tuple[tuple[float, float, float], float]:
    """Where drone ``index`` holds its goal behind a master at ``master_position``
    (heading world +x): its midpoint (m, world ENU) and its yaw (rad, CCW)."""
    master = segment_from_pose(master_position, POINTER_YAW, span_m, "+x")
    shape = FormationShape(
        distance_m=spacing_m, master_span_m=span_m, slave_span_m=span_m, side=side_of(index)
    )
    goal = goal_segment(master, shape)
    mid = (goal[0] + goal[1]) / 2.0
    heading = math.atan2(goal[1][1] - goal[0][1], goal[1][0] - goal[0][0])
    yaw = math.remainder(heading - AXIS_ANGLE[axis], 2.0 * math.pi)
    return (float(mid[0]), float(mid[1]), float(mid[2])), yaw


def new_fleet(
    drones: int,
    *,
    layout: Layout = "line",
    spacing_m: float = 1.5,
    marker_span_m: float = 1.0,
    segment_axis: str = "+y",
    first_block: int = 1,
) -> FleetPlan:
    """A fleet of ``drones`` drones d1..dN and a pointer, and the batch that flies it.

    Args:
        drones: how many, at least 1.
        layout: ``line`` starts each drone under its goal; ``grid`` parks them in
            rows of ``ceil(sqrt(N))`` behind the pointer (world -x).
        spacing_m: L of every rectangle, and the grid's pitch, m.
        marker_span_m: every body's segment length (Lp = Lq), m.
        segment_axis: the drones' body axis of q1 -> q2.
        first_block: the third octet of the first loopback block.

    Raises:
        ValueError: a count or a length out of range.
    """
    if drones < 1:
        raise ValueError(f"a fleet needs at least one drone, got {drones}")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing must be a positive length in m, got {spacing_m}")
    if not (math.isfinite(marker_span_m) and marker_span_m > 0):
        raise ValueError(f"marker span must be a positive length in m, got {marker_span_m}")
    if segment_axis not in AXIS_ANGLE:
        raise ValueError(f"segment axis must be one of {sorted(AXIS_ANGLE)}, got {segment_axis}")
    last_block = first_block + (drones - 1) // ADDRESSES_PER_BLOCK
    if not 1 <= first_block <= last_block <= 254:
        raise ValueError(f"{drones} drones do not fit in 127.0.{first_block}-254.x")

    goals: list[tuple[tuple[float, float, float], float]] = []
    for i in range(drones):
        master = POINTER_POSITION if i < 2 else goals[i - 2][0]
        goals.append(_goal_pose(master, i, spacing_m, marker_span_m, segment_axis))

    columns = max(1, math.ceil(math.sqrt(drones)))
    entries: list[dict[str, Any]] = []
    for i, ((x, y, _z), yaw) in enumerate(goals):
        if layout == "grid":
            row, col = divmod(i, columns)
            x, y = -(row + 1) * spacing_m, (col - (columns - 1) / 2.0) * spacing_m
        entries.append(
            {
                "id": f"d{i + 1}",
                "address": drone_address(i, first_block),
                "marker_span_m": marker_span_m,
                "segment_axis": segment_axis,
                "start": {
                    "position": [round(x, 6), round(y, 6), 0.0],
                    "yaw_deg": round(math.degrees(yaw), 6),
                },
            }
        )
    fleet = {
        "drones": entries,
        "bodies": [
            {
                "id": "pointer",
                "marker_span_m": marker_span_m,
                "segment_axis": "+x",
                "start": {"position": list(POINTER_POSITION), "yaw_deg": 0.0},
            }
        ],
        "control": {"max_chain_depth": max(8, chain_depth(drones))},
    }
    batch = [
        {
            "drone": f"d{i + 1}",
            "spec": {
                "master": master_of(i),
                "shape": "rectangle",
                "distance_m": spacing_m,
                "master_span_m": marker_span_m,
                "slave_span_m": marker_span_m,
                "side": side_of(i),
            },
        }
        for i in range(drones)
    ]
    return FleetPlan(fleet=fleet, batch=batch)
