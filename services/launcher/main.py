"""``wingman up``: start the process graph of a compose file and supervise it.

Services start in dependency order, each once its dependencies are started or
healthy; their output is shown with their names and kept per service in the
run-state directory (``wingman logs``); ``wingman ps`` shows their state.
Once every service runs and has passed its healthcheck, one line says so: the
API's URL and its /docs, where recordings go, and how to stop.
Ctrl-C, SIGTERM or ``wingman down`` stop the graph in reverse order; unless
``--sim``, the API is first asked to land every drone. A second Ctrl-C kills.

Exit status: 0 when stopped or when every service ended well; 1 when a service
failed, was given up on or could not start; 2 for a broken compose file.
"""

from __future__ import annotations

import argparse
import asyncio
import functools
import logging
import os
import shlex
import signal
import sys
import time
import uuid
from pathlib import Path

from services.api.settings import ENV_RESTORE, ENV_RUN
from services.launcher.errors import LauncherError
from services.launcher.expand import Plan
from services.launcher.health import DEFAULT_CONNECT
from services.launcher.hooks import land_fleet
from services.launcher.output import LogRouter, colour_wanted
from services.launcher.project import (
    add_selection_arguments,
    find_project,
    load_plan,
    preflight,
)
from services.launcher.state import RunDir, RunState, state_root
from services.launcher.supervisor import Supervisor, SupervisorOptions
from shared.bus import ENV_CONNECT
from shared.errors import WingmanError

log = logging.getLogger("wingman.launcher")


def configure(parser: argparse.ArgumentParser) -> None:
    """``wingman up``'s options."""
    parser.description = (
        "Start the process graph of a compose file and supervise it; "
        "Ctrl-C or `wingman down` stops it in reverse dependency order."
    )
    add_selection_arguments(parser)
    parser.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"Zenoh router for liveliness healthchecks, repeatable (env {ENV_CONNECT}; "
        f"default: the fleet file's zenoh.connect, else {DEFAULT_CONNECT})",
    )
    parser.add_argument(
        "--api-url",
        metavar="URL",
        help="the REST API asked to land the fleet before a stop (default: x-wingman.api_url, "
        "else http://127.0.0.1:8000)",
    )
    parser.add_argument(
        "--grace",
        type=float,
        default=5.0,
        metavar="SECONDS",
        help="time between SIGTERM and SIGKILL when stopping (default 5)",
    )
    parser.add_argument(
        "--restore",
        action="store_true",
        help="keep the formations in force at the last stop (by default a run starts with "
        "none in force; `wingman formation restore` re-applies them later)",
    )
    parser.add_argument("--log-dir", metavar="DIR", help="also keep one log file per service here")
    parser.add_argument("--no-color", action="store_true", help="no colours in the output")
    parser.add_argument(
        "--dry-run", action="store_true", help="check and print the expanded graph; start nothing"
    )


def connect_endpoints(args: argparse.Namespace, fleet: str | None = None) -> list[str]:
    """``--connect``, else ``$WINGMAN_ZENOH_CONNECT``, else the fleet file's
    ``zenoh.connect``, else the default."""
    if args.connect:
        return list(args.connect)
    env = os.environ.get(ENV_CONNECT)
    if env:
        return [e.strip() for e in env.split(",") if e.strip()]
    if fleet:
        try:
            from shared.fleet import load_fleet

            return list(load_fleet(fleet).zenoh.connect)
        except (ImportError, WingmanError):
            pass
    return [DEFAULT_CONNECT]


def describe(plan: Plan) -> str:
    """The expanded graph, one service a line, in start order."""
    lines = [f"project {plan.project}: {len(plan.services)} services ({plan.compose_path})"]
    for spec in plan.services.values():
        deps = ", ".join(
            f"{d}{' (healthy)' if c == 'service_healthy' else ''}"
            for d, c in spec.depends_on.items()
        )
        health = f"  health: {spec.health.kind} {spec.health.target}" if spec.health else ""
        lines.append(f"  {spec.name}: {' '.join(spec.argv)}")
        if deps:
            lines.append(f"    after: {deps}")
        if health:
            lines.append(f"  {health}")
    return "\n".join(lines)


def ready_line(plan: Plan, args: argparse.Namespace) -> str:
    """The one line ``wingman up`` prints once every service is up and healthy."""
    parts = []
    if "api" in plan.services:
        api = plan.api_url.rstrip("/")
        parts.append(f"API {api} (docs {api}/docs)")
    if plan.records_to:
        parts.append(f"recording to {plan.records_to}{os.sep}")
    elif "record" in plan.services:
        parts.append("recording (`wingman logs record` says where)")
    else:
        parts.append("not recording")
    down = ["wingman", "down"]
    if args.state_dir:
        down += ["--state-dir", args.state_dir]
    if _found_project(args.state_dir) != plan.project:
        down += ["-p", plan.project]
    return f"wingman up: ready: {'; '.join(parts)}; Ctrl-C or `{shlex.join(down)}` stops it"


def _found_project(state_dir: str | None) -> str | None:
    """The project a bare ``wingman down`` run here would stop."""
    bare = argparse.Namespace(project_name=None, file=None, state_dir=state_dir)
    try:
        return find_project(bare).project
    except (LauncherError, WingmanError):
        return None


def child_environ() -> dict[str, str]:
    """The environment services start from: ours, with this interpreter's ``bin``
    directory first on PATH, so that a virtualenv's ``wingman`` is found even
    when the virtualenv is not activated."""
    env = dict(os.environ)
    bindir = os.path.dirname(sys.executable)
    path = env.get("PATH", os.defpath).split(os.pathsep)
    if bindir and bindir not in path:
        env["PATH"] = os.pathsep.join([bindir, *path])
    return env


def run(args: argparse.Namespace) -> int:
    """``wingman up``."""
    environ = child_environ()
    try:
        compose, plan = load_plan(args)
        if args.dry_run:
            print(describe(plan))
        preflight(compose, plan, environ)
    except WingmanError as exc:  # ConfigError included: file, line and problem
        print(f"wingman up: {exc}", file=sys.stderr)
        return 2
    if args.dry_run:
        return 0
    if not plan.services:
        print("wingman up: no service is enabled (check profiles and --sim)", file=sys.stderr)
        return 2
    rundir = RunDir(state_root(args.state_dir), plan.project)
    try:
        rundir.acquire()
    except LauncherError as exc:
        print(f"wingman up: {exc}", file=sys.stderr)
        return 1
    try:
        return asyncio.run(_up(plan, args, rundir))
    finally:
        rundir.release()


async def _up(plan: Plan, args: argparse.Namespace, rundir: RunDir) -> int:
    loop = asyncio.get_running_loop()
    names = list(plan.services)
    rundir.reset_logs(names)
    logs = LogRouter(
        names,
        console=sys.stdout,
        colour=colour_wanted(sys.stdout, False if args.no_color else None),
        state_logs=rundir.log_dir,
        log_dir=Path(args.log_dir) if args.log_dir else None,
    )
    compose_file = str(plan.compose_path.resolve())
    started_at = time.time()

    def state(*, running: bool) -> RunState:
        now = time.time()
        return RunState(
            project=plan.project,
            compose_file=compose_file,
            launcher_pid=os.getpid(),
            started_at=started_at,
            sim=bool(args.sim),
            prefix=plan.prefix,
            drones=list(plan.drones),
            log_dir=str(rundir.log_dir),
            running=running,
            updated_at=now,
            ended_at=None if running else now,
            stopping=supervisor.stopping,
            services=supervisor.snapshot(),
        )

    announced = False

    def write() -> None:
        nonlocal announced
        rundir.write(state(running=True))
        if not announced and supervisor.all_up():
            announced = True
            logs.console.write(ready_line(plan, args) + "\n")

    async def land() -> None:
        await asyncio.to_thread(land_fleet, plan.api_url)

    environ = child_environ()
    environ[ENV_RUN] = f"{plan.project}-{uuid.uuid4().hex[:12]}"  # this run's formations
    if args.restore:
        environ[ENV_RESTORE] = "1"
    supervisor = Supervisor(
        plan,
        logs=logs,
        options=SupervisorOptions(
            grace=args.grace,
            environ=environ,
            zenoh_connect=connect_endpoints(args, plan.fleet),
            before_stop=None if args.sim else land,
        ),
        on_change=write,
    )
    for service, dependency in plan.dropped:
        log.info(
            "%s: dependency %s is not enabled (profiles); not waiting for it", service, dependency
        )
    signals = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    for sig in signals:
        loop.add_signal_handler(sig, functools.partial(_on_signal, supervisor, sig))
    write()
    log.info("project %s: starting %d services", plan.project, len(names))
    try:
        code = await supervisor.run()
    finally:
        for sig in signals:
            loop.remove_signal_handler(sig)
        logs.close()
        rundir.write(state(running=False))
    return code


def _on_signal(supervisor: Supervisor, sig: signal.Signals) -> None:
    if not supervisor.stop.is_set():
        log.info("%s: stopping the graph", sig.name)
    supervisor.request_stop()
