"""Helpers for the API's tests: fleets, apps, and a real ``wingman api`` process."""

from __future__ import annotations

import contextlib
import json
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from shared.fleet import Fleet
from shared.models import BodyPose
from tests.support.procs import free_port, running, wait_for, wingman_command

TOKEN = "test-token-0123456789abcdef"


def fleet_data(
    *,
    drones: int = 4,
    connect: str | None = None,
    db_path: Path | None = None,
    port: int | None = None,
    control: dict[str, Any] | None = None,
    api: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A fleet file's data: d1..dN, a pointer and a wall marker."""
    data: dict[str, Any] = {
        "drones": [
            {"id": f"d{i}", "address": f"127.0.1.{i}", "start": {"position": [0, 2.0 * i, 0]}}
            for i in range(1, drones + 1)
        ],
        "bodies": [{"id": "pointer"}, {"id": "wall", "marker_span_m": 1.0}],
        "control": {"min_separation_m": 0.5, "max_chain_depth": 8, **(control or {})},
        "api": dict(api or {}),
    }
    if connect is not None:
        data["zenoh"] = {"connect": [connect]}
    if db_path is not None:
        data["api"]["db_path"] = str(db_path)
    if port is not None:
        data["api"]["port"] = port
    return data


def make_fleet(**kw: Any) -> Fleet:
    return Fleet.model_validate(fleet_data(**kw))


def write_fleet(path: Path, **kw: Any) -> Path:
    path.write_text(yaml.safe_dump(fleet_data(**kw)))
    return path


def http(
    method: str,
    url: str,
    body: Any = None,
    token: str | None = None,
    timeout: float = 10.0,
) -> tuple[int, Any]:
    """One request with the standard library; (status, decoded JSON or text)."""
    data = None if body is None else json.dumps(body).encode()
    headers = {"Content-Type": "application/json"} if data is not None else {}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    req = urllib.request.Request(url, data=data, method=method, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            status, raw = resp.status, resp.read().decode()
    except urllib.error.HTTPError as err:
        status, raw = err.code, err.read().decode()
    try:
        return status, json.loads(raw)
    except ValueError:
        return status, raw


def ready(base: str) -> bool:
    with contextlib.suppress(OSError):
        return http("GET", base + "/readyz", timeout=1.0)[0] == 200
    return False


@dataclass
class ApiProcess:
    base: str
    port: int
    log: Path


@contextlib.contextmanager
def api_process(
    tmp_path: Path,
    fleet_file: Path,
    *,
    instance: str = "test",
    token: str | None = TOKEN,
    port: int | None = None,
    extra: tuple[str, ...] = (),
    wait_ready: bool = True,
    env: dict[str, str] | None = None,
) -> Iterator[ApiProcess]:
    """A real ``wingman api`` on a free port, ready (Zenoh up) when the block starts;
    ``env`` adds to its environment."""
    port = port or free_port()
    log = tmp_path / f"api-{port}.log"
    env = {"WINGMAN_API_TOKEN": token or "", **(env or {})}
    command = wingman_command(
        "api", "--config", str(fleet_file), "--port", str(port), "--instance", instance, *extra
    )
    with running(command, env=env, log=log) as proc:
        base = f"http://127.0.0.1:{port}"
        if wait_ready:
            wait_for(
                lambda: ready(base) or proc.poll() is not None, timeout=30, what="the API ready"
            )
            if proc.poll() is not None:
                raise AssertionError(f"wingman api exited: {log.read_text()}")
        yield ApiProcess(base=base, port=port, log=log)


@contextlib.contextmanager
def gateways_alive(endpoint: str, base: str, drones: tuple[str, ...]) -> Iterator[None]:
    """Hold the gateway tokens of ``drones`` on the router at ``endpoint`` (so that the API
    at ``base`` sends them commands) until the block ends; it starts once the API has
    heard them."""
    from shared.bus import Bus, ZenohOptions

    with Bus(ZenohOptions(connect=(endpoint,))) as bus:
        for drone in drones:
            bus.alive("gateway", drone)

        def heard() -> bool:
            services = http("GET", base + "/api/v1/fleet")[1]["services"]
            return {s["id"] for s in services if s["role"] == "gateway"} >= set(drones)

        wait_for(heard, what=f"the API hears the gateway tokens of {', '.join(drones)}")
        yield


@dataclass
class Harness:
    """A running app (lifespan started): its client, its Live, its fleet and settings."""

    client: Any  # fastapi.testclient.TestClient
    live: Any  # services.api.live.Live
    fleet: Fleet
    settings: Any  # services.api.settings.ApiSettings

    def auth(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.settings.token}"} if self.settings.token else {}


@contextlib.contextmanager
def app_harness(
    db_path: Path,
    *,
    fleet: Fleet | None = None,
    token: str | None = None,
    live: Any = None,
    gateways: bool = True,
    **settings: Any,
) -> Iterator[Harness]:
    """The app on ``fleet`` with its db at ``db_path``; a MemoryLive unless ``live`` is given.

    With ``gateways`` (the default) the MemoryLive made here has heard every drone's
    gateway token, so that commands are sent; without, none.
    """
    from fastapi.testclient import TestClient

    from services.api.app import create_app
    from services.api.live import MemoryLive
    from services.api.settings import ApiSettings

    fleet = fleet or make_fleet()
    the_live = live if live is not None else MemoryLive()
    if gateways and live is None:
        for drone in fleet.drones:
            the_live.state.on_alive(the_live.keys.alive("gateway", drone.id), True)
    config = ApiSettings(db_path=db_path, token=token, **settings)
    app = create_app(fleet, config, live=the_live)
    with TestClient(app) as client:
        yield Harness(client=client, live=the_live, fleet=fleet, settings=config)


def problems(response: Any, status: int) -> list[tuple[tuple[Any, ...], str, str]]:
    """Check ``response`` has ``status`` and the error shape; its (loc, msg, type) triples."""
    assert response.status_code == status, (response.status_code, response.text)
    body = response.json()
    assert set(body) == {"detail"} and isinstance(body["detail"], list) and body["detail"]
    out = []
    for item in body["detail"]:
        assert set(item) == {"loc", "msg", "type"}, item
        out.append((tuple(item["loc"]), item["msg"], item["type"]))
    return out


def pose(body: str, seq: int = 1) -> BodyPose:
    return BodyPose(
        body=body,
        frame_seq=seq,
        stamp_ns=seq,
        position=(1.0, 2.0, 1.5),
        quaternion=(0.0, 0.0, 0.0, 1.0),
        yaw=0.0,
        segment=((1.0, 1.75, 1.5), (1.0, 2.25, 1.5)),
        tracked=True,
        quality="ok",
    )
