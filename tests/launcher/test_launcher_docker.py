"""``wingman compose --docker`` (checked by parsing what it writes) and ``wingman health``."""

from __future__ import annotations

import argparse
import json
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
import yaml

from services.launcher import cmd_compose, cmd_health
from services.launcher.docker import CONTAINER_FLEET, CONTAINER_RUNS, IMAGE, duration
from tests.support.procs import free_port

if TYPE_CHECKING:
    import zenoh

ROOT = Path(__file__).resolve().parents[2]

COMPOSE = """
name: lab
services:
  router:
    command: wingman router --config ${fleet} --prefix ${prefix}
    restart: on-failure
    healthcheck: {liveliness: "router/*", interval: 1s, start_period: 5s}
  sim:
    profiles: [sim]
    command: ${python} -m services sim
    depends_on:
      router: {condition: service_healthy}
  gateway-${drone}:
    x-wingman: {per_drone: true}
    command: [wingman, gateway, --drone, "${drone}", --note, "$$HOME"]
    environment: {DRONE: "${drone}", FROM_HOST: null}
    depends_on:
      router: {condition: service_healthy}
      sim: {condition: service_started}
    restart: always
    healthcheck: {liveliness: "gateway/${drone}", start_interval: 100ms}
    stop_grace_period: 10s
  api:
    command: wingman api
    working_dir: sub
    depends_on: ["gateway-${drone}"]
    healthcheck: {http: "http://127.0.0.1:8000/healthz", timeout: 1500ms}
  check:
    command: wingman check
    healthcheck: {test: ["CMD", "true"]}
  record:
    command: wingman record --config ${fleet} --runs-dir ${runs_dir}
"""


def options(tmp_path: Path, **kw: object) -> argparse.Namespace:
    base: dict[str, object] = {
        "file": str(tmp_path / "wingman.compose.yaml"),
        "project_name": None,
        "state_dir": None,
        "project_directory": None,
        "fleet": str(tmp_path / "fleet.yaml"),
        "drones": "d1,d2",
        "sim": True,
        "no_record": False,
        "profile": [],
        "prefix": None,
        "services": [],
        "docker": True,
        "output": str(tmp_path / "out" / "docker-compose.yaml"),
        "connect": ["tcp/127.0.0.1:7447"],
        "grace": 5.0,
        "context": None,
        "runs_dir": str(tmp_path / "day1" / "runs"),
    }
    return argparse.Namespace(**{**base, **kw})


@pytest.fixture
def written(tmp_path: Path) -> dict:
    (tmp_path / "wingman.compose.yaml").write_text(textwrap.dedent(COMPOSE).lstrip())
    assert cmd_compose.run(options(tmp_path)) == 0
    return yaml.safe_load((tmp_path / "out" / "docker-compose.yaml").read_text())


def test_one_image_host_network_per_drone_services(written: dict, tmp_path: Path) -> None:
    services = written["services"]
    assert written["name"] == "lab"
    assert list(services) == [
        "router", "check", "record", "sim", "gateway-d1", "gateway-d2", "api",
    ]  # fmt: skip
    for svc in services.values():
        assert svc["image"] == IMAGE
        assert svc["network_mode"] == "host"
        assert svc["init"] is True
        build = svc["build"]
        context = (tmp_path / "out" / build["context"]).resolve()
        assert context == ROOT
        assert (context / build["dockerfile"]).is_file()
    gw = services["gateway-d2"]
    assert gw["command"] == ["wingman", "gateway", "--drone", "d2", "--note", "$$HOME"]
    assert gw["environment"]["DRONE"] == "d2" and gw["environment"]["FROM_HOST"] is None
    assert gw["restart"] == "always" and gw["stop_grace_period"] == "10s"
    assert services["sim"]["command"] == ["python", "-m", "services", "sim"]
    router = services["router"]
    assert router["command"][2:4] == ["--config", CONTAINER_FLEET]
    assert router["volumes"] == [f"{tmp_path / 'fleet.yaml'}:{CONTAINER_FLEET}:ro"]
    assert "volumes" not in gw
    # the recorder writes to the host's runs directory, mounted into its container
    record = services["record"]
    assert record["command"][-2:] == ["--runs-dir", CONTAINER_RUNS]
    assert record["volumes"] == [
        f"{tmp_path / 'fleet.yaml'}:{CONTAINER_FLEET}:ro",
        f"{tmp_path / 'day1' / 'runs'}:{CONTAINER_RUNS}",
    ]
    assert services["api"]["working_dir"] == "/app/sub"
    assert services["router"]["restart"] == "on-failure"
    assert services["api"]["restart"] == "no"


def test_dependencies_keep_their_conditions(written: dict) -> None:
    services = written["services"]
    assert services["gateway-d1"]["depends_on"] == {
        "router": {"condition": "service_healthy"},
        "sim": {"condition": "service_started"},
    }
    assert services["api"]["depends_on"] == {
        "gateway-d1": {"condition": "service_started"},
        "gateway-d2": {"condition": "service_started"},
    }
    assert "depends_on" not in services["router"]


def test_healthchecks_become_commands(written: dict) -> None:
    services = written["services"]
    router = services["router"]["healthcheck"]
    assert router["test"][:5] == [
        "CMD",
        "wingman",
        "health",
        "--liveliness",
        "wingman/alive/router/*",
    ]
    assert router["test"][5:7] == ["--connect", "tcp/127.0.0.1:7447"]
    assert router["interval"] == "1s" and router["start_period"] == "5s"
    assert "start_interval" not in router
    assert services["gateway-d1"]["healthcheck"]["start_interval"] == "100ms"
    api = services["api"]["healthcheck"]
    assert api["test"][:2] == ["CMD", "curl"] and api["test"][-1] == "http://127.0.0.1:8000/healthz"
    assert api["timeout"] == "1500ms"
    assert services["check"]["healthcheck"]["test"] == ["CMD", "true"]


def test_profiles_decide_what_is_written(tmp_path: Path) -> None:
    (tmp_path / "wingman.compose.yaml").write_text(textwrap.dedent(COMPOSE).lstrip())
    assert cmd_compose.run(options(tmp_path, sim=False)) == 0
    doc = yaml.safe_load((tmp_path / "out" / "docker-compose.yaml").read_text())
    assert "sim" not in doc["services"]
    assert "sim" not in doc["services"]["gateway-d1"]["depends_on"]


def test_plain_compose_prints_the_expanded_graph(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "wingman.compose.yaml").write_text(textwrap.dedent(COMPOSE).lstrip())
    assert cmd_compose.run(options(tmp_path, docker=False, output=None)) == 0
    out = capsys.readouterr().out
    assert "gateway-d2: wingman gateway --drone d2 --note $HOME" in out
    assert "after: router (healthy), sim" in out


def test_durations_in_docker_form() -> None:
    assert duration(5) == "5s"
    assert duration(0.25) == "250ms"
    assert duration(90) == "90s"


@pytest.fixture
def zenoh_router() -> Iterator[tuple[str, zenoh.Session]]:
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    try:
        yield endpoint, session
    finally:
        session.close()


def test_health_command_liveliness(zenoh_router: tuple[str, zenoh.Session]) -> None:
    endpoint, session = zenoh_router
    args = argparse.Namespace(
        liveliness=["wingman/alive/gateway/d1"], http=None, connect=[endpoint], timeout=1.0
    )
    assert cmd_health.run(args) == 1
    token = session.liveliness().declare_token("wingman/alive/gateway/d1")
    try:
        assert cmd_health.run(args) == 0
        # a process holding two drones is healthy only once both tokens are
        args.liveliness = ["wingman/alive/gateway/d1", "wingman/alive/gateway/d2"]
        assert cmd_health.run(args) == 1
        second = session.liveliness().declare_token("wingman/alive/gateway/d2")
        try:
            assert cmd_health.run(args) == 0
        finally:
            second.undeclare()
    finally:
        token.undeclare()


def test_health_command_without_a_router_is_unhealthy() -> None:
    args = argparse.Namespace(
        liveliness=["wingman/alive/x"],
        http=None,
        connect=[f"tcp/127.0.0.1:{free_port()}"],
        timeout=0.5,
    )
    assert cmd_health.run(args) == 1
    args = argparse.Namespace(
        liveliness=None, http=f"http://127.0.0.1:{free_port()}/healthz", connect=None, timeout=0.5
    )
    assert cmd_health.run(args) == 1
