"""A real ``wingman api`` process: restarts keep everything; the CLI clients talk to it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from shared.bus import Bus, ZenohOptions
from shared.models import FormationAssignment, FormationStatus, MocapStatus
from tests.support.api import TOKEN, api_process, gateways_alive, http, write_fleet
from tests.support.procs import ROOT, env_for_child, wait_for, wingman_command

pytestmark = pytest.mark.integration

SQUARE = {"master": "pointer", "shape": "square"}


@pytest.fixture
def fleet_file(tmp_path: Path, zenoh_router: str) -> Path:
    return write_fleet(
        tmp_path / "fleet.yaml", connect=zenoh_router, db_path=tmp_path / "api.sqlite3"
    )


def test_a_restart_keeps_every_assignment_and_the_audit_log(
    tmp_path: Path, fleet_file: Path, zenoh_router: str
) -> None:
    items = [
        {"drone": "d1", "spec": SQUARE},
        {"drone": "d2", "spec": {"master": "d1", "shape": "square"}},
        {"drone": "d3", "spec": {"master": "d1", "shape": "square", "side": "right"}},
    ]
    with (
        api_process(tmp_path, fleet_file, instance="first") as api,
        gateways_alive(zenoh_router, api.base, ("d3",)),  # so that the clear's hover is sent
    ):
        status, _ = http("PUT", api.base + "/api/v1/formations", items, token=TOKEN)
        assert status == 200
        status, _ = http("DELETE", api.base + "/api/v1/formations/d3", token=TOKEN)
        assert status == 200
        status, body = http(
            "PUT",
            api.base + "/api/v1/formations/d2",
            {"master": "d1", "shape": "square", "side": "right"},
            token=TOKEN,
        )
        assert status == 200 and body["revision"] == 2
        graph = http("GET", api.base + "/api/v1/formations")[1]
        audit = http("GET", api.base + "/api/v1/audit")[1]
    assert [(e["action"], e["drone"]) for e in audit][:2] == [("set", "d2"), ("command", "d3")]
    assert len(audit) == 6  # three sets, a clear, its hover, a change

    with Bus(ZenohOptions(connect=(zenoh_router,))) as bus:
        republished: list[FormationAssignment] = []
        bus.subscribe(bus.keys.formation("*"), FormationAssignment, republished.append)
        with api_process(tmp_path, fleet_file, instance="second") as again:
            assert http("GET", again.base + "/api/v1/formations")[1] == graph
            assert http("GET", again.base + "/api/v1/audit")[1] == audit
            # its queryable answers for what it restored
            answers = wait_for(
                lambda: bus.query(bus.keys.formation("**"), FormationAssignment), what="reply"
            )
            assert {(a.drone, a.revision) for a in answers} == {("d1", 1), ("d2", 2)}
            alive = wait_for(lambda: bus.alive_now(bus.keys.alive("api", "*")), what="token")
            assert alive == ["wingman/alive/api/second"]
        # the restored assignments were put again on start-up (this subscriber was there)
        assert {(a.drone, a.revision) for a in republished} >= {("d1", 1), ("d2", 2)}


def wingman(*args: str, token: str | None = TOKEN, url: str) -> subprocess.CompletedProcess[str]:
    env = {"WINGMAN_API_URL": url, "WINGMAN_API_TOKEN": token or ""}
    return subprocess.run(
        wingman_command(*args),
        env=env_for_child(env),
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )


def test_the_cli_clients(tmp_path: Path, fleet_file: Path, zenoh_router: str) -> None:
    with (
        api_process(tmp_path, fleet_file) as api,
        gateways_alive(zenoh_router, api.base, ("d1", "d2", "d3")),  # d4's is not running
    ):
        url = api.base
        done = wingman(
            "formation", "set", "d2", "--master", "pointer", "--shape", "square", url=url
        )
        assert done.returncode == 0, done.stderr
        assert (
            "d2 follows pointer: square on the left, L=0.5 m, Lp=0.5 m, Lq=0.5 m (revision 1)"
            in done.stdout
        )

        done = wingman(
            "formation",
            "set",
            "d3",
            "--master",
            "d2",
            "--shape",
            "rectangle",
            "--distance",
            "1.5",
            "--side",
            "right",
            "--dry-run",
            url=url,
        )
        assert done.returncode == 0 and "dry run: nothing changed" in done.stdout

        done = wingman("formation", "set", "d1", "--master", "d1", "--shape", "square", url=url)
        assert done.returncode == 1
        assert "HTTP 422" in done.stderr and "--master: drone 'd1' cannot be its own master" in (
            done.stderr
        )

        done = wingman("formation", "list", url=url)
        assert done.returncode == 0
        assert done.stdout.splitlines()[:2] == ["pointer", "    d2  left square  r1"]

        batch = tmp_path / "batch.yaml"
        batch.write_text("- drone: d1\n  spec: {master: d2, shape: square}\n")
        done = wingman("formation", "apply", str(batch), url=url)
        assert done.returncode == 0 and "d1: set (revision 1)" in done.stdout

        done = wingman("status", url=url)
        assert done.returncode == 0
        header, *rows = done.stdout.splitlines()
        assert header.split()[:3] == ["DRONE", "LINK", "BATT"]
        assert rows[0].split()[0] == "d1" and "d2 (left)" in rows[0]
        assert "services alive: api/test" in done.stdout

        done = wingman("formation", "clear", "d1", url=url)
        assert done.returncode == 0 and "d1: formation cleared" in done.stdout

        done = wingman("land", "--all", url=url)
        assert done.returncode == 1
        assert [line.split(":")[0] for line in done.stdout.splitlines()] == ["d1", "d2", "d3"]
        assert "the gateway of d4 is not running; nothing was sent" in done.stderr
        done = wingman("land", "d4", url=url)
        assert done.returncode == 1 and "HTTP 503" in done.stderr
        assert "the gateway of d4 is not running" in done.stderr
        done = wingman("takeoff", "d1", "d9", url=url)
        assert done.returncode == 1 and "d1: takeoff sent" in done.stdout
        assert "no drone 'd9'" in done.stderr
        done = wingman("takeoff", "--all", url=url)
        assert done.returncode == 2 and "--all is only for" in done.stderr

        done = wingman("emergency", "d1", token="wrong-token-0123456789", url=url)
        assert done.returncode == 1 and "HTTP 401" in done.stderr
    done = wingman("status", url=api.base)
    assert done.returncode == 1 and "cannot reach the Wingman API" in done.stderr


def test_schemathesis_finds_no_server_error_and_no_schema_break(
    tmp_path: Path, fleet_file: Path, zenoh_router: str
) -> None:
    cli = Path(sys.executable).with_name("schemathesis")
    if not cli.exists():
        pytest.fail(
            f"schemathesis is not installed next to {sys.executable}: pip install -e .[dev]"
        )
    with (
        api_process(tmp_path, fleet_file) as api,
        gateways_alive(zenoh_router, api.base, ("d1", "d2", "d3", "d4")),
    ):
        command: list[Any] = [
            str(cli),
            "run",
            f"{api.base}/openapi.json",
            "--checks",
            "not_a_server_error,response_schema_conformance,status_code_conformance,"
            "content_type_conformance",
            "--max-examples",
            "15",
            "--phases",
            "examples,coverage,fuzzing",
            "--header",
            f"Authorization: Bearer {TOKEN}",
            "--max-time",
            "35",
            "--seed",
            "1",
            "--workers",
            "1",
            "--suppress-health-check",
            "all",
        ]
        done = subprocess.run(
            command,
            capture_output=True,
            text=True,
            timeout=60,
            cwd=tmp_path,
            env=env_for_child({"NO_COLOR": "1"}),
        )
    # bounded: 35 s of fuzzing (--max-time), killed at 50 s (timeout) whatever happens
    report = done.stdout[-6000:] + done.stderr[-2000:]
    assert done.returncode == 0, report
    assert "No issues found" in done.stdout or " passed" in done.stdout, report


def test_the_stream_over_a_real_websocket(
    tmp_path: Path, fleet_file: Path, zenoh_router: str
) -> None:
    import json

    from websockets.sync.client import connect

    from tests.support.api import pose

    with (
        api_process(tmp_path, fleet_file) as api,
        Bus(ZenohOptions(connect=(zenoh_router,))) as bus,
        connect(api.base.replace("http", "ws") + "/api/v1/stream?bodies=d1") as ws,
    ):
        seq = 0

        def frame() -> Any:
            nonlocal seq
            seq += 1
            bus.put(bus.keys.body_pose("d1"), pose("d1", seq))
            try:
                return json.loads(ws.recv(timeout=0.2))
            except TimeoutError:
                return None

        got = wait_for(frame, what="a frame from the real server")
    assert got["type"] == "frame" and got["poses"][0]["body"] == "d1"


def test_status_shows_each_controller_s_rate_and_the_mocap_line(
    tmp_path: Path, fleet_file: Path, zenoh_router: str
) -> None:
    """A controller that falls behind says so in ``wingman status``, and so does ingestion
    that drops frames (its MocapStatus, through GET /api/v1/mocap)."""
    with (
        api_process(tmp_path, fleet_file) as api,
        Bus(ZenohOptions(connect=(zenoh_router,))) as bus,
    ):
        done = wingman("status", url=api.base)
        assert done.returncode == 0, done.stderr
        assert "mocap: no status heard" in done.stdout
        status = FormationStatus(
            drone="d1", stamp_ns=1, revision=1, state="tracking", command_rate_hz=21.5,
            lagging=True,
        )  # fmt: skip
        mocap = MocapStatus(
            stamp_ns=1, source="optitrack", connected=True, frames=1200, rate_hz=96.5,
            jitter_ms=2.0, dropped_frames=340, nonfinite=0, jumps=0, tracked=["d1", "pointer"],
        )  # fmt: skip

        def shown() -> str | None:
            bus.put(bus.keys.formation_status("d1"), status)
            bus.put(bus.keys.mocap_status(), mocap)
            out = wingman("status", url=api.base).stdout
            return out if "BEHIND" in out and "96.5 Hz" in out else None

        out = wait_for(shown, timeout=20, interval=0.2, what="the rate and the mocap line")
        (d1,) = [line for line in out.splitlines() if line.startswith("d1 ")]
        assert "21.5 BEHIND" in d1
        assert "mocap: optitrack connected, 96.5 Hz, 340 frames dropped since start" in out
