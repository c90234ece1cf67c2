"""The arena API (what the NatNet server and pointer scripts use) and ``wingman sim``."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import pytest

from services.sim.arena import Arena, Pose
from services.sim.dynamics import quaternion_from_euler
from shared.bus import Bus
from shared.geometry import yaw_from_quaternion_floats
from shared.models import SimTruth
from tests.support.ardrone import write_fleet
from tests.support.procs import running, wait_for, wingman_command


def test_poses_of_every_body_at_their_start(tmp_path: Path) -> None:
    _, fleet = write_fleet(tmp_path, drones=2, yaws_deg=[90.0, -45.0])
    arena = Arena(fleet)  # not opened: no sockets needed to step
    poses = arena.poses()
    assert set(poses) == {"d1", "d2", "pointer"}
    assert poses["d2"].position == (0.0, 2.0, 0.0)
    assert yaw_from_quaternion_floats(*poses["d1"].quaternion) == pytest.approx(math.pi / 2)
    assert yaw_from_quaternion_floats(*poses["d2"].quaternion) == pytest.approx(-math.pi / 4)
    assert poses["pointer"] == Pose((-1.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0))
    for _ in range(20):
        arena.step()
    assert arena.time_s == pytest.approx(0.1) and arena.steps == 20
    assert arena.poses()["d1"].position == (0.0, 0.0, 0.0)  # landed drones stay put


def test_a_scripted_pointer_moves_and_reports_its_velocity(tmp_path: Path) -> None:
    _, fleet = write_fleet(tmp_path)
    arena = Arena(fleet)

    def circle(t: float) -> Pose:
        return Pose((math.cos(t), math.sin(t), 1.0), quaternion_from_euler(0, 0, t + math.pi / 2))

    arena.set_motion("pointer", circle)
    for _ in range(200):
        arena.step()
    t, snap = arena.snapshot()
    assert t == pytest.approx(1.0)
    pointer = snap["pointer"]
    assert pointer.position == pytest.approx((math.cos(1.0), math.sin(1.0), 1.0))
    assert pointer.velocity == pytest.approx((-math.sin(1.0), math.cos(1.0), 0.0), abs=0.01)
    assert pointer.yaw == pytest.approx(1.0 + math.pi / 2)
    truth = arena.truth(123)
    assert truth.stamp_ns == 123 and {b.body for b in truth.bodies} == {"d1", "pointer"}
    with pytest.raises(KeyError, match="known: pointer"):
        arena.set_motion("d1", circle)


def test_a_failing_motion_keeps_the_last_pose(tmp_path: Path) -> None:
    _, fleet = write_fleet(tmp_path)
    arena = Arena(fleet)

    def broken(t: float) -> Pose:
        if t > 0.05:
            raise RuntimeError("script bug")
        return Pose((0.0, 0.0, 2.0), (0.0, 0.0, 0.0, 1.0))

    arena.set_motion("pointer", broken)
    for _ in range(40):
        arena.step()
    assert arena.poses()["pointer"].position == (0.0, 0.0, 2.0)


def test_drone_subsets_and_seeds(tmp_path: Path) -> None:
    _, fleet = write_fleet(tmp_path, drones=3)
    assert set(Arena(fleet, drones=["d2"]).drones) == {"d2"}
    with pytest.raises(KeyError, match="known: d1, d2, d3"):
        Arena(fleet, drones=["d9"])
    # A drone's random stream depends on the seed and its fleet index only.
    a = Arena(fleet, seed=4).drone("d2").airframe.drift
    b = Arena(fleet, drones=["d2"], seed=4).drone("d2").airframe.drift
    c = Arena(fleet, seed=5).drone("d2").airframe.drift
    assert a == b and a != c


def test_per_drone_overrides_reach_the_model(tmp_path: Path) -> None:
    sim = {
        "drone": {"dynamics": {"drag_tau_s": 2.0}},
        "overrides": {"d2": {"dynamics": {"vz_max_m_s": 1.0}}},
    }
    _, fleet = write_fleet(tmp_path, drones=2, sim=sim)
    arena = Arena(fleet)
    assert arena.drone("d1").airframe.params.drag_tau_s == 2.0
    assert arena.drone("d1").airframe.params.vz_max_m_s == 0.7
    assert arena.drone("d2").airframe.params.vz_max_m_s == 1.0


@pytest.mark.integration
def test_wingman_sim_publishes_truth_and_liveliness(
    tmp_path: Path, zenoh_router: str, bus: Bus
) -> None:
    path, _ = write_fleet(tmp_path, drones=2, zenoh_connect=zenoh_router)
    truths: list[tuple[float, SimTruth]] = []
    bus.subscribe(bus.keys.sim_truth(), SimTruth, lambda m: truths.append((time.monotonic(), m)))
    log = tmp_path / "sim.log"
    with running(wingman_command("sim", "--config", str(path), "--no-natnet"), log=log) as proc:
        wait_for(lambda: len(truths) > 5, timeout=20, what="sim truth")
        assert bus.alive_now(bus.keys.alive("sim", "main")) == ["wingman/alive/sim/main"]
        n0 = len(truths)
        wait_for(lambda: len(truths) >= n0 + 51, what="50 more truth messages")
        window = [t for t, _ in truths[n0 : n0 + 51]]
        assert 35 <= 50 / (window[-1] - window[0]) <= 65
        bodies = {b.body: b for b in truths[-1][1].bodies}
        assert set(bodies) == {"d1", "d2", "pointer"}
        assert bodies["pointer"].position == (-1.0, 0.0, 1.0)
        assert proc.poll() is None, log.read_text()


@pytest.mark.integration
def test_wingman_sim_exits_when_a_drone_port_is_taken(tmp_path: Path, zenoh_router: str) -> None:
    path, fleet = write_fleet(tmp_path, zenoh_connect=zenoh_router)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        squatter.bind((fleet.drones[0].address, 5556))
        log = tmp_path / "sim.log"
        with running(wingman_command("sim", "--config", str(path), "--no-natnet"), log=log) as proc:
            assert proc.wait(20) == 1
        assert "cannot bind" in log.read_text()


def test_pointer_scripts_plug_into_the_arena(tmp_path: Path) -> None:
    from services.sim.pointer import parse_pointer_script

    _, fleet = write_fleet(tmp_path)
    arena = Arena(fleet)
    script = parse_pointer_script("circle:radius=0.5,speed=0.25,face=tangent", fleet)
    arena.set_motion("pointer", script.pose_at)  # numpy arrays in, tuples out
    for _ in range(400):
        arena.step()
    pose = arena.poses()["pointer"]
    expected_p, expected_q = script.pose_at(arena.time_s)
    assert pose.position == pytest.approx(tuple(expected_p))
    assert pose.quaternion == pytest.approx(tuple(expected_q))
    assert all(isinstance(v, float) for v in (*pose.position, *pose.quaternion))
    assert math.dist(pose.position, (-1.0, 0.0, 1.0)) == pytest.approx(0.5, abs=1e-6)
