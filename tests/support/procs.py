"""Real subprocesses and real sockets for tests, with waits on conditions."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TypeVar

from shared.host import free_port

ROOT = Path(__file__).resolve().parents[2]
T = TypeVar("T")
__all__ = [
    "ROOT",
    "env_for_child",
    "free_port",
    "port_open",
    "router",
    "running",
    "wait_for",
    "wingman_command",
]


def wait_for(
    condition: Callable[[], T], timeout: float = 10.0, interval: float = 0.01, what: str = ""
) -> T:
    """Poll ``condition`` until it returns something truthy; fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what or condition}")
        time.sleep(interval)


def env_for_child(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a child process: this checkout first on the import path."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    if extra:
        env.update(extra)
    return env


def wingman_command(*args: str) -> list[str]:
    """``wingman ARGS`` as this interpreter runs it."""
    return [sys.executable, "-m", "services", *args]


def port_open(port: int, host: str = "127.0.0.1") -> bool:
    """Whether something accepts TCP connections on host:port."""
    with contextlib.suppress(OSError), socket.create_connection((host, port), timeout=0.2):
        return True
    return False


@contextlib.contextmanager
def running(
    command: Sequence[str],
    *,
    env: dict[str, str] | None = None,
    log: Path | None = None,
    stop_timeout: float = 10.0,
    cwd: Path = ROOT,
) -> Iterator[subprocess.Popen[bytes]]:
    """Run ``command`` for the duration of the block, then SIGTERM (SIGKILL if need be)."""
    out = open(log, "wb") if log else subprocess.DEVNULL  # noqa: SIM115
    proc = subprocess.Popen(
        list(command), env=env_for_child(env), stdout=out, stderr=subprocess.STDOUT, cwd=cwd
    )
    failed = False
    try:
        yield proc
    except BaseException:
        failed = True
        raise
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(stop_timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if not isinstance(out, int):
            out.close()
        if failed and log is not None and log.exists():  # shown with the failing test's stdout
            print(f"--- {log.name}, exit {proc.returncode}, last lines:")
            print(log.read_text(errors="replace")[-3000:])


@contextlib.contextmanager
def router(tmp_path: Path) -> Iterator[str]:
    """A real ``wingman router`` on a free loopback port; yields its endpoint."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    log = tmp_path / f"router-{port}.log"
    with running(wingman_command("router", "--listen", endpoint), log=log) as proc:
        wait_for(lambda: port_open(port) or proc.poll() is not None, timeout=20, what="router port")
        if proc.poll() is not None:
            raise AssertionError(f"router exited: {log.read_text()}")
        yield endpoint
