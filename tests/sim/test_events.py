"""The simulator's events (PCMD flag changes, occlusions) and its live and scripted occlusions."""

from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

import pytest

from services.sim.arena import Arena
from services.sim.natnet import NatNetOptions, NatNetServer, Occlusion
from shared.ardrone import AtCommand, AtSequencer, Pcmd, Ref
from shared.bus import Bus
from shared.models.pose import BodyPose
from shared.models.sim_events import SimEvent, SimOcclude
from tests.support.ardrone import write_fleet
from tests.support.procs import running, wait_for, wingman_command


def tracked_flags(pkt: bytes, n: int) -> list[int]:
    """The tracking-valid flag of each of the ``n`` rigid bodies of a NatNet 3.1 frame."""
    return [struct.unpack_from("<i3f4ffh", pkt, 20 + 38 * i)[-1] for i in range(n)]


def test_firmware_reports_each_change_of_the_pcmd_flag(tmp_path: Path) -> None:
    _, fleet = write_fleet(tmp_path)
    drone = Arena(fleet).drone("d1")
    seen: list[tuple[str, bool, float]] = []
    drone.on_pcmd = lambda ident, progressive, t: seen.append((ident, progressive, t))
    seq = AtSequencer()
    move = Pcmd(progressive=True, roll=0.0, pitch=-0.2, gaz=0.0, yaw=0.0)

    def send(t: float, *commands: AtCommand) -> None:
        for datagram in seq.pack(list(commands)):
            drone.handle_at(datagram, t)

    send(0.5, Ref(takeoff=True), Pcmd.hover())
    send(0.6, Pcmd.hover())  # the same flag again: no event
    send(0.7, move)
    send(0.8, move, Ref(takeoff=True))
    send(0.9, Pcmd.hover())
    assert seen == [("d1", False, 0.5), ("d1", True, 0.7), ("d1", False, 0.9)]


def test_live_occlusions_start_now_and_are_reported_once_each_way() -> None:
    poses = {"a": ((0.0, 1.0, 2.0), (0, 0, 0, 1)), "b": ((1.0, 1.0, 1.0), (0, 0, 0, 1))}
    t = [100.0]
    seen: list[tuple[str, bool, float]] = []
    server = NatNetServer(
        ["a", "b"],
        lambda: poses,
        NatNetOptions(command_port=0, natnet_version=(3, 1), occlusions=(Occlusion("a", 5, 1),)),
        clock=lambda: t[0],
        on_occlusion=lambda name, lost, at: seen.append((name, lost, at)),
    )
    server._t0 = 100.0  # as start() would, without sockets
    assert tracked_flags(server.build_frame(1, 0.1), 2) == [1, 1]
    t[0] = 102.0
    occ = server.occlude("b", 0.5)
    assert occ == Occlusion("b", 2.0, 0.5, "untracked")
    assert tracked_flags(server.build_frame(2, 2.01), 2) == [1, 0]
    assert tracked_flags(server.build_frame(3, 2.02), 2) == [1, 0]
    assert tracked_flags(server.build_frame(4, 2.6), 2) == [1, 1]
    assert tracked_flags(server.build_frame(5, 5.0), 2) == [0, 1]  # the scripted window
    assert seen == [("b", True, 2.01), ("b", False, 2.6), ("a", True, 5.0)]
    with pytest.raises(ValueError, match="no rigid body 'c'"):
        server.occlude("c", 1.0)
    with pytest.raises(ValueError, match="positive duration"):
        server.occlude("a", 0.0)


@pytest.mark.integration
def test_wingman_sim_occludes_live_and_publishes_the_events(
    tmp_path: Path, zenoh_router: str, bus: Bus
) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        command_port = s.getsockname()[1]
    mocap = {"host": "127.0.0.1", "options": {"port_command": command_port}, "rate_hz": 100}
    path, _ = write_fleet(tmp_path, zenoh_connect=zenoh_router, extra={"mocap": mocap})
    events: list[SimEvent] = []
    bus.subscribe(bus.keys.sim_events(), SimEvent, events.append)
    poses: list[BodyPose] = []
    bus.subscribe(bus.keys.body_pose("pointer"), BodyPose, poses.append)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        data_port = s.getsockname()[1]
    sim = wingman_command(
        "sim", "--config", str(path), "--live", "--natnet-data-port", str(data_port),
        "--occlude", "d1@0s+600s:missing",
    )  # fmt: skip
    with (
        running(sim, log=tmp_path / "sim.log") as proc,
        running(wingman_command("mocap", "--config", str(path)), log=tmp_path / "mocap.log"),
    ):
        wait_for(lambda: poses and poses[-1].tracked, timeout=30, what="the pointer tracked")
        # The scripted window hid d1 from the first frame on.
        assert [(e.body, e.kind) for e in events] == [("d1", "occluded")]
        asked = time.time_ns()
        bus.put(bus.keys.sim_occlude(), SimOcclude(body="pointer", duration_s=0.3))
        lost = wait_for(
            lambda: [e for e in events if e.body == "pointer" and e.kind == "occluded"],
            what="the pointer occluded",
        )[0]
        back = wait_for(
            lambda: [e for e in events if e.body == "pointer" and e.kind == "visible"],
            what="the pointer visible again",
        )[0]
        assert 0 <= lost.stamp_ns - asked < 0.5e9
        assert back.sim_time_s - lost.sim_time_s == pytest.approx(0.3, abs=0.02)
        wait_for(lambda: poses[-1].tracked, what="the pointer tracked again")
        assert any(not p.tracked for p in poses)
        bus.put(bus.keys.sim_occlude(), SimOcclude(body="nobody", duration_s=1.0))
        wait_for(lambda: "SimOcclude ignored" in (tmp_path / "sim.log").read_text(), what="log")
        assert proc.poll() is None
