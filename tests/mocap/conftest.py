"""Mocap fixtures: a NatNet arena server and `wingman mocap` as real processes."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from shared.bus import Bus
from shared.models.mocap import MocapStatus
from shared.models.pose import BodyPose
from tests.support.procs import env_for_child, free_port, running, wait_for, wingman_command

FLEET = """\
drones:
  - id: d1
    address: 127.0.1.1
    marker_span_m: 0.5
    segment_axis: "+y"
    start: {{position: [1.25, -0.5, 0.75], yaw_deg: 30}}
  - id: d2
    address: 127.0.1.2
    rigid_body: Drone2
    marker_span_m: 0.4
    segment_axis: "-x"
    start: {{position: [-2.0, 3.0, 1.5], yaw_deg: -120}}
bodies:
  - id: pointer
    marker_span_m: 0.5
    segment_axis: "+x"
    start: {{position: [0.5, 1.0, 1.2], yaw_deg: 0}}
mocap:
  source: optitrack
  host: 127.0.0.1
  options: {{port_command: {command_port}}}
  rate_hz: 120
"""


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    return free_port(socket.SOCK_DGRAM)


@dataclass
class Poses:
    """Every BodyPose received, per body, in arrival order."""

    by_body: dict[str, list[BodyPose]] = field(default_factory=dict)
    status: list[MocapStatus] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, pose: BodyPose) -> None:
        with self.lock:
            self.by_body.setdefault(pose.body, []).append(pose)

    def of(self, body: str) -> list[BodyPose]:
        with self.lock:
            return list(self.by_body.get(body, []))

    def latest(self, body: str) -> BodyPose | None:
        got = self.of(body)
        return got[-1] if got else None


@dataclass
class Arena:
    """A running NatNet arena and ingestion, and what the test process receives."""

    fleet: Path
    command_port: int
    data_port: int
    poses: Poses
    bus: Bus
    tmp_path: Path
    mocap: subprocess.Popen[bytes]

    def wait_tracked(
        self, body: str, check: Callable[[BodyPose], bool] = lambda p: True, timeout: float = 15
    ) -> BodyPose:
        def ok() -> BodyPose | None:
            pose = self.poses.latest(body)
            return pose if pose is not None and pose.tracked and check(pose) else None

        try:
            return wait_for(ok, timeout=timeout, what=f"a tracked pose of {body}")
        except AssertionError as err:
            raise AssertionError(f"{err}\n{self.logs()}") from None

    def logs(self) -> str:
        """Both processes' logs, for assertion messages."""
        out = []
        for name in ("mocap.log", "natnet.log"):
            path = self.tmp_path / name
            if path.exists():
                out.append(f"--- {name}\n{path.read_text()[-4000:]}")
        return "\n".join(out)


@pytest.fixture
def fleet_file(tmp_path: Path) -> tuple[Path, int]:
    """A fleet file whose mocap section points at a free command port."""
    port = free_udp_port()
    path = tmp_path / "fleet.yaml"
    path.write_text(FLEET.format(command_port=port))
    return path, port


@pytest.fixture
def arena(
    bus: Bus, zenoh_router: str, fleet_file: tuple[Path, int], tmp_path: Path
) -> Iterator[Callable[..., contextlib.AbstractContextManager[Arena]]]:
    """Start `wingman mocap`, then the NatNet arena server with the given extra arguments."""
    fleet, command_port = fleet_file

    @contextlib.contextmanager
    def start(*server_args: str, mocap_args: tuple[str, ...] = ()) -> Iterator[Arena]:
        data_port = free_udp_port()
        poses = Poses()
        bus.subscribe(bus.keys.body_pose("*"), BodyPose, poses.add)
        bus.subscribe(bus.keys.mocap_status(), MocapStatus, poses.status.append)
        mocap_cmd = wingman_command(
            "mocap", "--config", str(fleet), "--connect", zenoh_router, *mocap_args
        )
        server_cmd = wingman_command(
            "natnet",
            "--config",
            str(fleet),
            "--data-port",
            str(data_port),
            "--live",
            "--connect",
            zenoh_router,
            *server_args,
        )
        with running(mocap_cmd, log=tmp_path / "mocap.log") as mocap:
            # Ingestion is up (and pinging the command port) before the server starts,
            # so server-time scripts line up with the test.
            wait_for(
                lambda: bus.alive_now(bus.keys.alive("mocap", "*")),
                timeout=20,
                what="mocap liveliness",
            )
            with running(server_cmd, log=tmp_path / "natnet.log"):
                yield Arena(fleet, command_port, data_port, poses, bus, tmp_path, mocap)

    yield start


@pytest.fixture
def replay_file(fleet_file: tuple[Path, int], zenoh_router: str) -> Callable[..., None]:
    """``replay_file(PATH, *args)``: run ``wingman mocap --source replay PATH`` to its end."""
    fleet, _ = fleet_file

    def replay(path: Path, *args: str) -> None:
        command = wingman_command(
            "mocap", "--config", str(fleet), "--connect", zenoh_router, "--source", "replay"
        )
        result = subprocess.run(
            [*command, str(path), *args], env=env_for_child(), capture_output=True, timeout=60
        )
        assert result.returncode == 0, result.stdout.decode() + result.stderr.decode()

    return replay
