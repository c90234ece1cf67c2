"""Under ``wingman up --sim`` the pointer moves from the CLI (issue 15, item 9): the compose
graph's simulator runs ``--live``, and ``wingman pointer goto`` moves the pointer the
motion capture sees (sim -> NatNet -> ``wingman mocap`` -> ``bodies/pointer/pose``).
"""

from __future__ import annotations

import math
import subprocess
import threading
from pathlib import Path

import pytest

from shared.bus import Bus, ZenohOptions
from shared.models import BodyPose
from tests.support.fleets import up_sim
from tests.support.procs import ROOT, port_open, wait_for, wingman_command

pytestmark = pytest.mark.integration


class Seen:
    """The latest tracked pose of the pointer, from the motion capture."""

    def __init__(self) -> None:
        self.pose: BodyPose | None = None
        self.lock = threading.Lock()

    def __call__(self, pose: BodyPose) -> None:
        if pose.tracked:
            with self.lock:
                self.pose = pose

    def at(self, position: tuple[float, float, float], yaw_deg: float) -> bool:
        with self.lock:
            pose = self.pose
        if pose is None:
            return False
        off = pose.yaw - math.radians(yaw_deg)
        turn = abs(math.degrees(math.atan2(math.sin(off), math.cos(off))))
        return math.dist(pose.position, position) <= 0.01 and turn <= 1.0


def test_pointer_goto_moves_the_pointer_the_mocap_sees(tmp_path: Path) -> None:
    with up_sim(tmp_path) as (fleet, env, _up):
        seen = Seen()
        router_port = int(fleet.zenoh.connect[0].rsplit(":", 1)[1])
        wait_for(lambda: port_open(router_port), timeout=60, interval=0.2, what="the router")
        with Bus(ZenohOptions(connect=tuple(fleet.zenoh.connect))) as bus:
            bus.subscribe(bus.keys.body_pose("pointer"), BodyPose, seen)
            wait_for(
                lambda: seen.at((0.0, 0.0, 1.0), 0.0),
                timeout=90,
                interval=0.1,
                what="the pointer at its start in the mocap",
            )
            goto = ["goto", "0.5", "-0.5", "1.2", "--yaw", "30"]
            done = subprocess.run(
                wingman_command("pointer", *goto, "--config", str(tmp_path / "fleet.yaml")),
                env=env,
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert done.returncode == 0, done.stderr + (tmp_path / "up.log").read_text()[-3000:]
            wait_for(
                lambda: seen.at((0.5, -0.5, 1.2), 30.0),
                timeout=10,
                interval=0.05,
                what="the pointer moved, in the mocap",
            )
