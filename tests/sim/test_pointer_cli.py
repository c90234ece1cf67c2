"""``wingman pointer goto | play | teleop`` (issue 15, item 9) as a user runs them, against a
real ``wingman sim --live`` behind a real router, the pointer's pose judged on the
simulator's truth seen by this test's own session.

The fleet has a geofence, x and y in [-2, 2] m, z in [0.2, 1.6] m; the pointer
starts at (-1, 0, 1), heading +x.
"""

from __future__ import annotations

import math
import os
import pty
import select
import signal
import subprocess
import termios
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from shared.bus import Bus, ZenohOptions
from shared.models import SimTruth
from tests.support.ardrone import write_fleet
from tests.support.procs import ROOT, env_for_child, running, wait_for, wingman_command

pytestmark = pytest.mark.integration

FENCE = {"min": [-2.0, -2.0, 0.2], "max": [2.0, 2.0, 1.6]}


class Pointer:
    """The pointer's true pose, from a subscriber of this test's own."""

    def __init__(self) -> None:
        self.pose: tuple[tuple[float, float, float], float] | None = None
        self.lock = threading.Lock()

    def __call__(self, truth: SimTruth) -> None:
        for body in truth.bodies:
            if body.body == "pointer":
                with self.lock:
                    self.pose = (body.position, body.yaw)

    def near(self, position: tuple[float, float, float], yaw_deg: float, tol: float = 0.03) -> bool:
        with self.lock:
            pose = self.pose
        if pose is None:
            return False
        (x, y, z), yaw = pose
        off = yaw - math.radians(yaw_deg)
        turn = math.degrees(math.atan2(math.sin(off), math.cos(off)))
        return math.dist((x, y, z), position) <= tol and abs(turn) <= 2.0


@pytest.fixture
def sim(tmp_path: Path, zenoh_router: str) -> Iterator[tuple[Path, Pointer]]:
    """A live simulator on a fleet with a geofence; its file and the pointer's truth."""
    fleet_file, _ = write_fleet(tmp_path, zenoh_connect=zenoh_router, control={"geofence": FENCE})
    pointer = Pointer()
    command = wingman_command("sim", "--config", str(fleet_file), "--live", "--no-natnet")
    with (
        running(command, log=tmp_path / "sim.log"),
        Bus(ZenohOptions(connect=(zenoh_router,))) as bus,
    ):
        bus.subscribe(bus.keys.sim_truth(), SimTruth, pointer)
        wait_for(lambda: pointer.near((-1.0, 0.0, 1.0), 0.0), timeout=30, what="the sim's truth")
        yield fleet_file, pointer


def pointer_cli(fleet_file: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        wingman_command("pointer", *args, "--config", str(fleet_file)),
        env=env_for_child(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_goto_and_play_move_the_pointer_inside_the_geofence(
    sim: tuple[Path, Pointer], tmp_path: Path
) -> None:
    fleet_file, pointer = sim
    done = pointer_cli(fleet_file, "goto", "1", "0.5", "1.2", "--yaw", "45")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "pointer at (1.00, 0.50, 1.20) m, yaw 45°"
    assert pointer.near((1.0, 0.5, 1.2), 45.0)

    outside = pointer_cli(fleet_file, "goto", "2.5", "0", "1")
    assert outside.returncode == 2
    assert "x = 2.50 m is past the geofence's max x = 2.00 m" in outside.stderr
    too_wide = pointer_cli(fleet_file, "play", "circle:radius=2")
    assert too_wide.returncode == 2
    assert "circle:radius=2 would take the pointer out of the fleet file's geofence" in (
        too_wide.stderr
    )
    assert pointer.near((1.0, 0.5, 1.2), 45.0)  # neither moved it

    path = tmp_path / "path.csv"
    path.write_text("t,x,y,z,yaw_deg\n0,1,0.5,1.2,45\n0.5,0.5,0,1,0\n1.0,0,-0.5,0.8,-90\n")
    played = pointer_cli(fleet_file, "play", str(path))
    assert played.returncode == 0, played.stderr
    assert pointer.near((0.0, -0.5, 0.8), -90.0)

    # An endless script, stopped with Ctrl-C once the pointer moves.
    line = subprocess.Popen(
        wingman_command(
            "pointer", "play", "line:dir=y,length=0.5,speed=0.5", "--config", str(fleet_file)
        ),
        env=env_for_child(),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(lambda: not pointer.near((0.0, -0.5, 0.8), -90.0), timeout=30, what="moving")
        line.send_signal(signal.SIGINT)
        out, err = line.communicate(timeout=30)
    finally:
        if line.poll() is None:
            line.kill()
    assert line.returncode == 0, err
    assert "until Ctrl-C" in out and "pointer at" in out


def test_teleop_drives_it_in_a_terminal_stops_at_the_fence_and_restores_the_tty(
    sim: tuple[Path, Pointer],
) -> None:
    fleet_file, pointer = sim
    master, slave = pty.openpty()
    before = termios.tcgetattr(slave)
    proc = subprocess.Popen(
        wingman_command("pointer", "teleop", "--step", "0.2", "--config", str(fleet_file)),
        env=env_for_child(),
        cwd=ROOT,
        stdin=slave,
        stdout=slave,
        stderr=slave,
    )
    seen = bytearray()

    def screen() -> str:
        while select.select([master], [], [], 0)[0]:
            seen.extend(os.read(master, 4096))
        return seen.decode(errors="replace")

    try:
        wait_for(lambda: "X or Esc quit" in screen(), timeout=30, what="the keys' help")
        wait_for(lambda: termios.tcgetattr(slave)[3] & termios.ICANON == 0, what="cbreak mode")
        os.write(master, b"ww\x1b[A")  # forward 3 x 0.2 m, along +x
        wait_for(lambda: pointer.near((-0.4, 0.0, 1.0), 0.0), timeout=20, what="forward 0.6 m")
        os.write(master, b"q" * 6 + b"aa")  # turn to 90 deg, then left: -x
        wait_for(lambda: pointer.near((-0.8, 0.0, 1.0), 90.0), timeout=20, what="turned, left")
        os.write(master, b"+" * 6)  # up 1.2 m, cut at the fence's 1.6 m
        wait_for(
            lambda: pointer.near((-0.8, 0.0, 1.6), 90.0, tol=0.002), timeout=20, what="the fence"
        )
        wait_for(lambda: "[at the geofence]" in screen(), what="the fence shown")
        os.write(master, b"x")
        assert proc.wait(30) == 0, screen()
        assert termios.tcgetattr(slave) == before  # the terminal is as it was
        assert "pointer at (-0.80, 0.00, 1.60) m, yaw 90°" in screen()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
        os.close(slave)
