"""The fleet as a user scripts it, over the REST API.

Group calls and single-drone calls share their names::

    from services.client.swarm import Swarm

    swarm = Swarm("http://127.0.0.1:8000")
    swarm.takeoff()                                  # every drone
    swarm["d2"].follow("d1", shape="square")         # one drone
    swarm.assign({"d1": FormationSpec(master="pointer", shape="rectangle", distance_m=2.0)})
    swarm.wait_converged(timeout_s=20)
    swarm.land()

The same script flies simulated and real drones: which one depends only on what
`wingman up` started (``--sim`` or not), never on this code.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from services.client.http import DEFAULT_URL, ApiClient
from shared.models import FormationAssignment, FormationShapeName, FormationSpec


class Drone:
    """One drone of the fleet."""

    def __init__(self, api: ApiClient, ident: str) -> None:
        self.api = api
        self.id = ident

    def __repr__(self) -> str:
        return f"Drone({self.id!r})"

    def _command(self, action: str) -> None:
        self.api.post(f"/api/v1/drones/{self.id}/{action}")

    def takeoff(self) -> None:
        """Take off (to about 1 m)."""
        self._command("takeoff")

    def land(self) -> None:
        """Land where it is."""
        self._command("land")

    def hover(self) -> None:
        """Hold position."""
        self._command("hover")

    def emergency(self) -> None:
        """Cut the motors at once."""
        self._command("emergency")

    def reset(self) -> None:
        """Leave the emergency state."""
        self._command("reset")

    def follow(
        self, master: str, shape: FormationShapeName = "rectangle", **spec: Any
    ) -> FormationAssignment:
        """Hold ``shape`` behind ``master``; ``spec`` takes FormationSpec fields (distance_m, m)."""
        body = FormationSpec(master=master, shape=shape, **spec).model_dump(mode="json")
        return FormationAssignment.model_validate(
            self.api.put(f"/api/v1/formations/{self.id}", body)
        )

    def clear(self) -> None:
        """Stop following; the drone holds where it is."""
        self.api.delete(f"/api/v1/formations/{self.id}")

    def status(self) -> dict[str, Any]:
        """What the API knows of it: config, pose, telemetry, formation status, services."""
        return dict(self.api.get(f"/api/v1/drones/{self.id}"))

    def _telemetry(self) -> dict[str, Any]:
        return (self.status().get("telemetry") or {}).get("message") or {}

    def linked(self) -> bool:
        """Whether its gateway hears it and has configured it (the latest telemetry's link
        and config are ok; the gateway refuses take-off before)."""
        telemetry = self._telemetry()
        return telemetry.get("link") == "ok" and telemetry.get("config") == "ok"

    def flying(self) -> bool:
        """Whether its latest telemetry says it is flying with the link up."""
        telemetry = self._telemetry()
        return bool(telemetry.get("flying")) and telemetry.get("link") == "ok"

    def converged(self) -> bool:
        """Whether its latest formation status says it holds its formation."""
        status = (self.status().get("formation_status") or {}).get("message") or {}
        return bool(status.get("converged"))

    def wait_flying(self, timeout_s: float = 15.0) -> bool:
        """Wait until it flies; False after ``timeout_s`` s."""
        return _wait(self.flying, timeout_s)

    def wait_converged(self, timeout_s: float = 30.0) -> bool:
        """Wait until it holds its formation; False after ``timeout_s`` s."""
        return _wait(self.converged, timeout_s)


class Swarm:
    """Every drone of the fleet; each call acts on all of them."""

    def __init__(
        self, url: str = DEFAULT_URL, token: str | None = None, *, actor: str = "script"
    ) -> None:
        self.api = ApiClient(url, token, actor=actor)
        fleet = self.api.get("/api/v1/fleet")
        self.drones = {d["id"]: Drone(self.api, d["id"]) for d in fleet["drones"]}

    def __getitem__(self, ident: str) -> Drone:
        return self.drones[ident]

    def __iter__(self) -> Iterator[Drone]:
        return iter(self.drones.values())

    def takeoff(self) -> None:
        """Every drone takes off."""
        for drone in self:
            drone.takeoff()

    def land(self) -> None:
        """Every drone lands."""
        self.api.post("/api/v1/fleet/land")

    def hover(self) -> None:
        """Every drone holds position."""
        self.api.post("/api/v1/fleet/hover")

    def emergency(self) -> None:
        """Every drone cuts its motors."""
        self.api.post("/api/v1/fleet/emergency")

    def reset(self) -> None:
        """Every drone leaves the emergency state."""
        for drone in self:
            drone.reset()

    def assign(
        self,
        specs: Mapping[str, FormationSpec | None],
        *,
        dry_run: bool = False,
        replace: bool = False,
    ) -> dict[str, Any]:
        """Apply formations (None clears one) all at once, or not at all."""
        body = [
            {"drone": d, "spec": None if s is None else s.model_dump(mode="json")}
            for d, s in specs.items()
        ]
        return dict(self.api.put("/api/v1/formations", body, dry_run=dry_run, replace=replace))

    def formations(self) -> dict[str, Any]:
        """The formation graph: roots, chains, assignments."""
        return dict(self.api.get("/api/v1/formations"))

    def status(self) -> list[dict[str, Any]]:
        """What the API knows of every drone."""
        return list(self.api.get("/api/v1/drones"))

    def wait_linked(self, timeout_s: float = 30.0) -> bool:
        """Wait until every drone's gateway hears it and has configured it."""
        return _wait(lambda: all(d.linked() for d in self), timeout_s)

    def wait_flying(self, timeout_s: float = 15.0, *, retry_s: float | None = None) -> bool:
        """Wait until every drone flies; with ``retry_s``, tell those still landed to take
        off again that often (a command sent before a gateway listened is lost)."""
        if retry_s is None:
            return _wait(lambda: all(d.flying() for d in self), timeout_s)
        deadline = time.monotonic() + timeout_s
        while True:
            landed = [d for d in self if not d.flying()]
            if not landed:
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            for drone in landed:
                drone.takeoff()
            if _wait(lambda: all(d.flying() for d in self), min(retry_s, left)):
                return True

    def wait_converged(self, timeout_s: float = 30.0, drones: list[str] | None = None) -> bool:
        """Wait until every assigned drone (or those named) holds its formation."""
        names = drones or list(self.formations()["assignments"])
        return _wait(lambda: all(self[n].converged() for n in names), timeout_s)


def _wait(condition: Callable[[], bool], timeout_s: float, poll_s: float = 0.2) -> bool:
    deadline = time.monotonic() + timeout_s
    while True:
        if condition():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)
