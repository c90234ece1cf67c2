"""``wingman down``: ask the running ``wingman up`` to stop its graph, and wait for it."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import time

from services.launcher.errors import LauncherError
from services.launcher.project import add_file_arguments, find_project
from services.launcher.state import RunDir


def configure(parser: argparse.ArgumentParser) -> None:
    """``wingman down``'s options."""
    parser.description = "Stop the graph of a running `wingman up` and wait until it has."
    add_file_arguments(parser)
    parser.add_argument(
        "-t",
        "--timeout",
        type=float,
        default=60.0,
        metavar="SECONDS",
        help="how long to wait for the launcher to finish (default 60)",
    )


def exited(pid: int) -> bool:
    """Whether ``pid`` is gone (or a zombie: it has exited, its parent has not reaped it)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] in ("Z", "X")
    except OSError:
        return True


def stop(rundir: RunDir, timeout: float, poll: float = 0.05) -> bool:
    """SIGTERM the project's launcher and wait until it has released its lock and it and
    every service process it last recorded have exited.

    False if nothing was running; LauncherError if it did not end in time.
    """
    if not rundir.running():
        return False
    state = rundir.read()
    pid = state.launcher_pid if state is not None else None
    if pid is None or pid <= 1:
        raise LauncherError(f"the run state of '{rundir.project}' names no launcher pid")
    with contextlib.suppress(ProcessLookupError):  # if it ended meanwhile, the lock is free
        os.kill(pid, signal.SIGTERM)
    pids = [pid, *(s.pid for s in state.services.values() if s.pid)] if state else [pid]
    deadline = time.monotonic() + timeout
    while rundir.running() or not all(exited(p) for p in pids):
        if time.monotonic() > deadline:
            raise LauncherError(
                f"launcher pid {pid} is still stopping after {timeout:g} s (see `wingman ps`)"
            )
        time.sleep(poll)
    return True


def run(args: argparse.Namespace) -> int:
    """``wingman down``."""
    try:
        rundir = find_project(args)
        stopped = stop(rundir, args.timeout)
    except LauncherError as exc:
        print(f"wingman down: {exc}", file=sys.stderr)
        return 1
    if stopped:
        print(f"project {rundir.project}: stopped")
    else:
        print(f"project {rundir.project}: not running")
    return 0
