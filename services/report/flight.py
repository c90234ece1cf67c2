"""A recording, read into the time series a report needs.

Only four kinds of message are read: body poses (``**/bodies/*/pose``),
formation statuses (``**/drones/*/formation/status``), formation assignments
(``**/formations/*``) and the simulator's truth (``**/sim/truth``). Every time
is the message's MCAP ``log_time`` (integer ns): when the recorder received it,
on the recorder's one clock, whichever host published it.

A body's trajectory comes from its poses when it has any, only those with
``tracked`` set (an untracked pose is not to be trusted); a body that has none
but is in the simulator's truth gets its trajectory from there, without a
segment.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from shared.geometry import FloatArray
from shared.keys import ANY_PREFIX
from shared.models import BodyPose, FormationAssignment, FormationStatus, SimTruth
from shared.recording import read_messages

IntArray = npt.NDArray[np.int64]

#: Key expressions of what a report reads, under any prefix.
REPORT_KEYS = (
    ANY_PREFIX.body_pose("*"),
    ANY_PREFIX.formation_status("*"),
    ANY_PREFIX.formation("*"),
    ANY_PREFIX.sim_truth(),
)


@dataclass(frozen=True, eq=False)
class BodyTrack:
    """One body's positions over time.

    Attributes:
        body: its id.
        source: ``pose`` (mocap, tracked poses only) or ``truth`` (the simulator's).
        t_ns: log times, ns, sorted, shape (n,).
        position: m, world, shape (n, 3).
        segment: the body's two formation points per sample, m, world,
            shape (n, 2, 3); None for a track from the truth.
    """

    body: str
    source: Literal["pose", "truth"]
    t_ns: IntArray
    position: FloatArray
    segment: FloatArray | None

    def segment_at(self, t_ns: int) -> FloatArray | None:
        """The latest segment at or before ``t_ns`` (the first one if none is before)."""
        if self.segment is None or self.t_ns.size == 0:
            return None
        i = int(np.searchsorted(self.t_ns, t_ns, side="right")) - 1
        return self.segment[max(i, 0)]


@dataclass(frozen=True)
class AssignmentRecord:
    """One formation assignment as it was received."""

    t_ns: int
    assignment: FormationAssignment


@dataclass(frozen=True, eq=False)
class StatusTrack:
    """One slave's formation statuses over time (sorted by log time)."""

    drone: str
    t_ns: IntArray
    distance_m: FloatArray
    theta: FloatArray
    translation: FloatArray
    states: tuple[str, ...]
    revisions: IntArray

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


@dataclass
class Flight:
    """What a report reads of a recording."""

    sources: list[Path]
    first_ns: int | None = None
    last_ns: int | None = None
    bodies: dict[str, BodyTrack] = field(default_factory=dict)
    statuses: dict[str, StatusTrack] = field(default_factory=dict)
    assignments: dict[str, list[AssignmentRecord]] = field(default_factory=dict)

    @property
    def slaves(self) -> list[str]:
        """Every drone with a status or an assignment, sorted."""
        return sorted(set(self.statuses) | set(self.assignments))

    @property
    def empty(self) -> bool:
        """Whether nothing a report can use was read."""
        return not (self.bodies or self.statuses or self.assignments)


def _order(t_ns: list[int]) -> IntArray:
    return np.argsort(np.asarray(t_ns, dtype=np.int64), kind="stable")


def _pose_track(body: str, samples: list[tuple[int, BodyPose]]) -> BodyTrack:
    t = [s[0] for s in samples]
    order = _order(t)
    return BodyTrack(
        body=body,
        source="pose",
        t_ns=np.asarray(t, dtype=np.int64)[order],
        position=np.array([s[1].position for s in samples], dtype=np.float64)[order],
        segment=np.array([s[1].segment for s in samples], dtype=np.float64)[order],
    )


def _truth_track(body: str, samples: list[tuple[int, tuple[float, float, float]]]) -> BodyTrack:
    t = [s[0] for s in samples]
    order = _order(t)
    return BodyTrack(
        body=body,
        source="truth",
        t_ns=np.asarray(t, dtype=np.int64)[order],
        position=np.array([s[1] for s in samples], dtype=np.float64)[order],
        segment=None,
    )


def _status_track(drone: str, samples: list[tuple[int, FormationStatus]]) -> StatusTrack:
    t = [s[0] for s in samples]
    order = _order(t)
    statuses = [samples[i][1] for i in order]
    return StatusTrack(
        drone=drone,
        t_ns=np.asarray(t, dtype=np.int64)[order],
        distance_m=np.array([s.distance_m for s in statuses], dtype=np.float64),
        theta=np.array([s.theta for s in statuses], dtype=np.float64),
        translation=np.array([s.translation for s in statuses], dtype=np.float64).reshape(-1, 3),
        states=tuple(s.state for s in statuses),
        revisions=np.array([s.revision for s in statuses], dtype=np.int64),
    )


def load_flight(paths: str | Path | Sequence[str | Path]) -> Flight:
    """Read a recording (one file, several, or a split recording's base name).

    Raises:
        FileNotFoundError: a path names no file and no numbered parts.
        mcap.exceptions.McapError: a file is not MCAP.
    """
    if isinstance(paths, str | Path):
        paths = [paths]
    flight = Flight(sources=[Path(p) for p in paths])
    poses: dict[str, list[tuple[int, BodyPose]]] = {}
    truth: dict[str, list[tuple[int, tuple[float, float, float]]]] = {}
    statuses: dict[str, list[tuple[int, FormationStatus]]] = {}
    assignments: dict[str, list[AssignmentRecord]] = {}
    times: list[int] = []
    for recorded in read_messages(flight.sources, REPORT_KEYS):
        message, t = recorded.message, recorded.log_time_ns
        if isinstance(message, BodyPose):
            if message.tracked:
                poses.setdefault(message.body, []).append((t, message))
        elif isinstance(message, FormationStatus):
            statuses.setdefault(message.drone, []).append((t, message))
        elif isinstance(message, FormationAssignment):
            assignments.setdefault(message.drone, []).append(AssignmentRecord(t, message))
        elif isinstance(message, SimTruth):
            for seen in message.bodies:
                truth.setdefault(seen.body, []).append((t, seen.position))
        else:
            continue
        times.append(t)
    if times:
        flight.first_ns, flight.last_ns = min(times), max(times)
    for body, samples in poses.items():
        flight.bodies[body] = _pose_track(body, samples)
    for body, positions in truth.items():
        if body not in flight.bodies:
            flight.bodies[body] = _truth_track(body, positions)
    flight.bodies = dict(sorted(flight.bodies.items()))
    flight.statuses = {d: _status_track(d, s) for d, s in sorted(statuses.items())}
    flight.assignments = {
        d: sorted(records, key=lambda r: r.t_ns) for d, records in sorted(assignments.items())
    }
    return flight
