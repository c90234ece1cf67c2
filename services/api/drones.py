"""What the API knows of each drone: its configuration and what it last heard."""

from __future__ import annotations

from collections.abc import Callable

from services.api.errors import UnknownDroneError
from services.api.live import Snapshot
from services.api.schemas import (
    DroneOut,
    FleetOut,
    PoseSeen,
    ServiceOut,
    StatusSeen,
    TelemetrySeen,
)
from shared.fleet import Fleet
from shared.keys import Keys
from shared.models import FormationAssignment


def services_in(snapshot: Snapshot, keys: Keys, ident: str | None = None) -> list[ServiceOut]:
    """The liveliness tokens ``{prefix}/alive/{role}/{id}`` alive now (only ``ident``'s, if set)."""
    out: list[ServiceOut] = []
    for key, since_ns in sorted(snapshot.alive.items()):
        token = keys.parse_alive(key)
        if token is None:
            continue
        role, token_id = token
        if ident is not None and token_id != ident:
            continue
        out.append(
            ServiceOut(
                role=role,
                id=token_id,
                key=key,
                alive_for_s=max(0.0, (snapshot.now_ns - since_ns) / 1e9),
            )
        )
    return out


class DroneService:
    """Builds the drone views from the fleet file, the live state and the assignments."""

    def __init__(
        self,
        fleet: Fleet,
        keys: Keys,
        snapshot: Callable[[], Snapshot],
        ready: Callable[[], bool],
        assignment_of: Callable[[str], FormationAssignment | None],
    ) -> None:
        self.fleet = fleet
        self._keys = keys
        self._snapshot = snapshot
        self._ready = ready
        self._assignment_of = assignment_of

    def all(self) -> list[DroneOut]:
        snap = self._snapshot()
        return [self._view(d.id, snap) for d in self.fleet.drones]

    def one(self, drone: str) -> DroneOut:
        if drone not in {d.id for d in self.fleet.drones}:
            raise UnknownDroneError(drone, [d.id for d in self.fleet.drones])
        return self._view(drone, self._snapshot())

    def fleet_view(self, *, token_required: bool) -> FleetOut:
        return FleetOut(
            drones=list(self.fleet.drones),
            bodies=list(self.fleet.bodies),
            services=services_in(self._snapshot(), self._keys),
            zenoh_ready=self._ready(),
            control=self.fleet.control,
            token_required=token_required,
        )

    def _view(self, drone: str, snap: Snapshot) -> DroneOut:
        pose = snap.poses.get(drone)
        telemetry = snap.telemetry.get(drone)
        status = snap.statuses.get(drone)
        now = snap.now_ns
        return DroneOut(
            id=drone,
            config=self.fleet.drone(drone),
            pose=PoseSeen(message=pose.message, age_s=pose.age_s(now)) if pose else None,
            telemetry=TelemetrySeen(message=telemetry.message, age_s=telemetry.age_s(now))
            if telemetry
            else None,
            formation_status=StatusSeen(message=status.message, age_s=status.age_s(now))
            if status
            else None,
            formation=self._assignment_of(drone),
            services=services_in(snap, self._keys, drone),
        )
