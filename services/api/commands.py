"""Flight commands from the API: one FlightCommand with source 'api' per drone.

A command is sent before it is logged: an emergency must go out even if the
audit write fails (that failure is logged). A command that cannot be sent
because Zenoh is down raises NotConnectedError and is not reported as sent.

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

from services.api.errors import NotConnectedError, StoreWriteError, UnknownDroneError
from services.api.live import Live
from services.api.metrics import ApiMetrics
from services.api.store import Store
from shared.fleet import Fleet
from shared.models import FlightCommand, FlightMode

log = logging.getLogger("wingman.api.commands")

SOURCE = "api"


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
        return self._send_many([drone], mode, actor=actor)[0]

    def send_all(self, mode: FlightMode, *, actor: str) -> list[FlightCommand]:
        """Send ``mode`` to every drone of the fleet."""
        return self._send_many(self._drones, mode, actor=actor)

    def _send_many(self, drones: list[str], mode: FlightMode, *, actor: str) -> list[FlightCommand]:
        if not self._live.ready:
            raise NotConnectedError(f"send '{mode}'")
        sent: list[FlightCommand] = []
        failed: list[str] = []
        batch = uuid.uuid4().hex
        for drone in drones:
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
        return sent
