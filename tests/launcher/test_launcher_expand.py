"""Per-drone expansion, profiles, substitution and dependency resolution."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from services.launcher.compose import load_compose
from services.launcher.expand import (
    Plan,
    active_profiles,
    drone_groups,
    expand,
    needs_drones,
    split_command,
)
from shared.errors import ConfigError

GRAPH = """
name: lab
x-wingman:
  restart: {max_restarts: 2, backoff: 1s}
services:
  router:
    command: wingman router --prefix ${prefix}
    healthcheck: {liveliness: "router/*"}
  sim:
    profiles: [sim]
    command: wingman sim --config ${fleet}
    depends_on: [router]
  mocap:
    profiles: [real]
    command: wingman mocap
    depends_on: [router]
  gateway-${drone}:
    x-wingman: {per_drone: true, restart: {backoff: 0.1s}}
    command: [wingman, gateway, --drone, "${drone}", --config, "${fleet}"]
    environment: {DRONE: "${drone}", LITERAL: "$$drone"}
    depends_on:
      router: {condition: service_healthy}
      sim: {condition: service_started}
    healthcheck: {liveliness: "gateway/${drone}"}
  controller-${drone}:
    x-wingman: {per_drone: true}
    command: wingman controller --drone ${drone}
    depends_on:
      gateway-${drone}: {condition: service_healthy}
  api:
    command: wingman api
    depends_on: ["gateway-${drone}"]
    healthcheck: {http: "http://127.0.0.1:8000/healthz"}
  record:
    profiles: [record]
    command: wingman record
    depends_on: [router]
"""


def compose_file(tmp_path: Path, text: str = GRAPH) -> Path:
    path = tmp_path / "wingman.compose.yaml"
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return path


def plan_for(
    path: Path, drones: list[str], *, sim: bool, record: bool = True, per_process=None
) -> Plan:
    return expand(
        load_compose(path),
        drones=drones,
        profiles=active_profiles(sim=sim, record=record),
        variables={"prefix": "lab", "python": "/usr/bin/python3", "fleet": "/etc/fleet.yaml"},
        environ={},
        project="lab",
        drones_per_process=per_process,
    )


def test_one_service_per_drone_with_the_same_drones_dependencies(tmp_path: Path) -> None:
    plan = plan_for(compose_file(tmp_path), ["d1", "d2"], sim=True)
    assert list(plan.services) == [
        "router",
        "sim",
        "record",
        "gateway-d1",
        "gateway-d2",
        "controller-d1",
        "controller-d2",
        "api",
    ]
    gw = plan.services["gateway-d2"]
    assert gw.argv == ("wingman", "gateway", "--drone", "d2", "--config", "/etc/fleet.yaml")
    assert gw.environment == {"DRONE": "d2", "LITERAL": "$drone"}
    assert dict(gw.depends_on) == {"router": "service_healthy", "sim": "service_started"}
    assert gw.health is not None and gw.health.target == "lab/alive/gateway/d2"
    assert gw.drones == ("d2",) and gw.template == "gateway-${drone}"
    assert gw.uses_fleet
    assert dict(plan.services["controller-d1"].depends_on) == {"gateway-d1": "service_healthy"}
    # A service that is not per-drone waits for every drone's.
    assert dict(plan.services["api"].depends_on) == {
        "gateway-d1": "service_started",
        "gateway-d2": "service_started",
    }
    assert plan.services["router"].argv == ("wingman", "router", "--prefix", "lab")


def test_restart_limits_merge_file_and_service(tmp_path: Path) -> None:
    plan = plan_for(compose_file(tmp_path), ["d1"], sim=True)
    assert plan.services["router"].limits.max_restarts == 2
    assert plan.services["router"].limits.backoff == 1.0
    assert plan.services["gateway-d1"].limits.max_restarts == 2
    assert plan.services["gateway-d1"].limits.backoff == 0.1


def test_profiles_sim_real_record(tmp_path: Path) -> None:
    real = plan_for(compose_file(tmp_path), ["d1"], sim=False, record=False)
    assert "sim" not in real.services and "record" not in real.services
    assert "mocap" in real.services
    # The dependency on the disabled sim is dropped, and said so.
    assert dict(real.services["gateway-d1"].depends_on) == {"router": "service_healthy"}
    assert ("gateway-d1", "sim") in real.dropped
    sim = plan_for(compose_file(tmp_path), ["d1"], sim=True)
    assert "sim" in sim.services and "mocap" not in sim.services and "record" in sim.services


def test_adding_a_drone_adds_its_services(tmp_path: Path) -> None:
    path = compose_file(tmp_path)
    two = plan_for(path, ["d1", "d2"], sim=True)
    three = plan_for(path, ["d1", "d2", "d3"], sim=True)
    assert set(three.services) - set(two.services) == {"gateway-d3", "controller-d3"}


def test_no_drones_means_no_per_drone_services(tmp_path: Path) -> None:
    plan = plan_for(compose_file(tmp_path), [], sim=True)
    assert not any(s.drones for s in plan.services.values())
    assert dict(plan.services["api"].depends_on) == {}


def test_needs_drones_only_for_enabled_per_drone_services(tmp_path: Path) -> None:
    compose = load_compose(
        compose_file(
            tmp_path,
            """
            services:
              a:
                command: run
              b-${drone}:
                profiles: [extra]
                x-wingman: {per_drone: true}
                command: run
            """,
        )
    )
    assert not needs_drones(compose, {"real"})
    assert needs_drones(compose, {"extra"})


def test_select_keeps_what_a_service_depends_on(tmp_path: Path) -> None:
    plan = plan_for(compose_file(tmp_path), ["d1", "d2"], sim=True).select(["controller-d1"])
    assert list(plan.services) == ["router", "sim", "gateway-d1", "controller-d1"]
    with pytest.raises(ConfigError, match="no service 'nope'"):
        plan.select(["nope"])


def test_expanded_name_clash_is_an_error(tmp_path: Path) -> None:
    path = compose_file(
        tmp_path,
        """
        services:
          gw-d1:
            command: run
          gw-${drone}:
            x-wingman: {per_drone: true}
            command: run
        """,
    )
    with pytest.raises(ConfigError) as info:
        plan_for(path, ["d1"], sim=False)
    assert info.value.problems[0][1] == 4
    assert "'gw-d1'" in info.value.problems[0][2]


def test_bad_drone_ids_are_refused(tmp_path: Path) -> None:
    path = compose_file(tmp_path)
    with pytest.raises(ConfigError, match="not a usable drone id"):
        plan_for(path, ["d 1"], sim=True)
    with pytest.raises(ConfigError, match="given twice"):
        plan_for(path, ["d1", "d1"], sim=True)


def test_string_commands_run_without_a_shell_unless_needed() -> None:
    assert split_command("wingman gateway --drone ${drone}") == (
        ["wingman", "gateway", "--drone", "${drone}"],
        False,
    )
    assert split_command("python -c 'import a; a.b()'") == (
        ["python", "-c", "import a; a.b()"],
        False,
    )
    assert split_command("producer | consumer")[1]
    assert split_command("a && b")[1]
    assert split_command("run > out.log")[1]


def test_shell_commands_are_substituted_whole(tmp_path: Path) -> None:
    path = compose_file(
        tmp_path,
        """
        services:
          a:
            command: echo ${prefix} | cat
        """,
    )
    plan = plan_for(path, [], sim=False)
    spec = plan.services["a"]
    assert spec.shell and spec.argv == ("/bin/sh", "-c", "echo lab | cat")


def test_drone_groups_one_each_for_a_small_fleet_one_per_core_for_a_large_one() -> None:
    small = ["d1", "d2", "d3"]
    assert drone_groups(small, "auto", cores=2) == [("d1",), ("d2",), ("d3",)]
    fifty = [f"d{i}" for i in range(1, 51)]
    groups = drone_groups(fifty, "auto", cores=2)
    assert [len(g) for g in groups] == [25, 25]
    assert [d for g in groups for d in g] == fifty
    assert [len(g) for g in drone_groups(fifty[:10], 4)] == [4, 3, 3], "spread evenly"
    assert drone_groups(fifty[:3], 1) == [("d1",), ("d2",), ("d3",)]
    assert [len(g) for g in drone_groups(fifty[:7], "auto", cores=3)] == [3, 2, 2]


def test_grouped_processes_hold_several_drones_with_matching_dependencies(
    tmp_path: Path,
) -> None:
    drones = [f"d{i}" for i in range(1, 6)]
    plan = plan_for(compose_file(tmp_path), drones, sim=True, per_process=3)
    assert [n for n in plan.services if n.startswith(("gateway", "controller"))] == [
        "gateway-g1",
        "gateway-g2",
        "controller-g1",
        "controller-g2",
    ]
    gw = plan.services["gateway-g1"]
    assert gw.drones == ("d1", "d2", "d3")
    assert gw.argv == ("wingman", "gateway", "--drone", "d1,d2,d3", "--config", "/etc/fleet.yaml")
    assert gw.health is not None
    assert gw.health.keys == tuple(f"lab/alive/gateway/d{i}" for i in (1, 2, 3))
    assert dict(plan.services["controller-g2"].depends_on) == {"gateway-g2": "service_healthy"}
    assert dict(plan.services["api"].depends_on) == {
        "gateway-g1": "service_started",
        "gateway-g2": "service_started",
    }
    # a group of one keeps the drone's own name
    plan = plan_for(compose_file(tmp_path), drones, sim=True, per_process=4)
    assert plan.services["gateway-g2"].drones == ("d4", "d5")
    one = plan_for(compose_file(tmp_path), ["d1", "d2"], sim=True, per_process=1)
    assert "gateway-d2" in one.services
