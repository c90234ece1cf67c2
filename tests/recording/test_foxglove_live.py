"""``wingman foxglove`` over a real router, read by a WebSocket client that speaks
Foxglove's subprotocol: the server's info, its advertised channels, and messages that
validate against their advertised schemas."""

from __future__ import annotations

import json
import struct
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jsonschema_rs
import pytest
from websockets.sync.client import ClientConnection, connect

from shared.bus import Bus
from shared.models import BodyPose, FormationAssignment, FormationSpec, FormationStatus
from tests.support.api import write_fleet
from tests.support.procs import free_port, port_open, running, wait_for, wingman_command

pytestmark = pytest.mark.integration

#: Foxglove's WebSocket protocol: foxglove-sdk >= 0.x speaks "foxglove.sdk.v1", the
#: successor of "foxglove.websocket.v1" (same operations); a client offers both
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01
POSE_HZ = 60


def pose(body: str, seq: int, x: float, axis: str = "x") -> BodyPose:
    a, b = ((x - 0.5, 0.0, 1.0), (x + 0.5, 0.0, 1.0))
    if axis == "y":
        a, b = ((x, -0.5, 1.0), (x, 0.5, 1.0))
    return BodyPose(
        body=body,
        frame_seq=seq,
        stamp_ns=time.time_ns(),
        position=(x, 0.0, 1.0),
        quaternion=(0.0, 0.0, 0.0, 1.0),
        yaw=0.0,
        segment=(a, b),
        tracked=True,
        quality="ok",
    )


@pytest.fixture
def publishing(bus: Bus) -> Iterator[None]:
    """The pointer and d1 at POSE_HZ, d1 following the pointer, its formation status."""
    stop = threading.Event()
    spec = FormationSpec(master="pointer", shape="square", master_span_m=1.0)
    assignment = FormationAssignment(
        drone="d1", revision=1, spec=spec, assigned_at_ns=1, assigned_by="test"
    )

    def publish() -> None:
        seq = 0
        while not stop.is_set():
            seq += 1
            bus.put(bus.keys.body_pose("pointer"), pose("pointer", seq, 0.0))
            bus.put(bus.keys.body_pose("d1"), pose("d1", seq, 0.2, axis="y"))
            if seq % 10 == 1:  # a late subscriber of the channel still sees one
                bus.put(bus.keys.formation("d1"), assignment)
                status = FormationStatus(
                    drone="d1", stamp_ns=time.time_ns(), revision=1, state="tracking"
                )
                bus.put(bus.keys.formation_status("d1"), status)
            stop.wait(1 / POSE_HZ)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    yield
    stop.set()
    thread.join()


def text(ws: ClientConnection) -> dict[str, Any]:
    """The next text (JSON) message, skipping binary ones."""
    while True:
        message = ws.recv(timeout=10)
        if isinstance(message, str):
            return json.loads(message)


def test_a_foxglove_client_gets_the_server_channels_and_valid_messages(
    tmp_path: Path, zenoh_router: str, publishing: None
) -> None:
    port = free_port()
    fleet_file = write_fleet(tmp_path / "fleet.yaml", connect=zenoh_router)
    command = wingman_command("foxglove", "--config", str(fleet_file), "--port", str(port))
    with running(command, log=tmp_path / "foxglove.log"):
        wait_for(lambda: port_open(port), timeout=20, what="the Foxglove server")
        with connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS) as ws:  # type: ignore[arg-type]
            assert ws.subprotocol in SUBPROTOCOLS
            info = text(ws)
            assert info["op"] == "serverInfo" and info["name"] == "wingman"
            wanted = {
                "/wingman/tf",
                "/wingman/scene",
                "wingman/bodies/d1/pose",
                "wingman/bodies/pointer/pose",
                "wingman/formations/d1",
                "wingman/drones/d1/formation/status",
            }
            channels: dict[int, dict[str, Any]] = {}
            deadline = time.monotonic() + 20
            while not wanted <= {c["topic"] for c in channels.values()}:
                assert time.monotonic() < deadline, sorted(c["topic"] for c in channels.values())
                message = text(ws)
                if message["op"] == "advertise":
                    channels |= {c["id"]: c for c in message["channels"]}
            validators = {}
            for ident, channel in channels.items():
                assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema"
                validators[ident] = jsonschema_rs.validator_for(json.loads(channel["schema"]))
            names = {c["topic"]: c["schemaName"] for c in channels.values()}
            assert names["/wingman/tf"] == "foxglove.FrameTransform"
            assert names["/wingman/scene"] == "foxglove.SceneUpdate"
            assert names["wingman/bodies/d1/pose"] == "wingman.BodyPose"
            subscriptions = [{"id": i, "channelId": c} for i, c in enumerate(channels, start=1)]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
            by_subscription = {s["id"]: s["channelId"] for s in subscriptions}

            got: Counter[str] = Counter()
            formation_entities: list[dict[str, Any]] = []
            start = time.monotonic()
            while time.monotonic() - start < 3.0:
                raw = ws.recv(timeout=10)
                if isinstance(raw, str):
                    continue
                opcode, subscription, _stamp = struct.unpack_from("<BIQ", raw)
                assert opcode == MESSAGE_DATA
                ident = by_subscription[subscription]
                data = json.loads(raw[13:])
                validators[ident].validate(data)  # raises on a message off its schema
                topic = channels[ident]["topic"]
                got[topic] += 1
                if topic == "/wingman/scene":
                    formation_entities += [e for e in data["entities"] if e["id"] == "d1/formation"]
    elapsed = time.monotonic() - start
    assert wanted <= set(got), got
    # decimated: each key at most 10 Hz, each body's tf and scene at most 15 Hz
    assert got["wingman/bodies/pointer/pose"] <= 10 * elapsed + 2, got
    assert got["/wingman/tf"] <= 2 * (15 * elapsed + 2), got
    assert got["wingman/bodies/pointer/pose"] >= 3 * elapsed, got
    # the scene draws d1's goal polygon (O, p, p2, p1) and its link to the pointer
    assert formation_entities, "no formation entity for d1"
    polygon, link = formation_entities[-1]["lines"]
    assert polygon["type"] == 1 and len(polygon["points"]) == 4
    corners = [v for p in polygon["points"] for v in (p["x"], p["y"])]
    assert corners == pytest.approx([-0.5, 0.0, 0.5, 0.0, 0.5, 1.0, -0.5, 1.0])
    ends = [v for p in link["points"] for v in (p["x"], p["y"])]
    assert ends == pytest.approx([0.2, 0.0, 0.0, 0.0])


def test_the_bridge_drops_what_does_not_validate_and_removes_a_cleared_goal() -> None:
    from services.foxglove.bridge import LiveBridge
    from shared.keys import Keys

    sent: list[tuple[str, Any, bytes]] = []
    now = [0]
    bridge = LiveBridge(Keys(), lambda t, s, d, _ns: sent.append((t, s, d)), clock=lambda: now[0])
    bridge.on_sample("wingman/bodies/d1/pose", b'{"body": "d1", "position": [NaN, 0, 0]}')
    assert sent == [] and bridge.dropped.total() == 1
    spec = FormationSpec(master="pointer", shape="square")
    bridge.assign(
        FormationAssignment(drone="d1", revision=1, spec=spec, assigned_at_ns=1, assigned_by="t")
    )
    bridge.on_sample("wingman/formations/d1", b"")  # a Zenoh delete: the formation is cleared
    [(topic, schema, data)] = sent
    assert topic == "/wingman/scene" and schema.name == "foxglove.SceneUpdate"
    assert [d["id"] for d in json.loads(data)["deletions"]] == ["d1/formation"]
    # a key is sent at most key_rate_hz times a second
    sent.clear()
    for i in range(20):
        now[0] = i * 10_000_000  # 100 Hz for 0.2 s
        bridge.on_sample("wingman/mocap/unknown", b'{"any": 1}')
    assert len(sent) == 2
