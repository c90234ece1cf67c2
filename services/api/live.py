"""The API's Zenoh side: what it hears (poses, telemetry, statuses, liveliness) and
what it says (assignments, commands).

:class:`ZenohLive` is the real one. It opens its session in a background
thread, retrying until the router answers, so that the HTTP side starts at once
and ``/readyz`` says when Zenoh is up. Once up it

* holds the liveliness token ``{prefix}/alive/api/{instance}``;
* subscribes to ``bodies/*/pose``, ``drones/*/telemetry``,
  ``drones/*/formation/status``, ``drones/*/cmd`` (counted, for the commands a
  second of each drone) and to the liveliness tokens ``alive/**``;
* serves the queryable ``formations/**`` from the current assignments, so that
  a controller that starts late gets its assignment by asking;
* republishes every current assignment (``put`` on ``formations/{drone}``).

A cleared assignment is sent as a Zenoh *delete* on ``formations/{drone}``
(``Bus.delete``): an empty FormationAssignment is not a valid model, so a
subscriber sees a sample of kind DELETE and no payload, and the queryable no
longer answers for that drone.

:class:`MemoryLive` has the same interface and no network: it records what
would be sent, and tests feed it what it would have heard.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Generic, Protocol, TypeVar

import zenoh
from pydantic import BaseModel

from shared.bus import Bus, ZenohOptions
from shared.keys import Keys
from shared.models import (
    BodyPose,
    FlightCommand,
    FormationAssignment,
    FormationStatus,
    MocapFrame,
    MocapStatus,
    Telemetry,
)

log = logging.getLogger("wingman.api.live")

M = TypeVar("M", bound=BaseModel)
AssignmentSource = Callable[[], Iterable[FormationAssignment]]


@dataclass(frozen=True)
class Seen(Generic[M]):
    """A message and when this process received it (monotonic ns)."""

    message: M
    received_ns: int

    def age_s(self, now_ns: int) -> float:
        """Seconds since it was received."""
        return max(0.0, (now_ns - self.received_ns) / 1e9)


@dataclass(frozen=True)
class Snapshot:
    """Everything heard, at one instant (``now_ns`` is monotonic)."""

    now_ns: int
    poses: dict[str, Seen[BodyPose]]
    telemetry: dict[str, Seen[Telemetry]]
    statuses: dict[str, Seen[FormationStatus]]
    #: liveliness key -> when it was first seen alive (monotonic ns)
    alive: dict[str, int]
    #: drone -> FlightCommands heard on its command key in the last second
    command_rates: dict[str, float] = field(default_factory=dict)
    #: mocap ingestion's latest status, if any
    mocap: Seen[MocapStatus] | None = None


class LiveState:
    """The latest of every kind of message, by body; fed from callback threads."""

    def __init__(self, clock: Callable[[], int] = time.monotonic_ns) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self._poses: dict[str, Seen[BodyPose]] = {}
        self._telemetry: dict[str, Seen[Telemetry]] = {}
        self._statuses: dict[str, Seen[FormationStatus]] = {}
        self._alive: dict[str, int] = {}
        self._commands: dict[str, deque[int]] = {}
        #: body -> when a MocapFrame last carried it (monotonic ns)
        self._framed: dict[str, int] = {}
        self._mocap: Seen[MocapStatus] | None = None

    def on_pose(self, pose: BodyPose) -> None:
        with self._lock:
            self._poses[pose.body] = Seen(pose, self._clock())

    def on_frame(self, frame: MocapFrame) -> None:
        """Every body of a mocap frame, at once."""
        with self._lock:
            now = self._clock()
            for pose in frame.bodies:
                self._poses[pose.body] = Seen(pose, now)
                self._framed[pose.body] = now

    def framed_recently(self, body: str) -> bool:
        """Whether a frame carried ``body`` within the last :data:`_FRAMED_NS`: its
        per-body pose key then adds nothing."""
        with self._lock:
            framed = self._framed.get(body)
            return framed is not None and self._clock() - framed < _FRAMED_NS

    def on_mocap_status(self, status: MocapStatus) -> None:
        with self._lock:
            self._mocap = Seen(status, self._clock())

    def on_telemetry(self, telemetry: Telemetry) -> None:
        with self._lock:
            self._telemetry[telemetry.drone] = Seen(telemetry, self._clock())

    def on_status(self, status: FormationStatus) -> None:
        with self._lock:
            self._statuses[status.drone] = Seen(status, self._clock())

    def on_command(self, drone: str) -> None:
        """A FlightCommand was heard on ``drone``'s command key (counted, not decoded)."""
        with self._lock:
            heard = self._commands.setdefault(drone, deque())
            heard.append(self._clock())
            _forget_before(heard, heard[-1] - _RATE_WINDOW_NS)

    def on_alive(self, key: str, alive: bool) -> None:
        with self._lock:
            if alive:
                self._alive.setdefault(key, self._clock())
            else:
                self._alive.pop(key, None)

    def clear_alive(self) -> None:
        with self._lock:
            self._alive.clear()

    def snapshot(self) -> Snapshot:
        with self._lock:
            now = self._clock()
            for heard in self._commands.values():
                _forget_before(heard, now - _RATE_WINDOW_NS)
            return Snapshot(
                now_ns=now,
                poses=dict(self._poses),
                telemetry=dict(self._telemetry),
                statuses=dict(self._statuses),
                alive=dict(self._alive),
                command_rates={
                    d: len(heard) * 1e9 / _RATE_WINDOW_NS for d, heard in self._commands.items()
                },
                mocap=self._mocap,
            )


#: the window of :attr:`Snapshot.command_rates`, ns
_RATE_WINDOW_NS = 1_000_000_000
#: a body's pose from a frame this recent makes its per-body pose key redundant, ns
_FRAMED_NS = 500_000_000


def _forget_before(heard: deque[int], oldest_ns: int) -> None:
    while heard and heard[0] < oldest_ns:
        heard.popleft()


class Live(Protocol):
    """What the API needs of the Zenoh side."""

    keys: Keys
    state: LiveState

    @property
    def ready(self) -> bool:
        """Whether the session is up, so that what is sent goes out."""
        ...

    def start(self, assignments: AssignmentSource) -> None:
        """Begin; ``assignments`` gives the current ones, for republishing and the queryable."""
        ...

    def stop(self) -> None:
        """End, closing the session."""
        ...

    def publish_assignment(self, assignment: FormationAssignment) -> None:
        """Put ``assignment`` on its drone's formation key (dropped while not ready)."""
        ...

    def publish_clear(self, drone: str) -> None:
        """Delete the drone's formation key (dropped while not ready)."""
        ...

    def send_command(self, command: FlightCommand) -> None:
        """Put ``command`` on its drone's command key; raises if not ready."""
        ...


@dataclass
class MemoryLive:
    """A Live without a network: records what it sends; tests feed ``state``."""

    keys: Keys = field(default_factory=Keys)
    state: LiveState = field(default_factory=LiveState)
    connected: bool = True
    assignments_put: list[FormationAssignment] = field(default_factory=list)
    clears: list[str] = field(default_factory=list)
    commands: list[FlightCommand] = field(default_factory=list)
    started: bool = False
    source: AssignmentSource | None = None

    @property
    def ready(self) -> bool:
        return self.connected and self.started

    def start(self, assignments: AssignmentSource) -> None:
        self.started = True
        self.source = assignments
        if self.connected:
            self.assignments_put.extend(assignments())

    def stop(self) -> None:
        self.started = False

    def publish_assignment(self, assignment: FormationAssignment) -> None:
        if self.ready:
            self.assignments_put.append(assignment)

    def publish_clear(self, drone: str) -> None:
        if self.ready:
            self.clears.append(drone)

    def send_command(self, command: FlightCommand) -> None:
        if not self.ready:
            raise ConnectionError("not connected")
        self.commands.append(command)


class ZenohLive:
    """The real Live: one Zenoh session, opened in the background."""

    def __init__(
        self, options: ZenohOptions, instance: str, *, retry_interval_s: float = 0.5
    ) -> None:
        self.options = options
        self.instance = instance
        self.keys = Keys(options.prefix)
        self.state = LiveState()
        self._retry_interval_s = retry_interval_s
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._bus: Bus | None = None
        self._ready = False
        self._thread: threading.Thread | None = None
        self._source: AssignmentSource = list
        self._liveliness: object | None = None

    @property
    def ready(self) -> bool:
        return self._ready

    @property
    def bus(self) -> Bus | None:
        """The open bus, once ready."""
        return self._bus if self._ready else None

    def start(self, assignments: AssignmentSource) -> None:
        self._source = assignments
        self._thread = threading.Thread(target=self._connect, name="api-zenoh", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        with self._lock:
            self._ready = False
            bus, self._bus = self._bus, None
            self._liveliness = None
        if bus is not None:
            bus.close()

    def _connect(self) -> None:
        attempt = 0
        while not self._stop.is_set():
            attempt += 1
            bus = Bus(self.options)
            try:
                bus.__enter__()
                self._declare(bus)
            except Exception as err:  # zenoh.ZError mostly; never let the thread die
                bus.close()
                if attempt == 1 or attempt % 20 == 0:
                    log.warning("zenoh not reachable yet (%s); retrying", err)
                self._stop.wait(self._retry_interval_s)
                continue
            with self._lock:
                if self._stop.is_set():
                    bus.close()
                    return
                self._bus = bus
                self._ready = True
            # Read the assignments only after the flag is up, and outside our lock (the
            # source takes the formation service's lock, which is held around publishing):
            # a change made before this read is in it; one made after sees us ready.
            republished = list(self._source())
            for assignment in republished:
                self.publish_assignment(assignment)
            log.info(
                "zenoh session %s up; %d assignment(s) republished",
                bus.zid,
                len(republished),
            )
            return

    def _declare(self, bus: Bus) -> None:
        keys = bus.keys
        bus.alive("api", self.instance)
        # Poses from each MocapFrame, one decode for every body; a per-body pose key is
        # decoded only for a body no frame carries (a script or a replay of poses alone).
        bus.subscribe(keys.mocap_frame(), MocapFrame, self.state.on_frame)
        bus.subscribe(
            keys.body_pose("*"),
            BodyPose,
            self.state.on_pose,
            only=lambda key: not self.state.framed_recently(keys.subject(key, "bodies") or ""),
        )
        bus.subscribe(keys.telemetry("*"), Telemetry, self.state.on_telemetry)
        bus.subscribe(keys.formation_status("*"), FormationStatus, self.state.on_status)
        bus.subscribe(keys.mocap_status(), MocapStatus, self.state.on_mocap_status)

        def on_command(key: str, _payload: bytes) -> None:
            drone = keys.subject(key, "drones")
            if drone is not None:
                self.state.on_command(drone)

        bus.subscribe_raw(keys.command("*"), on_command)
        self._liveliness = bus.watch_alive(self.state.on_alive)
        bus.serve(keys.formation("**"), self._answer)

    def _answer(self, selector: str) -> list[tuple[str, BaseModel]]:
        wanted = zenoh.KeyExpr(selector)
        out: list[tuple[str, BaseModel]] = []
        for assignment in self._source():
            key = self.keys.formation(assignment.drone)
            if wanted.intersects(zenoh.KeyExpr(key)):
                out.append((key, assignment))
        return out

    def _put_assignment(self, bus: Bus, assignment: FormationAssignment) -> None:
        bus.put(self.keys.formation(assignment.drone), assignment)

    def publish_assignment(self, assignment: FormationAssignment) -> None:
        with self._lock:
            if self._bus is not None and self._ready:
                self._put_assignment(self._bus, assignment)

    def publish_clear(self, drone: str) -> None:
        with self._lock:
            if self._bus is not None and self._ready:
                self._bus.delete(self.keys.formation(drone))

    def send_command(self, command: FlightCommand) -> None:
        with self._lock:
            if self._bus is None or not self._ready:
                raise ConnectionError("the Zenoh session is not up")
            self._bus.put(self.keys.command(command.drone), command)
