"""``wingman up`` as a real process: signals, orphans, ps, down, logs, broken files."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from services.launcher import cmd_down, cmd_logs, cmd_ps
from services.launcher.process import pid_alive
from services.launcher.state import RunDir, ServiceState
from tests.launcher.helpers import all_gone, events, prog, read_pid, svc
from tests.support.procs import free_port, wait_for

ROOT = Path(__file__).resolve().parents[2]
UP = [sys.executable, "-m", "services", "up"]
LOGS = [sys.executable, "-m", "services", "logs"]


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    e.pop("WINGMAN_STATE_DIR", None)
    e["WINGMAN_COMPOSE_FILE"] = "wingman.compose.yaml"  # each test's own, in its cwd
    return e


def compose(work: Path, text: str) -> Path:
    path = work / "wingman.compose.yaml"
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return path


@contextlib.contextmanager
def up(work: Path, *args: str) -> Iterator[subprocess.Popen[str]]:
    """``python -m services up`` on ``work``'s compose file; killed at the end."""
    cmd = [*UP, "--state-dir", str(work / "state")]
    proc = subprocess.Popen(
        [*cmd, *args],
        cwd=work,
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=10)


def graph(work: Path) -> None:
    """router <- gw-d1, gw-d2 (each with a grandchild that ignores SIGTERM) <- api."""
    gateway = svc(work, "gw-${drone}", "--grandchild", str(work / "gc-${drone}.pid"))
    compose(
        work,
        f"""
        name: orphans
        services:
          router:
            command: {svc(work, "router")}
          gw-${{drone}}:
            x-wingman: {{per_drone: true}}
            command: {gateway}
            depends_on: [router]
          api:
            command: {svc(work, "api")}
            depends_on: ["gw-${{drone}}"]
        """,
    )


PIDFILES = ("router.pid", "gw-d1.pid", "gw-d2.pid", "gc-d1.pid", "gc-d2.pid", "api.pid")


def all_pids(work: Path) -> list[int]:
    pids = [read_pid(work / name) for name in PIDFILES]
    return [p for p in pids if p is not None] if all(pids) else []


def sentinel_pid(launcher: int) -> int | None:
    """The launcher's orphan sentinel, found by its command line."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            ppid = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if ppid == launcher and any(part.endswith(b"sentinel.py") for part in cmdline):
            return int(entry)
    return None


def ns(work: Path, **kw: object) -> argparse.Namespace:
    base = {"file": None, "project_name": "orphans", "state_dir": str(work / "state")}
    return argparse.Namespace(**{**base, **kw})


def test_sigterm_stops_the_graph_in_reverse_order_and_leaves_nothing(
    work: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    j = work / "journal"
    graph(work)
    with up(work, "--drones", "d1,d2", "--sim", "--grace", "1") as launcher:
        pids = wait_for(lambda: all_pids(work), timeout=20, what="every service and grandchild")
        sentinel = wait_for(lambda: sentinel_pid(launcher.pid), what="the sentinel")

        # ps reads the state file `up` keeps.
        assert cmd_ps.run(ns(work, json=False)) == 0
        shown = capsys.readouterr().out
        assert "project orphans: up" in shown
        for name in ("router", "gw-d1", "gw-d2", "api"):
            assert name in shown
        assert cmd_ps.run(ns(work, json=True)) == 0
        state = json.loads(capsys.readouterr().out)
        assert state["running"] and state["launcher_pid"] == launcher.pid
        assert state["services"]["gw-d1"]["pid"] == read_pid(work / "gw-d1.pid")
        assert state["services"]["api"]["state"] == "running"
        assert state["services"]["gw-d2"]["drones"] == ["d2"]
        assert state["services"]["api"]["drones"] == []

        launcher.send_signal(signal.SIGTERM)
        assert launcher.wait(timeout=20) == 0
    wait_for(lambda: all_gone([*pids, sentinel]), timeout=10, what="every child to be gone")
    stops = [e[1] for e in events(j, "term")]
    assert stops[0] == "api" and stops[-1] == "router"
    assert set(stops[1:3]) == {"gw-d1", "gw-d2"}
    state = RunDir(work / "state", "orphans").read()
    assert state is not None and not state.running and state.ended_at is not None
    assert {s.state for s in state.services.values()} == {ServiceState.STOPPED}


def test_sigkill_to_the_launcher_leaves_no_orphans(work: Path) -> None:
    graph(work)
    with up(work, "--drones", "d1,d2", "--sim") as launcher:
        pids = wait_for(lambda: all_pids(work), timeout=20, what="every service and grandchild")
        sentinel = wait_for(lambda: sentinel_pid(launcher.pid), what="the sentinel")
        launcher.kill()
        launcher.wait(timeout=10)
    wait_for(lambda: all_gone([*pids, sentinel]), timeout=10, what="every child to be gone")
    # A launcher killed outright cannot tidy its state; ps must not believe it runs.
    assert not RunDir(work / "state", "orphans").running()


def test_ctrl_c_twice_kills_at_once(work: Path) -> None:
    j = work / "journal"
    compose(
        work,
        f"""
        name: stubborn
        services:
          stubborn:
            command: {svc(work, "stubborn", "--ignore-term")}
        """,
    )
    with up(work, "--sim", "--grace", "30") as launcher:
        pid = wait_for(lambda: read_pid(work / "stubborn.pid"), timeout=20, what="stubborn")
        launcher.send_signal(signal.SIGINT)
        wait_for(lambda: events(j, "term"), what="the SIGTERM to reach it")
        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(timeout=10) == 0  # long before the 30 s grace
    wait_for(lambda: not pid_alive(pid), what="stubborn to be gone")


def test_down_logs_and_a_second_up(work: Path) -> None:
    compose(
        work,
        f"""
        name: chatty
        services:
          chatty:
            command: {svc(work, "chatty", "--print", "first line")}
        """,
    )
    log_dir = work / "kept"
    with up(work, "--sim", "--log-dir", str(log_dir)) as launcher:
        wait_for(lambda: read_pid(work / "chatty.pid"), timeout=20, what="chatty")
        rundir = RunDir(work / "state", "chatty")
        wait_for(lambda: "first line" in rundir.log_path("chatty").read_text(), what="the log")

        follower = subprocess.Popen(
            [*LOGS, "chatty", "-f", "-p", "chatty", "--state-dir", str(work / "state")],
            cwd=work,
            env=env(),
            stdout=subprocess.PIPE,
            text=True,
        )
        assert follower.stdout is not None
        assert follower.stdout.readline() == "first line\n"

        second = subprocess.run(
            [*UP, "--state-dir", str(work / "state"), "--sim"],
            cwd=work,
            env=env(),
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert second.returncode == 1 and "already up" in second.stderr

        chatty = read_pid(work / "chatty.pid")
        assert chatty is not None
        assert cmd_down.run(ns(work, project_name="chatty", timeout=20.0)) == 0
        # `down` returned: the launcher and its service have exited already
        assert cmd_down.exited(launcher.pid) and cmd_down.exited(chatty)
        assert launcher.wait(timeout=5) == 0
        # `logs -f` ends by itself once the launcher is gone.
        assert follower.wait(timeout=10) == 0
    assert cmd_down.run(ns(work, project_name="chatty", timeout=5.0)) == 0  # nothing to stop
    assert (log_dir / "chatty.log").read_text() == "first line\n"
    args = ns(work, project_name="chatty", service="chatty", follow=False, tail=1)
    assert cmd_logs.run(args) == 0


def test_not_sim_asks_the_api_to_land_before_stopping(work: Path) -> None:
    j = work / "journal"
    port = free_port()
    compose(
        work,
        f"""
        name: landing
        services:
          api:
            command: {prog(work, "--name", "api", "--journal", str(j), "--http", str(port))}
            healthcheck: {{http: "http://127.0.0.1:{port}/healthz", start_interval: 50ms}}
          drone-${{drone}}:
            x-wingman: {{per_drone: true}}
            command: {prog(work, "--name", "drone-${drone}", "--journal", str(j))}
            depends_on:
              api: {{condition: service_healthy}}
        """,
    )
    with up(work, "--drones", "d1", "--api-url", f"http://127.0.0.1:{port}") as launcher:
        wait_for(lambda: len(events(j, "start")) == 2, timeout=20, what="both services")
        launcher.send_signal(signal.SIGTERM)
        assert launcher.wait(timeout=20) == 0
        _, err = launcher.communicate()
    lines = j.read_text().splitlines()
    posts = [i for i, ln in enumerate(lines) if ln.startswith("post /api/v1/fleet/land ")]
    stops = [i for i, ln in enumerate(lines) if ln.startswith("term ")]
    assert len(posts) == 1 and len(stops) == 2
    assert posts[0] < stops[0]  # landing was asked for while everything still ran
    assert "asking the API to land every drone" in err


def test_a_broken_compose_file_starts_nothing(work: Path) -> None:
    marker = work / "started"
    compose(
        work,
        f"""
        services:
          fine:
            command: {prog(work, "--pidfile", str(marker))}
          broken:
            command: run
            restart: sometimes
            depends_on: [ghost]
        """,
    )
    result = subprocess.run(
        [*UP, "--state-dir", str(work / "state")],
        cwd=work,
        env=env(),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "wingman.compose.yaml:6: services.broken.restart: Input should be 'no'" in (
        result.stderr
    )
    assert not marker.exists()
    assert not (work / "state").exists()


def test_a_missing_program_is_caught_before_starting(work: Path) -> None:
    marker = work / "started"
    compose(
        work,
        f"""
        services:
          fine:
            command: {prog(work, "--pidfile", str(marker))}
          typo:
            command: wingman-no-such-program --flag
        """,
    )
    result = subprocess.run(
        [*UP, "--state-dir", str(work / "state")],
        cwd=work,
        env=env(),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert ":5: services.typo.command: program 'wingman-no-such-program' not found" in (
        result.stderr
    )
    assert not marker.exists()
