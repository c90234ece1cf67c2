"""Which part of a slave's statuses a report measures: its *episode*.

A slave's episode is its last assignment: the highest revision recorded for it.
It starts at the log time of the first recorded :class:`FormationAssignment`
of that revision, and takes the statuses from then on that carry that revision
(all statuses from then on, if none carries it: a controller that does not
report revisions). Time zero of the metrics and of the slave's error figure is
that start, as the paper's t = 0 is when its controller took over.

A recording that holds statuses but no assignment (the recorder was started
after the formation was set) starts the episode at the first status of the
highest revision the statuses carry; Δ and δ are then FormationSpec's defaults
(0.1 m, 3°), and the report says so.

Only time in flight counts. When the recording holds the drone's telemetry
(:class:`services.report.flight.AirborneTrack`), an assignment made on the
ground starts the episode at the take-off instead (the first telemetry in
flight after it: the controller takes over there), and each status says
whether the drone was in flight (``ErrorSeries.airborne``); the metrics leave
the others out. A flight cut to a window (``--from``) starts the episode no
earlier than the window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from services.report.flight import Flight, StatusTrack
from services.report.metrics import ErrorSeries, Tolerances
from shared.geometry import FormationShape
from shared.models import FormationSpec

NS_PER_S = 1_000_000_000


@dataclass(frozen=True, eq=False)
class Episode:
    """One slave's measured episode."""

    drone: str
    revision: int
    spec: FormationSpec | None
    start_ns: int
    tolerances: Tolerances
    tolerances_from: Literal["assignment", "default"]
    #: Log times of the episode's statuses, ns.
    t_ns: np.ndarray
    series: ErrorSeries

    @property
    def master(self) -> str | None:
        """The body the slave follows, if the assignment is known."""
        return self.spec.master if self.spec is not None else None

    @property
    def shape(self) -> FormationShape | None:
        """The assignment's geometry, for :func:`shared.geometry.goal_segment`."""
        return self.spec.geometry if self.spec is not None else None


def default_tolerances() -> Tolerances:
    """Δ and δ of a FormationSpec that does not set them."""
    fields = FormationSpec.model_fields
    return Tolerances(
        position_m=float(fields["position_tolerance_m"].default),
        yaw_deg=float(fields["yaw_tolerance_deg"].default),
    )


def _empty_track(drone: str) -> StatusTrack:
    return StatusTrack(
        drone=drone,
        t_ns=np.zeros(0, dtype=np.int64),
        distance_m=np.zeros(0),
        theta=np.zeros(0),
        translation=np.zeros((0, 3)),
        states=(),
        revisions=np.zeros(0, dtype=np.int64),
    )


def episode_of(flight: Flight, drone: str) -> Episode:
    """The episode of ``drone`` (a slave of ``flight``)."""
    track = flight.statuses.get(drone) or _empty_track(drone)
    records = flight.assignments.get(drone, [])
    spec: FormationSpec | None = None
    if records:
        revision = max(r.assignment.revision for r in records)
        first = next(r for r in records if r.assignment.revision == revision)
        start_ns, spec = first.t_ns, first.assignment.spec
        tolerances = Tolerances(spec.position_tolerance_m, spec.yaw_tolerance_deg)
        source: Literal["assignment", "default"] = "assignment"
    else:
        revision = int(track.revisions.max()) if len(track) else 0
        matching = np.flatnonzero(track.revisions == revision)
        start_ns = int(track.t_ns[matching[0]]) if matching.size else (flight.first_ns or 0)
        tolerances, source = default_tolerances(), "default"
    if flight.from_ns is not None:
        start_ns = max(start_ns, flight.from_ns)
    air = flight.airborne.get(drone)
    if air is not None:
        takeoff = air.takeoff_at_or_after(start_ns)
        if takeoff is not None:
            start_ns = takeoff

    after = track.t_ns >= start_ns
    keep = after & (track.revisions == revision)
    if not np.any(keep):
        keep = after
    idx = np.flatnonzero(keep)
    t_ns = track.t_ns[idx]
    series = ErrorSeries.of(
        (t_ns - start_ns) / NS_PER_S,
        track.distance_m[idx],
        track.theta[idx],
        track.translation[idx],
        [track.states[i] for i in idx],
        airborne=air.at(t_ns) if air is not None else None,
    )
    return Episode(
        drone=drone,
        revision=revision,
        spec=spec,
        start_ns=start_ns,
        tolerances=tolerances,
        tolerances_from=source,
        t_ns=t_ns,
        series=series,
    )
