"""Flight commands from the API: one FlightCommand with source 'api' per drone.

A command is sent before it is logged: an emergency must go out even if the
audit write fails (that failure is logged). A command that cannot be sent
because Zenoh is down raises NotConnectedError and is not reported as sent.
Nor is one to a drone that nothing would fly: a drone whose gateway holds no
liveliness token (``alive/gateway/{drone}``) is refused with GatewayDownError,
one whose latest telemetry says the link is lost with LinkLostError. A fleet
command goes to every drone that can take it and names the others; only when
none can is it refused as a whole.

``seq`` rises by one per command to a drone. It starts at the wall-clock
milliseconds of the API's start, so that it keeps rising across restarts of
the API and a receiver that drops stale sequence numbers never drops ours.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

from services.api.errors import (
    GatewayDownError,
    LinkLostError,
    Loc,
    NotConnectedError,
    StoreWriteError,
    UnavailableError,
    UnknownDroneError,
    raise_all,
)
from services.api.live import Live, Snapshot
from services.api.metrics import ApiMetrics
from services.api.store import Store
from shared.fleet import Fleet
from shared.models import FlightCommand, FlightMode

log = logging.getLogger("wingman.api.commands")

SOURCE = "api"


@dataclass(frozen=True)
class Sent:
    """What a command to several drones did: the commands sent, and the drones refused."""

    commands: list[FlightCommand]
    refused: list[UnavailableError]


class CommandService:
    """Sends FlightCommands to the fleet's drones."""

    def __init__(
        self,
        fleet: Fleet,
        live: Live,
        store: Store,
        metrics: ApiMetrics,
        *,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self._drones = [d.id for d in fleet.drones]
        self._live = live
        self._store = store
        self._metrics = metrics
        self._clock = clock
        self._lock = threading.Lock()
        start = clock() // 1_000_000
        self._seq = dict.fromkeys(self._drones, start)

    def send(self, drone: str, mode: FlightMode, *, actor: str) -> FlightCommand:
        """Send ``mode`` to one drone."""
        if drone not in self._drones:
            raise UnknownDroneError(drone, self._drones)
        done = self._send_many([drone], mode, actor=actor, loc_of=lambda _: ("path", "drone"))
        raise_all(done.refused)
        return done.commands[0]

    def send_all(self, mode: FlightMode, *, actor: str) -> Sent:
        """Send ``mode`` to every drone of the fleet that can take it; refused if none can."""
        done = self._send_many(self._drones, mode, actor=actor, loc_of=lambda d: ("fleet", d))
        if not done.commands:
            raise_all(done.refused)
        return done

    def refusal(
        self, drone: str, mode: FlightMode, snap: Snapshot, loc: Loc = ("path", "drone")
    ) -> UnavailableError | None:
        """Why nothing would fly a command to ``drone`` now, or None if something would."""
        if self._live.keys.alive("gateway", drone) not in snap.alive:
            return GatewayDownError(drone, mode, loc)
        telemetry = snap.telemetry.get(drone)
        if telemetry is not None and telemetry.message.link == "lost":
            return LinkLostError(drone, mode, loc)
        return None

    def _send_many(
        self, drones: list[str], mode: FlightMode, *, actor: str, loc_of: Callable[[str], Loc]
    ) -> Sent:
        if not self._live.ready:
            raise NotConnectedError(f"send '{mode}'")
        sent: list[FlightCommand] = []
        failed: list[str] = []
        refused: list[UnavailableError] = []
        batch = uuid.uuid4().hex
        snap = self._live.state.snapshot()
        for drone in drones:
            why = self.refusal(drone, mode, snap, loc_of(drone))
            if why is not None:
                refused.append(why)
                continue
            with self._lock:
                self._seq[drone] += 1
                command = FlightCommand(
                    drone=drone,
                    seq=self._seq[drone],
                    stamp_ns=self._clock(),
                    mode=mode,
                    source=SOURCE,
                )
            try:
                self._live.send_command(command)
            except ConnectionError:
                failed.append(drone)
                continue
            sent.append(command)
            self._metrics.commands.labels(mode).inc()
            try:
                self._store.record_command(
                    drone=drone,
                    command=command.model_dump(mode="json"),
                    actor=actor,
                    at_ns=command.stamp_ns,
                    batch=batch,
                )
            except StoreWriteError as err:
                log.error("'%s' sent to %s but not logged: %s", mode, drone, err)
        if failed:
            log.error("'%s' not sent to %s: the Zenoh session went down", mode, ", ".join(failed))
            if not sent:
                raise NotConnectedError(f"send '{mode}'")
        return Sent(sent, refused)
