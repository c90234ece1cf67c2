"""The run-state directory: what ``wingman ps``, ``down`` and ``logs`` read.

One directory per compose project under the state root
(``$WINGMAN_STATE_DIR``, else ``$XDG_RUNTIME_DIR/wingman``, else
``/tmp/wingman-$UID``)::

    <root>/<project>/state.json     the launcher's pid and every service's state
    <root>/<project>/lock           flock'ed by the running launcher
    <root>/<project>/logs/<service>.log

``state.json`` is a :class:`RunState`, rewritten atomically (write, then
rename) on every change; read it with :meth:`RunDir.read`, which anything that
watches a graph (``wingman ps``, ``wingman experiment``) does rather than parse
the JSON itself. Whether a launcher runs is told by the lock, not by the pid in
the file, so a launcher that was SIGKILLed never looks alive.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from enum import StrEnum
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from services.launcher.compose import Condition
from services.launcher.errors import LauncherError

ENV_STATE_DIR = "WINGMAN_STATE_DIR"


class ServiceState(StrEnum):
    """Where a service is in its life (``wingman ps``'s STATE column)."""

    WAITING = "waiting"  # for its dependencies
    RUNNING = "running"
    RESTARTING = "restarting"  # it exited; it starts again after a backoff
    STOPPING = "stopping"
    STOPPED = "stopped"  # by the launcher
    EXITED = "exited"  # by itself, with code 0
    FAILED = "failed"  # a bad exit, a start that failed, or given up on
    BLOCKED = "blocked"  # never started: a dependency will never be ready


#: States a service does not leave (its runner has finished).
FINAL_STATES = frozenset(
    {ServiceState.STOPPED, ServiceState.EXITED, ServiceState.FAILED, ServiceState.BLOCKED}
)
#: A running service's healthcheck, once it has one.
Health = Literal["starting", "healthy", "unhealthy"]


class ServiceRecord(BaseModel):
    """One service in the run state."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    state: ServiceState
    health: Health | None = None
    pid: int | None = None
    restarts: int = 0
    exit_code: int | None = Field(default=None, description="negative: killed by that signal")
    started_at: float | None = Field(default=None, description="Unix time, s")
    drones: list[str] = Field(
        default_factory=list, description="the drones a per-drone service's process holds"
    )
    depends_on: dict[str, Condition] = Field(default_factory=dict)
    message: str = ""


class RunState(BaseModel):
    """``state.json``: one ``wingman up`` and every service it runs, in start order."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    version: Literal[1] = 1
    project: str
    compose_file: str
    launcher_pid: int
    started_at: float = Field(description="Unix time, s")
    sim: bool
    prefix: str
    drones: list[str]
    log_dir: str
    running: bool = Field(description="as the launcher last wrote it; the lock is the truth")
    updated_at: float
    ended_at: float | None = None
    stopping: bool = False
    services: dict[str, ServiceRecord]


def state_root(override: str | Path | None = None) -> Path:
    """Where run state lives (see the module doc)."""
    if override:
        return Path(override)
    env = os.environ.get(ENV_STATE_DIR)
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_RUNTIME_DIR")
    if xdg and Path(xdg).is_dir():
        return Path(xdg) / "wingman"
    return Path(f"/tmp/wingman-{os.getuid()}")


def _private_dir(path: Path) -> None:
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    if path.stat().st_uid != os.getuid():
        raise LauncherError(f"{path} belongs to another user; set {ENV_STATE_DIR}")


def projects(root: Path) -> list[str]:
    """Projects that have run state under ``root``."""
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "state.json").is_file())


class RunDir:
    """One project's run-state directory."""

    def __init__(self, root: Path, project: str) -> None:
        self.root = root
        self.project = project
        self.path = root / project
        self.state_file = self.path / "state.json"
        self.lock_file = self.path / "lock"
        self.log_dir = self.path / "logs"
        self._lock_fd: int | None = None

    def log_path(self, service: str) -> Path:
        """The log file ``wingman logs SERVICE`` reads."""
        return self.log_dir / f"{service}.log"

    def acquire(self) -> None:
        """Take the project's lock for this launcher's lifetime; LauncherError if taken."""
        _private_dir(self.root)
        _private_dir(self.path)
        _private_dir(self.log_dir)
        fd = os.open(self.lock_file, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            state = self.read()
            raise LauncherError(
                f"project '{self.project}' is already up (launcher pid "
                f"{state.launcher_pid if state is not None else '?'}); see `wingman ps`, "
                "stop it with `wingman down`"
            ) from None
        self._lock_fd = fd

    def release(self) -> None:
        """Drop the lock (also dropped when the process dies)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def running(self) -> bool:
        """Whether a launcher holds this project's lock now."""
        if self._lock_fd is not None:
            return True
        try:
            fd = os.open(self.lock_file, os.O_RDONLY | os.O_CLOEXEC)
        except FileNotFoundError:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        finally:
            os.close(fd)
        return False

    def write(self, state: RunState) -> None:
        """Replace ``state.json`` atomically."""
        tmp = self.state_file.with_name(f".state.{os.getpid()}.tmp")
        data = json.dumps(state.model_dump(mode="json"), indent=2, sort_keys=False)
        with open(tmp, "w", encoding="utf-8") as out:
            out.write(data + "\n")
        os.replace(tmp, self.state_file)

    def read(self) -> RunState | None:
        """The last state written, or None (none yet, or not one this launcher writes)."""
        try:
            with open(self.state_file, "rb") as src:
                return RunState.model_validate_json(src.read())
        except (FileNotFoundError, ValidationError):
            return None

    def reset_logs(self, services: list[str]) -> None:
        """Start this run's log files empty (and drop those of services no longer run)."""
        for old in self.log_dir.glob("*.log"):
            with contextlib.suppress(OSError):
                old.unlink()
        for name in services:
            self.log_path(name).touch(mode=0o600)
