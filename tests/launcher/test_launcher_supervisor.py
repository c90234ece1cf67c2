"""The supervisor, in this process, on graphs of small test programs."""

from __future__ import annotations

import asyncio
import io
import json
import logging
import re
import textwrap
import time
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path

import pytest

from services.launcher.hooks import land_fleet
from services.launcher.output import LogRouter
from services.launcher.supervisor import Supervisor, SupervisorOptions
from tests.launcher.helpers import (
    all_gone,
    async_wait_for,
    events,
    journal,
    make_plan,
    prog,
    read_pid,
    run_until,
)
from tests.support.procs import free_port


def compose(work: Path, text: str) -> Path:
    path = work / "wingman.compose.yaml"
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return path


def supervisor(
    work: Path,
    text: str,
    *,
    drones: tuple[str, ...] = (),
    grace: float = 2.0,
    connect: list[str] | None = None,
    before_stop: Callable[[], Awaitable[None]] | None = None,
) -> Supervisor:
    plan = make_plan(compose(work, text), drones=drones)
    logs = LogRouter(plan.services, console=io.StringIO(), colour=False, state_logs=work)
    options = SupervisorOptions(grace=grace, zenoh_connect=connect or ["tcp/127.0.0.1:1"])
    if before_stop is not None:
        options.before_stop = before_stop
    return Supervisor(plan, logs=logs, options=options)


def starts(path: Path) -> list[str]:
    return [e[1] for e in events(path, "start")]


def terms(path: Path) -> list[str]:
    return [e[1] for e in events(path, "term")]


def restart_delays(path: Path) -> list[float]:
    """From each exit to the next start (the backoff, plus the program's start-up)."""
    exits = [float(e[-1]) for e in events(path, "exit")]
    begins = [float(e[-1]) for e in events(path, "start")]
    return [b - a for a, b in zip(exits, begins[1:], strict=False)]


def logged_delays(caplog: pytest.LogCaptureFixture) -> list[float]:
    """The delays of the launcher's ``restart N in D s`` lines."""
    found = (re.search(r"; restart \d+ in ([\d.]+) s$", r.getMessage()) for r in caplog.records)
    return [float(m[1]) for m in found if m]


def test_dependency_order_then_reverse_order_stop(work: Path) -> None:
    j = work / "journal"
    sup = supervisor(
        work,
        f"""
        services:
          c:
            command: {prog(work, "--name", "c", "--journal", str(j))}
            depends_on: [b]
          b:
            command: {prog(work, "--name", "b", "--journal", str(j))}
            depends_on:
              router: {{condition: service_started}}
          router:
            command: {prog(work, "--name", "router", "--journal", str(j))}
          solo:
            command: {prog(work, "--name", "solo", "--journal", str(j))}
        """,
    )

    async def scenario() -> int:
        task = asyncio.ensure_future(sup.run())
        await async_wait_for(lambda: len(starts(j)) == 4, what="four starts")
        assert sup.runners["c"].state == "running"
        sup.request_stop()
        return await run_until(task, 15)

    assert asyncio.run(scenario()) == 0
    # service_started: a dependent is started once its dependency's process is (not once
    # that program got going), so the order to check is the launcher's, not the journal's.
    began = {name: r.started_at or 0.0 for name, r in sup.runners.items()}
    assert began["router"] < began["b"] < began["c"]
    stops = terms(j)
    assert stops.index("c") < stops.index("b") < stops.index("router")
    assert {r.state for r in sup.runners.values()} == {"stopped"}


def test_http_health_gates_the_dependent(work: Path) -> None:
    j = work / "journal"
    ready = work / "web-ready"
    port = free_port()
    opening = ["--http", str(port), "--http-delay", "0.6", "--ready-file", str(ready)]
    web = prog(work, "--name", "web", "--journal", str(j), *opening)
    sup = supervisor(
        work,
        f"""
        services:
          web:
            command: {web}
            healthcheck:
              http: "http://127.0.0.1:{port}/healthz"
              start_interval: 50ms
          client:
            command: {prog(work, "--name", "client", "--journal", str(j), "--require", str(ready))}
            depends_on:
              web: {{condition: service_healthy}}
        """,
    )

    async def scenario() -> None:
        task = asyncio.ensure_future(sup.run())
        await async_wait_for(lambda: "web" in starts(j), what="web to start")
        # web runs but its port opens only 0.6 s later: the client must still wait.
        assert "client" not in starts(j)
        assert sup.runners["client"].state == "waiting"
        await async_wait_for(lambda: "client" in starts(j), what="client to start")
        assert sup.runners["web"].health == "healthy"
        sup.request_stop()
        await run_until(task, 15)

    asyncio.run(scenario())
    assert events(j, "saw") == [["saw", str(ready), "yes", events(j, "saw")[0][3]]]


@pytest.fixture
def zenoh_router() -> Iterator[str]:
    """A real Zenoh router session in this process, on its own port."""
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    try:
        yield endpoint
    finally:
        session.close()


def test_liveliness_health_gates_the_dependent(work: Path, zenoh_router: str) -> None:
    j = work / "journal"
    token = ["--liveliness", "${prefix}/alive/gw/${drone}", "--liveliness-delay", "0.4"]
    gw = prog(work, "--name", "gw-${drone}", "--journal", str(j), "--connect", zenoh_router, *token)
    sup = supervisor(
        work,
        f"""
        services:
          gw-${{drone}}:
            x-wingman: {{per_drone: true}}
            command: {gw}
            healthcheck: {{liveliness: "gw/${{drone}}", start_interval: 50ms}}
          ctl-${{drone}}:
            x-wingman: {{per_drone: true}}
            command: {prog(work, "--name", "ctl-${drone}", "--journal", str(j))}
            depends_on:
              "gw-${{drone}}": {{condition: service_healthy}}
        """,
        drones=("d1", "d2"),
        connect=[zenoh_router],
    )

    async def scenario() -> None:
        task = asyncio.ensure_future(sup.run())
        await async_wait_for(lambda: len(starts(j)) == 4, timeout=20, what="all four")
        sup.request_stop()
        await run_until(task, 15)

    asyncio.run(scenario())
    lines = [" ".join(e[:2]) for e in journal(j)]
    for drone in ("d1", "d2"):
        assert lines.index(f"declared gw-{drone}") < lines.index(f"start ctl-{drone}")


def test_crash_restart_backoff_then_give_up(work: Path, caplog: pytest.LogCaptureFixture) -> None:
    j = work / "journal"
    sup = supervisor(
        work,
        f"""
        services:
          crasher:
            command: {prog(work, "--name", "crasher", "--journal", str(j), "--exit", "3")}
            restart: on-failure
            healthcheck: {{http: "http://127.0.0.1:{free_port()}/healthz"}}
            x-wingman:
              restart: {{max_restarts: 3, window: 60s, backoff: 0.2s, backoff_max: 0.5s}}
          needs-it:
            command: {prog(work, "--name", "needs-it", "--journal", str(j))}
            depends_on:
              crasher: {{condition: service_healthy}}
        """,
    )
    caplog.set_level(logging.INFO, logger="wingman.launcher")
    began = time.monotonic()
    code = asyncio.run(run_until(sup.run(), 20))  # ends by itself: nothing left to run
    assert code == 1
    assert time.monotonic() - began >= 0.2 + 0.4 + 0.5
    assert len(starts(j)) == 4  # the first run and three restarts
    for gap, delay in zip(restart_delays(j), (0.2, 0.4, 0.5), strict=True):  # doubling, capped
        assert gap >= delay
    crasher = sup.runners["crasher"]
    assert crasher.gave_up and crasher.state == "failed" and crasher.restarts == 3
    assert sup.runners["needs-it"].state == "blocked"
    assert "needs-it" not in starts(j)
    gave_up = [r for r in caplog.records if "giving up on crasher" in r.getMessage()]
    assert gave_up and gave_up[0].levelno == logging.ERROR
    assert "needs-it depends on it being healthy" in gave_up[0].getMessage()
    assert logged_delays(caplog) == [0.2, 0.4, 0.5]


def test_backoff_resets_after_a_long_enough_run(
    work: Path, caplog: pytest.LogCaptureFixture
) -> None:
    j = work / "journal"
    flaky = prog(work, "--name", "flaky", "--journal", str(j), "--exit", "1", "--after", "0.3")
    caplog.set_level(logging.INFO, logger="wingman.launcher")
    sup = supervisor(
        work,
        f"""
        services:
          flaky:
            command: {flaky}
            restart: always
            x-wingman:
              restart: {{max_restarts: 2, backoff: 0.3s, reset_after: 0.25s}}
        """,
    )
    asyncio.run(run_until(sup.run(), 20))
    assert len(starts(j)) == 3
    # Each run lasted 0.3 s > reset_after, so every delay is the first one, not 0.6 s.
    assert logged_delays(caplog) == [0.3, 0.3]
    assert all(d >= 0.3 for d in restart_delays(j))


def test_restart_policies_no_and_clean_exit(work: Path) -> None:
    j = work / "journal"
    sup = supervisor(
        work,
        f"""
        services:
          ok:
            command: {prog(work, "--name", "ok", "--journal", str(j), "--exit", "0")}
            restart: on-failure
          bad:
            command: {prog(work, "--name", "bad", "--journal", str(j), "--exit", "2")}
          missing:
            command: /nonexistent/program
        """,
    )
    assert asyncio.run(run_until(sup.run(), 15)) == 1
    assert sorted(starts(j)) == ["bad", "ok"]
    assert sup.runners["ok"].state == "exited"
    assert sup.runners["bad"].state == "failed" and sup.runners["bad"].exit_code == 2
    assert sup.runners["missing"].state == "failed"


def test_sigkill_after_grace_for_what_ignores_sigterm(
    work: Path, caplog: pytest.LogCaptureFixture
) -> None:
    j = work / "journal"
    grandchild = work / "grandchild.pid"
    stubborn = prog(
        work,
        "--name",
        "stubborn",
        "--journal",
        str(j),
        "--ignore-term",
        "--grandchild",
        str(grandchild),
    )
    sup = supervisor(
        work,
        f"""
        services:
          stubborn:
            command: {stubborn}
        """,
        grace=0.5,
    )
    caplog.set_level(logging.INFO, logger="wingman.launcher")

    async def scenario() -> float:
        task = asyncio.ensure_future(sup.run())
        await async_wait_for(lambda: read_pid(grandchild), what="the grandchild")
        began = time.monotonic()
        sup.request_stop()
        await run_until(task, 15)
        return time.monotonic() - began

    took = asyncio.run(scenario())
    assert took >= 0.5
    assert terms(j) == ["stubborn"]  # it got SIGTERM, ignored it, then was killed
    assert sup.runners["stubborn"].exit_code == -9
    assert any("did not stop within 0.5 s" in r.getMessage() for r in caplog.records)
    pids = [int(starts_pid) for _, _, starts_pid, _ in events(j, "start")]
    gc = read_pid(grandchild)
    assert gc is not None
    assert all_gone([*pids, gc])


def test_before_stop_hook_lands_while_the_api_is_up(work: Path) -> None:
    j = work / "journal"
    port = free_port()
    api_url = f"http://127.0.0.1:{port}"

    async def land() -> None:
        assert await asyncio.to_thread(land_fleet, api_url)

    sup = supervisor(
        work,
        f"""
        services:
          api:
            command: {prog(work, "--name", "api", "--journal", str(j), "--http", str(port))}
            healthcheck: {{http: "{api_url}/healthz", start_interval: 50ms}}
        """,
        before_stop=land,
    )

    async def scenario() -> None:
        task = asyncio.ensure_future(sup.run())
        await async_wait_for(lambda: sup.runners["api"].health == "healthy", what="api healthy")
        sup.request_stop()
        await run_until(task, 15)

    asyncio.run(scenario())
    kinds = [e[0] for e in journal(j)]
    assert kinds.index("post") < kinds.index("term")
    post = events(j, "post")[0]
    assert post[1] == "/api/v1/fleet/land"


def test_land_fleet_failure_is_logged_not_raised(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="wingman.launcher")
    assert land_fleet(f"http://127.0.0.1:{free_port()}", timeout=0.5) is False
    assert any(r.levelno == logging.ERROR and "land" in r.getMessage() for r in caplog.records)


def test_output_is_prefixed_and_kept_per_service(work: Path) -> None:
    path = compose(
        work,
        f"""
        services:
          talker:
            command: {prog(work, "--print", "hello", "--print", "world", "--exit", "0")}
          t2:
            command: {prog(work, "--print", "other", "--exit", "0")}
        """,
    )
    plan = make_plan(path)
    console = io.StringIO()
    extra = work / "logs"
    logs = LogRouter(plan.services, console=console, colour=False, state_logs=work, log_dir=extra)
    sup = Supervisor(plan, logs=logs, options=SupervisorOptions(grace=1.0))
    assert asyncio.run(run_until(sup.run(), 15)) == 0
    logs.close()
    lines = console.getvalue().splitlines()
    assert "talker | hello" in lines and "talker | world" in lines and "t2     | other" in lines
    assert (work / "talker.log").read_text() == "hello\nworld\n"
    assert (extra / "t2.log").read_text() == "other\n"


def test_colour_prefix(work: Path) -> None:
    console = io.StringIO()
    router = LogRouter(["a", "bb"], console=console, colour=True, state_logs=None)
    router.for_service("a").line("x")
    router.close()
    assert console.getvalue() == "\033[36ma \033[0m | x\n"
