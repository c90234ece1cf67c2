"""The live page in a real Chromium, over a real `wingman up --sim` graph.

One graph (an isolated fleet of its own ports) serves every test of the module; the
tests run in this order on one worker (``xdist_group``; ``make test`` runs
``--dist loadgroup``). The drones are flying, d1 follows the pointer and d3 follows
d1; d2 hovers on its own until a test lands it.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib import image
from websockets.sync.client import connect

from services.client.swarm import Swarm
from shared.bus import Bus, ZenohOptions
from shared.fleet import Fleet
from shared.models import SimTruth
from tests.support.api import http
from tests.support.browser import chromium
from tests.support.fleets import ps, up_sim
from tests.support.procs import wait_for

pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("live_page")]

BODIES = ("d1", "d2", "d3", "pointer")


class Truth:
    """The simulator's latest SimTruth, by body."""

    def __init__(self) -> None:
        self.bodies: dict[str, Any] = {}
        self.lock = threading.Lock()

    def __call__(self, truth: SimTruth) -> None:
        with self.lock:
            self.bodies = {b.body: b for b in truth.bodies}

    def z(self, body: str) -> float | None:
        with self.lock:
            found = self.bodies.get(body)
        return None if found is None else found.position[2]


@dataclass
class Graph:
    fleet: Fleet
    env: dict[str, str]
    url: str
    swarm: Swarm
    truth: Truth
    log: Path


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    tmp = tmp_path_factory.mktemp("live-page")
    with up_sim(tmp) as (fleet, env, _up):
        url = f"http://127.0.0.1:{fleet.api.port}"
        log = tmp / "up.log"
        swarm = wait_for(lambda: _swarm(url), timeout=90, interval=0.5, what="the API")
        truth = Truth()
        with Bus(ZenohOptions(connect=tuple(fleet.zenoh.connect))) as bus:
            bus.subscribe(bus.keys.sim_truth(), SimTruth, truth)
            assert swarm.wait_linked(timeout_s=60), log.read_text()[-3000:]
            assert swarm.wait_flying(timeout_s=40, retry_s=3.0), log.read_text()[-3000:]
            swarm["d1"].follow("pointer", shape="square", master_span_m=1.0)
            swarm["d3"].follow(
                "d1",
                shape="trapezoid",
                master_span_m=1.0,
                slave_span_m=0.6,
                distance_m=1.0,
                side="left",
            )
            yield Graph(fleet, env, url, swarm, truth, log)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with chromium() as b:
        yield b


@pytest.fixture
def page(browser: Any, graph: Graph) -> Iterator[Any]:
    """The page, live (every body on the map); fails on any error in its scripts."""
    errors: list[str] = []
    tab = browser.new_page(viewport={"width": 1600, "height": 900})
    tab.on("pageerror", lambda err: errors.append(str(err)))
    tab.goto(graph.url + "/")
    for body in BODIES:
        tab.wait_for_selector(f'[data-body="{body}"]', state="attached", timeout=20_000)
    tab.wait_for_selector("body[data-stream='up']", state="attached", timeout=20_000)
    yield tab
    tab.close()
    assert errors == [], errors


def _swarm(url: str) -> Swarm | None:
    try:
        return Swarm(url)
    except Exception:  # the API is not up yet
        return None


def shown(page: Any) -> dict[str, dict[str, float]]:
    """Each body's data-x/y/z/yaw on the map."""
    return page.eval_on_selector_all(
        "[data-body]",
        """els => Object.fromEntries(els.map(e => [e.dataset.body, {
            x: +e.dataset.x, y: +e.dataset.y, z: +e.dataset.z, yaw: +e.dataset.yaw,
            seq: +e.dataset.frameSeq}]))""",
    )


def api_poses(url: str) -> dict[str, dict[str, Any]]:
    """The API's latest pose of every body, from the first frame of its stream."""
    ws_url = url.replace("http://", "ws://") + "/api/v1/stream"
    with connect(ws_url, open_timeout=10) as ws:
        poses: dict[str, dict[str, Any]] = {}
        deadline = time.monotonic() + 5
        while not set(BODIES) <= set(poses) and time.monotonic() < deadline:
            frame = json.loads(ws.recv(timeout=5))
            poses |= {p["body"]: p for p in frame["poses"]}
    return poses


def test_the_map_shows_every_body_within_5_cm_of_the_apis_pose(graph: Graph, page: Any) -> None:
    def close_enough() -> list[str] | None:
        on_page = shown(page)
        of_api = api_poses(graph.url)
        off = []
        for body in BODIES:
            x, y, z = of_api[body]["position"]
            mine = on_page[body]
            miss = math.dist((x, y, z), (mine["x"], mine["y"], mine["z"]))
            yaw_miss = abs(math.remainder(of_api[body]["yaw"] - mine["yaw"], math.tau))
            if miss > 0.05 or yaw_miss > 0.1:
                off.append(f"{body}: {miss:.3f} m, {yaw_miss:.3f} rad")
        return None if off else list(BODIES)

    # the drones move: both reads are a few frames apart, so allow a few tries
    wait_for(lambda: close_enough(), timeout=15, interval=0.2, what="the map on the API's poses")
    rows = page.eval_on_selector_all("tr[data-drone]", "els => els.map(e => e.dataset.drone)")
    assert rows == ["d1", "d2", "d3"]
    for drone in rows:
        buttons = page.eval_on_selector_all(
            f'[data-drone="{drone}"] button[data-command]', "els => els.map(e => e.textContent)"
        )
        assert buttons == ["Take off", "Land", "Hover", "Emergency"]


def test_the_page_is_live_at_10_hz_or_more(page: Any) -> None:
    def frames() -> int:
        return int(page.get_attribute("body", "data-frames"))

    first, start = frames(), time.monotonic()
    time.sleep(2.0)
    rate = (frames() - first) / (time.monotonic() - start)
    assert rate >= 10, f"{rate:.1f} frames a second"


def test_land_on_d2_lands_d2(graph: Graph, page: Any) -> None:
    assert (graph.truth.z("d2") or 0.0) > 0.5  # flying
    page.click('[data-drone="d2"] button[data-command="land"]')
    page.wait_for_selector("#notice.ok", timeout=5000)
    assert "d2: land sent" in page.inner_text("#notice")

    def landed() -> bool:
        z = graph.truth.z("d2")
        return z is not None and z < 0.05

    wait_for(landed, timeout=30, interval=0.1, what="d2 landed (sim truth)")
    assert (graph.truth.z("d1") or 0.0) > 0.5 and (graph.truth.z("d3") or 0.0) > 0.5
    wait_for(
        lambda: page.inner_text('[data-drone="d2"] td[data-column="flying"]') == "no",
        timeout=10,
        what="the table shows d2 landed",
    )


def test_an_invalid_formation_shows_the_apis_422_at_its_field(graph: Graph, page: Any) -> None:
    page.select_option("#editor [name=drone]", "d2")
    page.select_option("#editor [name=master]", "pointer")
    page.select_option("#editor [name=shape]", "square")
    page.fill("#editor [name=master_span_m]", "1")
    page.fill("#editor [name=distance_m]", "2")
    page.fill("#editor [name=slave_span_m]", "1")
    page.click("#preview-button")
    error = page.wait_for_selector('[data-error-for="distance_m"]:not(:empty)', timeout=5000)
    status, body = http(
        "PUT",
        graph.url + "/api/v1/formations/d2?dry_run=true",
        {"master": "pointer", "shape": "square", "master_span_m": 1.0, "distance_m": 2.0},
    )
    assert status == 422
    [item] = body["detail"]
    assert item["loc"] == ["body", "distance_m"] and error.inner_text() == item["msg"]
    assert page.inner_text('[data-error-for="shape"]') == ""
    # a valid one is previewed on the map, and nothing is changed (d1 holds the left)
    page.fill("#editor [name=distance_m]", "1")
    page.select_option("#editor [name=side]", "right")
    page.click("#preview-button")
    page.wait_for_selector('#preview [data-goal="d2"]', state="attached", timeout=5000)
    assert page.inner_text('[data-error-for="distance_m"]') == ""
    assert "d2" not in graph.swarm.formations()["assignments"]


def test_a_screenshot_of_the_page_is_not_blank(page: Any, tmp_path: Path) -> None:
    page.wait_for_selector('#goals [data-goal="d3"]', state="attached", timeout=10_000)
    path = tmp_path / "live.png"
    page.screenshot(path=str(path))
    pixels = image.imread(path)[..., :3]
    colours = np.unique((pixels * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert pixels.shape[:2] == (900, 1600)
    assert len(colours) > 50 and float(pixels.std()) > 0.05, (len(colours), pixels.std())


def test_after_the_api_is_killed_and_restarted_the_page_is_live_again(
    graph: Graph, page: Any
) -> None:
    before = ps(graph.env)["services"]["api"]
    os.kill(before["pid"], signal.SIGKILL)
    page.wait_for_selector("#stream-down:not([hidden])", timeout=10_000)
    assert "Stream down" in page.inner_text("#stream-down")
    seq = shown(page)["pointer"]["seq"]
    wait_for(
        lambda: (
            ps(graph.env).get("services", {}).get("api", {}).get("pid") not in (None, before["pid"])
        ),
        timeout=30,
        interval=0.2,
        what="the launcher restarts the API",
    )
    page.wait_for_selector("#stream-down", state="hidden", timeout=30_000)
    wait_for(lambda: shown(page)["pointer"]["seq"] > seq, timeout=10, what="new poses on the map")


def test_emergency_stop_all_needs_its_confirmation(graph: Graph, page: Any) -> None:
    def emergencies() -> list[dict[str, Any]]:
        audit = http("GET", graph.url + "/api/v1/audit?limit=50")[1]
        return [e for e in audit if e["action"] == "command" and e["new"]["mode"] == "emergency"]

    page.click("#emergency-all")
    dialog = page.wait_for_selector("#confirm[open]", timeout=5000)
    assert "Emergency stop all" in dialog.inner_text()
    page.click("#confirm-cancel")
    page.wait_for_selector("#confirm", state="hidden", timeout=5000)
    assert emergencies() == []
    assert (graph.truth.z("d1") or 0.0) > 0.5
    # confirmed, it goes to every drone
    page.click("#emergency-all")
    page.wait_for_selector("#confirm[open]", timeout=5000)
    page.click("#confirm-ok")
    page.wait_for_selector("#notice.ok", timeout=5000)
    assert "emergency sent to d1, d2, d3" in page.inner_text("#notice")
    assert sorted(e["drone"] for e in emergencies()) == ["d1", "d2", "d3"]
