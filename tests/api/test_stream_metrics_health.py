"""The WebSocket stream, /metrics, /healthz and /readyz."""

from __future__ import annotations

import itertools
from typing import Any

from services.api.live import MemoryLive
from shared.models import FormationStatus, Telemetry
from tests.support.api import Harness, pose


def test_the_stream_sends_what_changed_coalesced(api: Harness) -> None:
    state = api.live.state
    for seq in range(1, 51):
        state.on_pose(pose("d1", seq))
    state.on_telemetry(Telemetry(drone="d2", stamp_ns=5, link="ok"))
    with api.client.websocket_connect("/api/v1/stream") as ws:
        first = ws.receive_json()
        assert first["type"] == "frame"
        # fifty poses of d1 arrived before the frame: only the latest is sent
        assert [p["frame_seq"] for p in first["poses"]] == [50]
        assert [t["drone"] for t in first["telemetry"]] == ["d2"] and first["statuses"] == []
        state.on_status(FormationStatus(drone="d3", stamp_ns=9, revision=2, state="tracking"))
        second = ws.receive_json()
        # nothing that was already sent is sent again
        assert second["poses"] == [] and second["telemetry"] == []
        assert second["statuses"][0]["revision"] == 2


def test_the_stream_is_rate_limited(make_api: Any) -> None:
    with make_api(stream_rate_hz=20.0) as api:
        state = api.live.state
        with api.client.websocket_connect("/api/v1/stream") as ws:
            stamps = []
            for seq in range(1, 7):
                state.on_pose(pose("d1", seq))  # a new pose as soon as the last frame is in
                frame = ws.receive_json()
                stamps.append(frame["stamp_ns"])
        gaps = [(b - a) / 1e9 for a, b in itertools.pairwise(stamps)]
        assert min(gaps) >= 0.045, gaps  # 20 Hz: 50 ms apart, give or take the timer
        # a client may ask for less, never for more
        with api.client.websocket_connect("/api/v1/stream?rate_hz=5") as ws:
            stamps = []
            for seq in range(10, 13):
                state.on_pose(pose("d1", seq))
                stamps.append(ws.receive_json()["stamp_ns"])
        assert min((b - a) / 1e9 for a, b in itertools.pairwise(stamps)) >= 0.19


def test_the_stream_filters_bodies(api: Harness) -> None:
    api.live.state.on_pose(pose("d1"))
    api.live.state.on_pose(pose("d2"))
    with api.client.websocket_connect("/api/v1/stream?bodies=d2,pointer") as ws:
        assert [p["body"] for p in ws.receive_json()["poses"]] == ["d2"]


PUT_ONE = "/api/v1/formations/{drone}"


def test_metrics(api: Harness) -> None:
    api.client.put("/api/v1/formations/d1", json={"master": "pointer", "shape": "square"})
    api.client.put("/api/v1/formations/d1", json={"master": "d1", "shape": "square"})
    api.client.post("/api/v1/fleet/land")
    api.client.get("/api/v1/drones/d2")
    api.client.get("/no/such/path")
    api.live.state.on_status(
        FormationStatus(drone="d1", stamp_ns=1, revision=1, state="tracking", distance_m=0.42)
    )
    api.live.state.on_pose(pose("pointer"))
    r = api.client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    text = r.text
    for line in (
        'wingman_api_requests_total{method="PUT",route="' + PUT_ONE + '",status="200"} 1.0',
        'wingman_api_requests_total{method="PUT",route="' + PUT_ONE + '",status="422"} 1.0',
        'wingman_api_requests_total{method="GET",route="/api/v1/drones/{drone}",status="200"} 1.0',
        'wingman_api_requests_total{method="GET",route="<unmatched>",status="404"} 1.0',
        'wingman_api_formation_changes_total{action="set"} 1.0',
        'wingman_api_commands_total{mode="land"} 4.0',
        'wingman_formation_error_m{drone="d1"} 0.42',
        "wingman_api_zenoh_ready 1.0",
    ):
        assert line in text, line
    assert 'wingman_message_age_seconds{body="pointer",kind="pose"}' in text
    assert 'wingman_message_age_seconds{body="d1",kind="formation_status"}' in text


def test_health_and_readiness(make_api: Any) -> None:
    live = MemoryLive(connected=False)
    with make_api(live=live) as api:
        assert api.client.get("/healthz").json() == {"status": "ok"}
        r = api.client.get("/readyz")
        assert r.status_code == 503 and r.json() == {"ready": False, "zenoh": False, "store": True}
        live.connected = True
        r = api.client.get("/readyz")
        assert r.status_code == 200 and r.json() == {"ready": True, "zenoh": True, "store": True}
