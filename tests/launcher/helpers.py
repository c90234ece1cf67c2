"""Helpers for the launcher's tests: journals, plans, and waits inside an event loop.

Free ports and waits on conditions are ``tests.support.procs``'s.
"""

from __future__ import annotations

import asyncio
import os
import sys
import time
from collections.abc import Awaitable, Callable, Collection, Sequence
from pathlib import Path
from typing import TypeVar

from services.launcher.compose import load_compose
from services.launcher.expand import Plan, expand
from services.launcher.process import pid_alive

T = TypeVar("T")
PY = sys.executable
PROG = Path(__file__).with_name("prog.py")


async def async_wait_for(
    condition: Callable[[], T], timeout: float = 10.0, interval: float = 0.02, what: str = ""
) -> T:
    """``tests.support.procs.wait_for`` inside an event loop."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what or condition}")
        await asyncio.sleep(interval)


def journal(path: Path) -> list[list[str]]:
    """The journal's events, each split into words (the timestamp last)."""
    if not path.exists():
        return []
    return [line.split() for line in path.read_text().splitlines() if line.strip()]


def events(path: Path, kind: str) -> list[list[str]]:
    """Journal lines of one kind (``start``, ``term``, ``saw``, ``exit``, ``post``)."""
    return [e for e in journal(path) if e[0] == kind]


def read_pid(path: Path) -> int | None:
    """The pid a program wrote, once written."""
    try:
        return int(path.read_text())
    except (FileNotFoundError, ValueError):
        return None


def all_gone(pids: Collection[int]) -> bool:
    """No live process (zombies do not count) among ``pids``."""
    return not any(pid_alive(p) for p in pids)


def prog(tmp: Path, *args: str) -> str:
    """A YAML flow list running the test program with ``args``."""
    parts = [PY, str(tmp / "prog.py"), *args]
    return "[" + ", ".join(f'"{p}"' for p in parts) + "]"


def svc(work: Path, name: str, *args: str) -> str:
    """The test program as service ``name``: journal ``work/journal``, pid in ``work/NAME.pid``."""
    pidfile = str(work / f"{name}.pid")
    return prog(
        work, "--name", name, "--journal", str(work / "journal"), "--pidfile", pidfile, *args
    )


def make_plan(
    compose_file: Path,
    *,
    drones: Sequence[str] = (),
    profiles: Collection[str] = ("real", "record"),
    prefix: str = "wingman",
) -> Plan:
    """Load and expand a compose file the way ``up`` does."""
    compose = load_compose(compose_file)
    return expand(
        compose,
        drones=list(drones),
        profiles=profiles,
        variables={"prefix": prefix, "python": PY, "fleet": str(compose_file.with_name("fleet"))},
        environ=os.environ,
        project="test",
    )


async def run_until(awaitable: Awaitable[T], timeout: float) -> T:
    """Await with a deadline, so a broken test fails instead of hanging."""
    return await asyncio.wait_for(awaitable, timeout)
