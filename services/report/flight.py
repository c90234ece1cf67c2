"""A recording, read into the time series a report needs.

Only five kinds of message are read: body poses (``**/bodies/*/pose``),
formation statuses (``**/drones/*/formation/status``), formation assignments
(``**/formations/*``), the drones' telemetry (``**/drones/*/telemetry``) and
the simulator's truth (``**/sim/truth``). Every time is the message's MCAP
``log_time`` (integer ns): when the recorder received it, on the recorder's one
clock, whichever host published it.

A drone is *in flight* while its last telemetry says so (:func:`in_flight`):
the AR.Drone's control state is flying, hovering or going to a fix point (not
landed, taking off or landing); a drone whose telemetry gives no control state
falls back on its FLY bit. Telemetry of a lost link says nothing and is
skipped. A report counts only a drone's time in flight (``services/report/episode.py``).

:meth:`Flight.window` cuts a recording to a window of its time.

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

from shared.ardrone.navdata import CtrlState, split_ctrl_state
from shared.geometry import FloatArray
from shared.keys import ANY_PREFIX
from shared.models import BodyPose, FormationAssignment, FormationStatus, SimTruth, Telemetry
from shared.recording import read_messages

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: Key expressions of what a report reads, under any prefix.
REPORT_KEYS = (
    ANY_PREFIX.body_pose("*"),
    ANY_PREFIX.formation_status("*"),
    ANY_PREFIX.formation("*"),
    ANY_PREFIX.telemetry("*"),
    ANY_PREFIX.sim_truth(),
)

#: The AR.Drone's major control states in which it is in flight.
FLIGHT_STATES = frozenset({CtrlState.FLYING, CtrlState.HOVERING, CtrlState.TRANS_GOTOFIX})


def in_flight(telemetry: Telemetry) -> bool | None:
    """Whether ``telemetry`` says its drone is in flight; None for a lost link (no news).

    In flight: the major control state is flying, hovering or going to a fix point,
    so neither the take-off climb nor the landing descent counts; a control state of
    0 (none reported) falls back on the FLY bit.
    """
    if telemetry.link == "lost":
        return None
    major, _ = split_ctrl_state(telemetry.ctrl_state)
    if major == CtrlState.DEFAULT:
        return telemetry.flying
    return major in FLIGHT_STATES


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


@dataclass(frozen=True, eq=False)
class AirborneTrack:
    """When one drone was in flight, from its telemetry (:func:`in_flight`).

    Attributes:
        drone: its id.
        t_ns: log times of its telemetry, ns, sorted, shape (n,).
        airborne: in flight at each, shape (n,).
    """

    drone: str
    t_ns: IntArray
    airborne: BoolArray

    def at(self, t_ns: npt.ArrayLike) -> BoolArray:
        """In flight at each time: the latest telemetry at or before it says so (the
        first telemetry's word before it)."""
        t = np.asarray(t_ns, dtype=np.int64)
        if self.t_ns.size == 0:
            return np.ones(t.shape, dtype=bool)
        i = np.searchsorted(self.t_ns, t, side="right") - 1
        return self.airborne[np.maximum(i, 0)]

    def takeoff_at_or_after(self, t_ns: int) -> int | None:
        """``t_ns`` if in flight then, else the first time after it in flight; None if never."""
        if bool(self.at([t_ns])[0]):
            return t_ns
        later = np.flatnonzero((self.t_ns > t_ns) & self.airborne)
        return int(self.t_ns[later[0]]) if later.size else None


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
    """What a report reads of a recording.

    ``first_ns`` and ``last_ns`` are the first and last message read; ``from_ns``
    and ``to_ns`` the window it was cut to (None: not cut on that side).
    """

    sources: list[Path]
    first_ns: int | None = None
    last_ns: int | None = None
    bodies: dict[str, BodyTrack] = field(default_factory=dict)
    statuses: dict[str, StatusTrack] = field(default_factory=dict)
    assignments: dict[str, list[AssignmentRecord]] = field(default_factory=dict)
    airborne: dict[str, AirborneTrack] = field(default_factory=dict)
    from_ns: int | None = None
    to_ns: int | None = None

    @property
    def slaves(self) -> list[str]:
        """Every drone with a status or an assignment, sorted."""
        return sorted(set(self.statuses) | set(self.assignments))

    @property
    def empty(self) -> bool:
        """Whether nothing a report can use was read."""
        return not (self.bodies or self.statuses or self.assignments)

    def window(self, from_ns: int | None, to_ns: int | None) -> Flight:
        """This flight cut to log times ``from_ns`` .. ``to_ns`` (either None: no cut).

        Poses, truth, statuses and telemetry outside are dropped; of the assignments,
        those inside are kept and so is the last one of each drone before ``from_ns``
        (the one in force at the start of the window) if the drone has statuses in
        the window. Telemetry is cut to the window
        too, but its last message before it is kept (the drone's state at its start).
        """
        lo = np.iinfo(np.int64).min if from_ns is None else from_ns
        hi = np.iinfo(np.int64).max if to_ns is None else to_ns

        def inside(t_ns: IntArray) -> BoolArray:
            return (t_ns >= lo) & (t_ns <= hi)

        bodies = {}
        for name, track in self.bodies.items():
            keep = inside(track.t_ns)
            if np.any(keep):
                bodies[name] = BodyTrack(
                    body=track.body,
                    source=track.source,
                    t_ns=track.t_ns[keep],
                    position=track.position[keep],
                    segment=None if track.segment is None else track.segment[keep],
                )
        statuses = {}
        for drone, st in self.statuses.items():
            idx = np.flatnonzero(inside(st.t_ns))
            statuses[drone] = StatusTrack(
                drone=drone,
                t_ns=st.t_ns[idx],
                distance_m=st.distance_m[idx],
                theta=st.theta[idx],
                translation=st.translation[idx],
                states=tuple(st.states[i] for i in idx),
                revisions=st.revisions[idx],
            )
        assignments = {}
        for drone, records in self.assignments.items():
            within = [r for r in records if lo <= r.t_ns <= hi]
            before = [r for r in records if r.t_ns < lo]
            if before and len(statuses.get(drone, ())):
                within = before[-1:] + within
            if within:
                assignments[drone] = within
        airborne = {}
        for drone, air in self.airborne.items():
            keep = inside(air.t_ns)
            earlier = np.flatnonzero(air.t_ns < lo)
            if earlier.size:
                keep[earlier[-1]] = True
            airborne[drone] = AirborneTrack(drone, air.t_ns[keep], air.airborne[keep])
        times = [int(t) for tr in bodies.values() for t in tr.t_ns[[0, -1]]]
        times += [int(t) for st in statuses.values() if len(st) for t in st.t_ns[[0, -1]]]
        times += [r.t_ns for rs in assignments.values() for r in rs if r.t_ns >= lo]
        return Flight(
            sources=self.sources,
            first_ns=min(times, default=None),
            last_ns=max(times, default=None),
            bodies=bodies,
            statuses={d: s for d, s in statuses.items() if len(s) or d in assignments},
            assignments=assignments,
            airborne=airborne,
            from_ns=from_ns,
            to_ns=to_ns,
        )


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
    airborne: dict[str, list[tuple[int, bool]]] = {}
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
        elif isinstance(message, Telemetry):
            flying = in_flight(message)
            if flying is not None:
                airborne.setdefault(message.drone, []).append((t, flying))
            continue  # telemetry alone is not something to report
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
    for drone, flags in sorted(airborne.items()):
        order = _order([f[0] for f in flags])
        flight.airborne[drone] = AirborneTrack(
            drone=drone,
            t_ns=np.asarray([f[0] for f in flags], dtype=np.int64)[order],
            airborne=np.asarray([f[1] for f in flags], dtype=bool)[order],
        )
    return flight
