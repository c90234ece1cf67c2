"""A scripted world for controller tests: poses, telemetry and assignments over real Zenoh.

The test owns a :class:`FakeWorld`: it publishes, as mocap ingestion does, a
``MocapFrame`` with every visible body and then each body's ``BodyPose`` at a
mocap rate from a background thread (positions set by the test, no dynamics),
the drone's ``Telemetry``, and assignments; and it records every
``FlightCommand`` and ``FormationStatus`` that comes back, with the monotonic
time each arrived.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

from pydantic import BaseModel

from shared.bus import Bus, Publisher
from shared.geometry import SegmentAxis, segment_from_pose
from shared.models import (
    BodyPose,
    FlightCommand,
    FormationAssignment,
    FormationSpec,
    FormationStatus,
    MocapFrame,
    Telemetry,
)


@dataclass
class Body:
    """A body the fake mocap publishes."""

    position: tuple[float, float, float]
    yaw: float
    span_m: float = 0.5
    axis: SegmentAxis = "+x"
    tracked: bool = True
    visible: bool = True
    """False: the body is left out of the frames altogether."""
    segment: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    """Overrides the segment computed from position and yaw (for degenerate input)."""


@dataclass
class Received:
    """What came back, with the monotonic arrival time (ns)."""

    commands: list[tuple[int, FlightCommand]] = field(default_factory=list)
    statuses: list[tuple[int, FormationStatus]] = field(default_factory=list)


class FakeWorld:
    """Fake mocap + telemetry + API for one or more controllers.

    Args:
        bus: the test's session.
        rate_hz: mocap frames per second.
    """

    def __init__(self, bus: Bus, rate_hz: float = 100.0) -> None:
        self.bus = bus
        self.rate_hz = rate_hz
        self.bodies: dict[str, Body] = {}
        self.flying: dict[str, bool] = {}
        self.frame_seq = 0
        self.sent_frames: dict[int, int] = {}
        """frame_seq -> monotonic ns it was published."""
        self.mocap_on = True
        self.got = Received()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._revision: dict[str, int] = {}
        self._assigned: dict[str, FormationAssignment] = {}
        self._threads: list[threading.Thread] = []
        bus.subscribe(bus.keys.command("*"), FlightCommand, self._on_cmd)
        bus.subscribe(bus.keys.formation_status("*"), FormationStatus, self._on_status)
        # Like the API: a queryable for controllers that start after the put.
        bus.serve(
            bus.keys.formation("*"),
            lambda _sel: [(bus.keys.formation(d), a) for d, a in list(self._assigned.items())],
        )

    # ------------------------------------------------------------------ records

    def _on_cmd(self, cmd: FlightCommand) -> None:
        with self._lock:
            self.got.commands.append((time.monotonic_ns(), cmd))

    def _on_status(self, st: FormationStatus) -> None:
        with self._lock:
            self.got.statuses.append((time.monotonic_ns(), st))

    def commands(self, drone: str, since_ns: int = 0) -> list[FlightCommand]:
        """Commands to ``drone`` that arrived after ``since_ns``."""
        with self._lock:
            return [c for t, c in self.got.commands if c.drone == drone and t >= since_ns]

    def timed_commands(self, drone: str, since_ns: int = 0) -> list[tuple[int, FlightCommand]]:
        """(arrival ns, command) to ``drone`` after ``since_ns``."""
        with self._lock:
            return [(t, c) for t, c in self.got.commands if c.drone == drone and t >= since_ns]

    def statuses(self, drone: str, since_ns: int = 0) -> list[FormationStatus]:
        """Statuses of ``drone`` that arrived after ``since_ns``."""
        with self._lock:
            return [s for t, s in self.got.statuses if s.drone == drone and t >= since_ns]

    def last_status(self, drone: str) -> FormationStatus | None:
        """The latest status of ``drone``."""
        got = self.statuses(drone)
        return got[-1] if got else None

    # ------------------------------------------------------------------ inputs

    def assign(self, drone: str, spec: FormationSpec) -> FormationAssignment:
        """Put a new assignment revision for ``drone``."""
        rev = self._revision.get(drone, 0) + 1
        self._revision[drone] = rev
        a = FormationAssignment(
            drone=drone, revision=rev, spec=spec, assigned_at_ns=time.time_ns(), assigned_by="test"
        )
        self._assigned[drone] = a
        self.bus.put(self.bus.keys.formation(drone), a)
        return a

    def clear(self, drone: str) -> None:
        """Delete ``drone``'s assignment key."""
        self._assigned.pop(drone, None)
        self.bus.delete(self.bus.keys.formation(drone))

    def pose(self, name: str, seq: int, stamp_ns: int) -> BodyPose:
        b = self.bodies[name]
        if b.segment is not None:
            seg = b.segment
        else:
            s = segment_from_pose(b.position, b.yaw, b.span_m, b.axis)
            seg = (tuple(s[0]), tuple(s[1]))
        return BodyPose(
            body=name,
            frame_seq=seq,
            stamp_ns=stamp_ns,
            position=b.position,
            quaternion=(0.0, 0.0, math.sin(b.yaw / 2), math.cos(b.yaw / 2)),
            yaw=b.yaw,
            segment=seg,
            tracked=b.tracked,
            quality="ok" if b.tracked else "stale",
        )

    # ------------------------------------------------------------------ threads

    def start(self) -> FakeWorld:
        """Start publishing poses and telemetry."""
        for target in (self._run_mocap, self._run_telemetry):
            t = threading.Thread(target=target, daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def stop(self) -> None:
        """Stop publishing."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2)

    def _run_mocap(self) -> None:
        period = 1.0 / self.rate_hz
        pubs: dict[str, Publisher[BaseModel]] = {}
        frames = self.bus.publisher(self.bus.keys.mocap_frame())
        next_t = time.monotonic()
        while not self._stop.is_set():
            next_t += period
            if self.mocap_on:
                with self._lock:
                    self.frame_seq += 1
                    seq = self.frame_seq
                    names = [n for n, b in self.bodies.items() if b.visible]
                stamp = time.time_ns()
                self.sent_frames[seq] = time.monotonic_ns()
                poses = [self.pose(name, seq, stamp) for name in names]
                frames.put(MocapFrame(frame_seq=seq, stamp_ns=stamp, source="fake", bodies=poses))
                for pose in poses:
                    if pose.body not in pubs:
                        pubs[pose.body] = self.bus.publisher(self.bus.keys.body_pose(pose.body))
                    pubs[pose.body].put(pose)
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_t = time.monotonic()

    def _run_telemetry(self) -> None:
        while not self._stop.wait(0.05):
            for drone, flying in list(self.flying.items()):
                self.bus.put(
                    self.bus.keys.telemetry(drone),
                    Telemetry(drone=drone, stamp_ns=time.time_ns(), link="ok", flying=flying),
                )
