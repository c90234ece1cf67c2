"""Issue 15, through a real ``wingman api`` and the ``wingman`` CLI as a user runs them:
a new run of ``wingman up`` flies no old formation, spans come from the fleet file, a
command nothing would fly fails, and ``formation clear --all`` clears every drone."""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import pytest
import yaml

from tests.support.api import api_process, fleet_data, http, ready
from tests.support.procs import ROOT, env_for_child, free_port, wait_for, wingman_command

pytestmark = pytest.mark.integration


@pytest.fixture
def fleet_file(tmp_path: Path, zenoh_router: str) -> Path:
    data = fleet_data(connect=zenoh_router, db_path=tmp_path / "api.sqlite3")
    for drone in data["drones"]:
        drone["marker_span_m"] = 1.0
    data["drones"][3]["marker_span_m"] = 0.6
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def cli(base: str, *argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        wingman_command(*argv),
        env=env_for_child({"WINGMAN_API_URL": base, "WINGMAN_API_TOKEN": ""}),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def in_force(base: str) -> dict[str, str]:
    graph = http("GET", base + "/api/v1/formations")[1]
    return {d: a["spec"]["master"] for d, a in graph["assignments"].items()}


CHAIN = {"d2": "d1", "d3": "d2"}


def test_a_new_run_starts_with_no_formation_and_restore_brings_it_back(
    tmp_path: Path, fleet_file: Path
) -> None:
    run1 = {"WINGMAN_RUN": "lab-1"}
    with api_process(tmp_path, fleet_file, token=None, env=run1) as api:
        for drone, master in CHAIN.items():
            out = cli(api.base, "formation", "set", drone, "--master", master, "--shape", "square")
            assert out.returncode == 0, out.stderr
    # the launcher restarts the API inside the same run: what was in force stays in force
    with api_process(tmp_path, fleet_file, token=None, env=run1) as api:
        assert in_force(api.base) == CHAIN
    # the next day's `wingman up`: nothing in force, and the log says what was kept
    with api_process(tmp_path, fleet_file, token=None, env={"WINGMAN_RUN": "lab-2"}) as api:
        assert in_force(api.base) == {}
        log = api.log.read_text()
        assert "previous run's 2 formation(s) are not in force" in log, log
        assert "d2 -> d1 (square, left), d3 -> d2 (square, left)" in log, log
        assert "no formation in force" in log, log
        out = cli(api.base, "formation", "restore")
        assert out.returncode == 0, out.stderr
        assert in_force(api.base) == CHAIN
    # started on its own (no run): restores what was in force, as before
    with api_process(tmp_path, fleet_file, token=None) as api:
        assert in_force(api.base) == CHAIN
        assert "restored 2 formation(s)" in api.log.read_text()
    # `wingman up --restore`: a new run that keeps them
    keep = {"WINGMAN_RUN": "lab-3", "WINGMAN_RESTORE_FORMATIONS": "1"}
    with api_process(tmp_path, fleet_file, token=None, env=keep) as api:
        assert in_force(api.base) == CHAIN


def test_spans_come_from_the_fleet_file_and_warnings_show_on_every_set(
    tmp_path: Path, fleet_file: Path
) -> None:
    with api_process(tmp_path, fleet_file, token=None) as api:
        out = cli(api.base, "formation", "set", "d2", "--master", "d1", "--shape", "square")
        assert out.returncode == 0, out.stderr
        assert "L=1.0 m, Lp=1.0 m, Lq=1.0 m" in out.stdout, out.stdout
        assert "warning" not in out.stdout
        spec = http("GET", api.base + "/api/v1/formations/d2")[1]["spec"]
        assert (spec["distance_m"], spec["master_span_m"], spec["slave_span_m"]) == (1, 1, 1)
        # a span given is kept, and the warning that applies is printed on a real set
        out = cli(
            api.base, "formation", "set", "d3", "--master", "d2", "--shape", "square",
            "--master-span", "0.5",
        )  # fmt: skip
        assert out.returncode == 0, out.stderr
        assert "master_span_m 0.5 differs from the marker_span_m 1.0 of 'd2'" in out.stdout
        # a trapezoid names its Lq; its Lp is still the master's
        out = cli(
            api.base, "formation", "set", "d4", "--master", "d1", "--shape", "trapezoid",
            "--distance", "1.5", "--side", "right", "--slave-span", "0.6",
        )  # fmt: skip
        assert out.returncode == 0, out.stderr
        assert "Lp=1.0 m, Lq=0.6 m" in out.stdout, out.stdout
        # an error names the option, in the CLI's words, and the Lp it was checked against
        out = cli(
            api.base, "formation", "set", "d4", "--master", "d1", "--shape", "trapezoid",
            "--distance", "1.5",
        )  # fmt: skip
        assert out.returncode == 1
        assert (
            "  --slave-span: a trapezoid needs --slave-span (Lq) different from Lp = 1.0\n"
            in out.stderr
        ), out.stderr
        assert "None" not in out.stderr and "slave_span_m" not in out.stderr
        # every field `formation set` has an option for is named by that option
        out = cli(
            api.base, "formation", "set", "d4", "--master", "d1", "--shape", "rectangle",
            "--distance", "-1", "--master-span", "0", "--position-tolerance", "-0.1",
            "--yaw-tolerance-deg", "400",
        )  # fmt: skip
        assert out.returncode == 1
        for option in ("--distance", "--master-span", "--position-tolerance"):
            assert f"\n  {option}: {option} must be a positive finite length" in out.stderr
        assert "\n  --yaw-tolerance-deg: --yaw-tolerance-deg must be in (0, 180)" in out.stderr
        nan = cli(
            api.base, "formation", "set", "d4", "--master", "d1", "--shape", "square",
            "--altitude-offset", "nan",
        )  # fmt: skip
        assert nan.returncode == 1
        assert "\n  --altitude-offset: Input should be a finite number" in nan.stderr
        for err in (out.stderr, nan.stderr):
            assert "_m" not in err and "body." not in err, err
        # the same over HTTP, as a script would
        status, body = http(
            "PUT", api.base + "/api/v1/formations/d2", {"master": "d1", "shape": "square"}
        )
        assert status == 200 and body["spec"]["master_span_m"] == 1.0

        out = cli(api.base, "formation", "clear", "--all")
        assert out.returncode == 0, out.stderr
        assert "formations cleared: d2, d3, d4" in out.stdout, out.stdout
        assert in_force(api.base) == {}


def test_a_command_with_no_gateway_fails_with_the_reason(tmp_path: Path, fleet_file: Path) -> None:
    with api_process(tmp_path, fleet_file, token=None) as api:
        out = cli(api.base, "takeoff", "d1", "d2")
        assert out.returncode == 1
        assert "the gateway of d1 is not running" in out.stderr, out.stderr
        assert "the gateway of d2 is not running" in out.stderr, out.stderr
        assert "sent (seq" not in out.stdout
        out = cli(api.base, "land", "--all")
        assert out.returncode == 1 and "gateway of d3 is not running" in out.stderr


def test_clients_find_the_api_from_the_fleet_file(tmp_path: Path, fleet_file: Path) -> None:
    def status(*argv: str, **env: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            wingman_command("status", *argv),
            env=env_for_child({"WINGMAN_API_URL": "", "WINGMAN_FLEET": "", **env}),
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=60,
        )

    port = free_port()
    data = yaml.safe_load(fleet_file.read_text())
    data["api"]["port"] = port
    fleet_file.write_text(yaml.safe_dump(data))
    with api_process(tmp_path, fleet_file, token=None, port=port) as api:
        assert status("--config", str(fleet_file)).returncode == 0
        assert status(WINGMAN_FLEET=str(fleet_file)).returncode == 0
        assert status("--url", api.base, "--config", "/nonexistent.yaml").returncode == 0
        refused = status(WINGMAN_API_URL=f"http://127.0.0.1:{free_port()}")  # nothing there
        assert refused.returncode == 1
        for option in ("--url", "$WINGMAN_API_URL", "--config", "$WINGMAN_FLEET"):
            assert option in refused.stderr, refused.stderr
    # `wingman up` takes --config too
    up = subprocess.run(
        wingman_command("up", "--config", str(fleet_file), "--sim", "--dry-run"),
        env=env_for_child({"WINGMAN_STATE_DIR": str(tmp_path / "state")}),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert up.returncode == 0, up.stderr
    assert str(fleet_file) in up.stdout


def test_the_api_stops_cleanly_on_sigterm_and_warns_of_nothing(
    tmp_path: Path, fleet_file: Path
) -> None:
    port = free_port()
    log = tmp_path / "api.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            wingman_command("api", "--config", str(fleet_file), "--port", str(port)),
            env=env_for_child({"WINGMAN_API_TOKEN": "", "PYTHONWARNINGS": "default"}),
            cwd=ROOT,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
        try:
            base = f"http://127.0.0.1:{port}"
            wait_for(lambda: ready(base) or proc.poll() is not None, timeout=30, what="ready")
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=20) == 0, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    text = log.read_text()
    assert "Warning" not in text and "Traceback" not in text, text
