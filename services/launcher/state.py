"""The run-state directory: what ``wingman ps``, ``down`` and ``logs`` read.

One directory per compose project under the state root
(``$WINGMAN_STATE_DIR``, else ``$XDG_RUNTIME_DIR/wingman``, else
``/tmp/wingman-$UID``)::

    <root>/<project>/state.json     the launcher's pid and every service's state
    <root>/<project>/lock           flock'ed by the running launcher
    <root>/<project>/logs/<service>.log

``state.json`` is rewritten atomically (write, then rename) on every change.
Whether a launcher runs is told by the lock, not by the pid in the file, so a
launcher that was SIGKILLed never looks alive.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from pathlib import Path
from typing import Any

from services.launcher.errors import LauncherError

ENV_STATE_DIR = "WINGMAN_STATE_DIR"
STATE_VERSION = 1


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
            state = self.read() or {}
            raise LauncherError(
                f"project '{self.project}' is already up (launcher pid "
                f"{state.get('launcher_pid', '?')}); see `wingman ps`, stop it with `wingman down`"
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

    def write(self, state: dict[str, Any]) -> None:
        """Replace ``state.json`` atomically."""
        tmp = self.state_file.with_name(f".state.{os.getpid()}.tmp")
        data = json.dumps({"version": STATE_VERSION, **state}, indent=2, sort_keys=False)
        with open(tmp, "w", encoding="utf-8") as out:
            out.write(data + "\n")
        os.replace(tmp, self.state_file)

    def read(self) -> dict[str, Any] | None:
        """The last state written, or None."""
        try:
            with open(self.state_file, encoding="utf-8") as src:
                data = json.load(src)
        except (FileNotFoundError, json.JSONDecodeError):
            return None
        return data if isinstance(data, dict) else None

    def reset_logs(self, services: list[str]) -> None:
        """Start this run's log files empty (and drop those of services no longer run)."""
        for old in self.log_dir.glob("*.log"):
            with contextlib.suppress(OSError):
                old.unlink()
        for name in services:
            self.log_path(name).touch(mode=0o600)
