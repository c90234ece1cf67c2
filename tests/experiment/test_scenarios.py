"""The experiments as data: the paper's parameters, starts in formation, |T| at t = 0,
the masters' motions, the rates of each law, the goals, and the files of a run.

Pure: no process, no socket (except the free-port probes of ``Endpoints``).
"""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from services.experiment.graph import Endpoints, compose_data, fleet_data, write_run_files
from services.experiment.scenarios import (
    SCENARIOS,
    TAKEOFF_ALTITUDE_M,
    Goal,
    Scenario,
    scenario,
)
from services.launcher.expand import drone_groups, group_name
from services.launcher.project import add_selection_arguments, load_plan
from services.report.metrics import Metrics
from services.report.summary import SlaveReport
from services.sim.live_pointer import PointerPlayer, PointerPose, RelativeScript, start_pose
from shared.fleet import ControlConfig, Fleet, SimDynamicsConfig
from shared.geometry import FormationShape, formation_error, segment_from_pose
from shared.models import Law
from shared.models.pointer import PointerSet

ENDPOINTS = Endpoints(
    router_port=17447,
    api_port=18000,
    natnet_command_port=11510,
    natnet_data_port=11511,
    prefix="exp-test",
    addresses=tuple(f"127.0.77.{i}" for i in range(1, 6)),
)


def fleet_of(s: Scenario, law: Law = "default", tmp: Path = Path("/tmp/x")) -> Fleet:
    return Fleet.model_validate(fleet_data(s, law, ENDPOINTS, tmp))


def shape(s: Scenario, drone: str) -> FormationShape:
    spec = s.specs("default")[drone]
    return FormationShape(
        distance_m=spec.distance_m,
        master_span_m=spec.master_span_m,
        slave_span_m=spec.slave_span_m,
        side=spec.side,
    )


def hovering(s: Scenario, fleet: Fleet, drone: str) -> np.ndarray:
    """The drone's segment hovering at its start, at the take-off height."""
    d = fleet.drone(drone)
    x, y, _ = d.start.position
    return segment_from_pose(
        (x, y, TAKEOFF_ALTITUDE_M), math.radians(d.start.yaw_deg), d.marker_span_m, d.segment_axis
    )


def pointer_segment(s: Scenario, pose: PointerPose) -> np.ndarray:
    return segment_from_pose(pose.position, pose.yaw, s.pointer_span_m, "+x")


def test_the_experiments() -> None:
    assert list(SCENARIOS) == [
        "paper-fig4",
        "paper-fig5",
        "moving-master",
        "chain5",
        "brisk-master",
        "brisk-master-half",
    ]
    with pytest.raises(KeyError, match="known: paper-fig4"):
        scenario("fig6")


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_paper_parameters_and_the_rates(name: str) -> None:
    s = scenario(name)
    assert s.laws == ("paper", "default")
    for law in s.laws:
        for spec in s.specs(law).values():
            assert spec.law == law and spec.shape == "rectangle"
            assert spec.master_span_m == spec.slave_span_m == 0.5  # Lp = Lq
            assert spec.distance_m == (1.5 if name.startswith("brisk") else 2.0)  # L
            assert spec.position_tolerance_m == 0.1 and spec.yaw_tolerance_deg == 3.0
        assert s.rates(law)["mocap_hz"] == 60.0
        fleet = fleet_of(s, law)
        assert fleet.mocap.rate_hz == 60.0
        assert fleet.control.control_rate_hz == s.control_hz(law)
    assert s.control_hz("paper") == 6.0
    # The default law runs at the fleet's default rate, the one it is designed for.
    assert s.control_hz("default") == ControlConfig().control_rate_hz == 30.0
    assert 0 < s.short_duration_s < s.duration_s
    assert s.duration(short=True) == s.short_duration_s
    assert s.duration(short=True, override_s=3.0) == 3.0


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_every_drone_starts_below_its_goal(name: str) -> None:
    """Every slave hovers in its place before anything moves (a chain's masters at theirs)."""
    s = scenario(name)
    fleet = fleet_of(s)
    assert SimDynamicsConfig().takeoff_altitude_m == TAKEOFF_ALTITUDE_M
    segments = {"pointer": pointer_segment(s, start_pose(fleet))}
    for slave in s.slaves:
        own = hovering(s, fleet, slave.drone)
        error = formation_error(segments[slave.master], own, shape(s, slave.drone))
        assert np.linalg.norm(error.translation[:2]) == pytest.approx(0.0, abs=1e-9)
        offset = math.radians(slave.yaw_deg + 90.0)
        assert error.theta == pytest.approx(-offset, abs=1e-9)
        segments[slave.drone] = own
    chain = [s.master for s in s.slaves]
    assert chain[0] == "pointer" and chain[1:] == s.drones[:-1]


@pytest.mark.parametrize(
    ("name", "initial_m", "sign"), [("paper-fig4", 1.0, -1), ("paper-fig5", 1.5, 1)]
)
def test_the_lead_gives_the_papers_initial_error(name: str, initial_m: float, sign: int) -> None:
    """Fig. 4: after the pointer is brought closer |T| = 1.0 m, the slave must back away;
    Fig. 5: after it is moved away |T| = 1.5 m, the slave must close in."""
    s = scenario(name)
    assert s.reference == name.removeprefix("paper-") and s.goal == Goal("converge")
    fleet = fleet_of(s)
    script = RelativeScript(s.lead_script or "", fleet, start_pose(fleet))
    assert script.pose(0.0) == start_pose(fleet)
    end = script.pose(s.lead_s)
    own = hovering(s, fleet, "d1")
    error = formation_error(pointer_segment(s, end), own, shape(s, "d1"))
    assert error.distance_m == pytest.approx(initial_m, abs=1e-3)
    assert error.translation[2] == pytest.approx(0.1, abs=1e-9)  # the pointer 0.1 m higher
    # T points from the slave to its goal; the pointer is at the origin side (-y of d1).
    assert sign * error.translation[1] < 0
    assert math.degrees(error.theta) == pytest.approx(-10.0 if name.endswith("4") else 10.0)
    moved = np.linalg.norm(np.subtract(end.position, start_pose(fleet).position))
    assert moved == pytest.approx(math.sqrt(initial_m**2 - 0.1**2), abs=1e-3)


def _speeds(script: RelativeScript, t0: float, t1: float, dt: float = 0.05) -> list[float]:
    times = np.arange(t0, t1, dt)
    points = [np.array(script.pose(t).position) for t in times]
    return [float(np.linalg.norm(b - a) / dt) for a, b in itertools.pairwise(points)]


@pytest.mark.parametrize("name", ["moving-master", "chain5"])
def test_the_moving_masters_start_where_the_pointer_is_and_go_at_half_a_metre_a_second(
    name: str,
) -> None:
    s = scenario(name)
    fleet = fleet_of(s)
    origin = start_pose(fleet)
    script = RelativeScript(s.motion_script or "", fleet, origin)
    assert np.allclose(script.pose(0.0).position, origin.position)
    assert script.pose(0.0).yaw == pytest.approx(origin.yaw)
    speeds = _speeds(script, 0.0, s.duration_s)
    assert speeds == pytest.approx([0.5] * len(speeds), abs=1e-3)
    # The line does not turn back within a run.
    if name == "moving-master":
        x = [script.pose(t).position[0] for t in np.arange(0, s.duration_s, 0.5)]
        assert all(b > a for a, b in itertools.pairwise(x))
    assert s.motion_delay_s < s.short_duration_s


def test_the_chain_has_five_slaves_each_behind_the_one_before() -> None:
    s = scenario("chain5")
    assert [(x.drone, x.master) for x in s.slaves] == [
        ("d1", "pointer"), ("d2", "d1"), ("d3", "d2"), ("d4", "d3"), ("d5", "d4"),
    ]  # fmt: skip
    assert s.goal == Goal("chain_ratio", 2.0)
    assert scenario("moving-master").goal == Goal("steady_error", 0.10)


def _report(
    drone: str, settled: float | None, steady: float | None, end_s: float = 8.0
) -> SlaveReport:
    metrics = Metrics.model_validate(
        {
            **{k: None for k in Metrics.model_fields},
            "samples": 10,
            "flight_samples": 10,
            "flight_duration_s": end_s,
            "flight_end_s": end_s,
            "converged": settled is not None,
            "time_to_converge_s": settled,
            "steady_window_s": 2.0,
            "steady_error_mean_m": steady,
            "failsafe_s": 0.0,
            "failsafe_hover_s": 0.0,
            "landing_s": 0.0,
            "failsafe_episodes": 0,
        }
    )
    return SlaveReport(
        drone=drone,
        master="pointer",
        shape="rectangle",
        revision=1,
        position_tolerance_m=0.1,
        yaw_tolerance_deg=3.0,
        tolerances_from="assignment",
        start_ns=0,
        start_s=0.0,
        figure=f"error-{drone}.png",
        metrics=metrics,
    )


def test_the_goals() -> None:
    converge = Goal("converge")
    assert converge.check([_report("d1", 2.5, 0.02)]) == (
        True,
        "|T| ≤ Δ = 0.1 m and |θ| ≤ δ = 3° held over the last 2 s of the flight: "
        "d1 from 2.50 s to 8.00 s, steady error 0.020 m",
    )
    assert converge.check([_report("d1", None, 0.02)])[0] is False
    assert converge.check([])[0] is False
    # Issue 15's run: in band only for the last 0.65 s of an 8 s run, steady error above Δ.
    ok, why = converge.check([_report("d1", 7.35, 0.132)])
    assert not ok
    assert why == (
        "|T| ≤ Δ = 0.1 m and |θ| ≤ δ = 3° not held over the last 2 s of the flight: "
        "d1 in band only from 7.35 s to 8.00 s (0.65 s, steady error 0.132 m)"
    )
    assert converge.check([_report("d1", 6.0, 0.05)])[0] is True  # exactly W
    steady = Goal("steady_error", 0.10)
    assert steady.check([_report("d1", None, 0.08)]) == (
        True,
        "steady error (mean |T| over the last 2 s) ≤ 0.10 m: d1 0.080 m",
    )
    assert steady.check([_report("d1", None, 0.12)])[0] is False
    assert steady.check([_report("d1", None, None)])[0] is False
    ratio = Goal("chain_ratio", 2.0)
    chain = [_report(f"d{k}", None, 0.03 + 0.005 * k) for k in range(1, 6)]
    assert ratio.check(chain)[0] is True  # 0.055 <= 2 x 0.035
    chain[-1] = _report("d5", None, 0.08)
    ok, why = ratio.check(chain)
    assert not ok and "0.080/0.035" in why
    for goal in (converge, steady, ratio):
        assert "last 2 s" in goal.describe(2.0)


def test_a_runs_files_expand_through_the_launcher(tmp_path: Path) -> None:
    s = scenario("chain5")
    fleet_file, compose_file = write_run_files(s, "paper", ENDPOINTS, tmp_path, "exp-test-p")
    data = yaml.safe_load(fleet_file.read_text())
    assert [d["address"] for d in data["drones"]] == list(ENDPOINTS.addresses)
    assert data["zenoh"]["connect"] == [ENDPOINTS.router]
    assert data["api"]["port"] == ENDPOINTS.api_port
    assert data["mocap"]["options"]["port_command"] == ENDPOINTS.natnet_command_port
    parser = argparse.ArgumentParser()
    add_selection_arguments(parser)
    args = parser.parse_args(["--sim", "-f", str(compose_file)])
    _, plan = load_plan(args)
    assert plan.project == "exp-test-p" and plan.prefix == ENDPOINTS.prefix
    # Five drones: `auto` groups them by this machine's cores (two processes a role here).
    drones = [f"d{k}" for k in range(1, 6)]
    groups = drone_groups(drones, "auto")
    expected = {"router", "sim", "mocap", "api", "record"}
    expected |= {
        group_name(f"{kind}-${{drone}}", g, i)
        for kind in ("gateway", "controller")
        for i, g in enumerate(groups)
    }
    assert set(plan.services) == expected
    held = [
        d for s in plan.services.values() if s.template == "controller-${drone}" for d in s.drones
    ]
    assert held == drones
    sim = plan.services["sim"].argv
    assert "--live" in sim and str(ENDPOINTS.natnet_data_port) in sim
    assert plan.services["record"].argv[-2:] == ("-o", "run.mcap")
    assert all(spec.restart == "no" for spec in plan.services.values())
    assert all(ENDPOINTS.router in spec.argv for n, spec in plan.services.items() if n != "router")
    assert compose_data(ENDPOINTS, "p")["x-wingman"]["api_url"] == ENDPOINTS.api_url


def test_endpoints_are_fresh_each_time() -> None:
    a, b = Endpoints.allocate(5, "t"), Endpoints.allocate(5, "t")
    assert a.prefix != b.prefix
    assert len(set(a.addresses)) == 5 and all(x.startswith("127.0.") for x in a.addresses)


def test_the_player_puts_poses_at_its_rate_and_ends_on_the_scripts_last() -> None:
    s = scenario("paper-fig4")
    fleet = fleet_of(s)
    put: list[PointerSet] = []
    script = RelativeScript(s.lead_script or "", fleet, start_pose(fleet))
    player = PointerPlayer(script, put.append, rate_hz=100.0, duration_s=0.3).start()
    assert player.wait(5.0)
    assert 20 <= len(put) <= 40 and player.sent == len(put)
    last = put[-1]
    assert last.position == pytest.approx(script.pose(0.3).position)
    assert player.stop() == script.pose(0.3)
