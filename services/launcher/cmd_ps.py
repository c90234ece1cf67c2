"""``wingman ps``: the services of a running (or the last) ``wingman up``."""

from __future__ import annotations

import argparse
import json
import sys
import time

from services.launcher.errors import LauncherError
from services.launcher.project import add_file_arguments, find_project
from services.launcher.state import RunState

COLUMNS = ("SERVICE", "STATE", "HEALTH", "PID", "RESTARTS", "UPTIME", "DRONES")


def drones_cell(drones: list[str]) -> str:
    """The drones a process holds: ``d1``, ``d1,d2,d3``, or ``d1..d25 (25)``."""
    if not drones:
        return "-"
    if len(drones) <= 4:
        return ",".join(drones)
    return f"{drones[0]}..{drones[-1]} ({len(drones)})"


def configure(parser: argparse.ArgumentParser) -> None:
    """``wingman ps``'s options."""
    parser.description = "Show the services of a project started with `wingman up`."
    add_file_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the run state as JSON")


def uptime(started_at: float | None, now: float) -> str:
    """``3s``, ``4m05s``, ``2h03m``."""
    if started_at is None:
        return "-"
    seconds = max(0, int(now - started_at))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds // 60 % 60:02d}m"


def table(state: RunState, *, running: bool, now: float | None = None) -> str:
    """The ``ps`` table of a run state."""
    now = time.time() if now is None else now
    rows = [COLUMNS]
    for name, svc in state.services.items():
        live = running and svc.pid is not None
        rows.append(
            (
                name,
                str(svc.state),
                svc.health or "-",
                str(svc.pid) if live else "-",
                str(svc.restarts),
                uptime(svc.started_at, now) if live else "-",
                drones_cell(svc.drones),
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
        for row in rows
    )


def run(args: argparse.Namespace) -> int:
    """``wingman ps``."""
    try:
        rundir = find_project(args)
    except LauncherError as exc:
        print(f"wingman ps: {exc}", file=sys.stderr)
        return 1
    state = rundir.read()
    running = rundir.running()
    if state is None:
        print(f"wingman ps: project '{rundir.project}' has no run state", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({**state.model_dump(mode="json"), "running": running}, indent=2))
        return 0
    pid = state.launcher_pid
    if running:
        print(f"project {rundir.project}: up (launcher pid {pid})")
    else:
        print(f"project {rundir.project}: not running (last run shown)")
    print(table(state, running=running))
    return 0
