"""Starting and killing children so that none outlives the launcher.

Each child runs the service's command itself (no shell unless the command
needs one), in its own session and process group, with the Linux parent-death
signal set to SIGKILL between fork and exec (:mod:`shared.process`), so that
the service dies with the launcher even when the launcher is SIGKILLed. The
parent-death signal is not inherited by grandchildren; for those a
:class:`Sentinel` process holds a pipe from the launcher and, when the pipe
closes without the launcher having said goodbye, SIGKILLs every process group
still on its list.

The parent-death signal fires when the *thread* that forked the child ends, so
children must be spawned from a thread that lives as long as the launcher: the
supervisor spawns from its event loop, on the main thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from shared.process import die_with_parent_hook

log = logging.getLogger("wingman.launcher.process")

SENTINEL_SCRIPT = Path(__file__).with_name("sentinel.py")


class Child:
    """A running child and its process group (the group's id is the child's pid)."""

    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        self.proc = proc
        self.pid = proc.pid
        self.pgid = proc.pid

    @property
    def stdout(self) -> asyncio.StreamReader | None:
        """The child's merged stdout and stderr, if captured."""
        return self.proc.stdout

    @property
    def returncode(self) -> int | None:
        """The exit status (negative: killed by that signal), or None while running."""
        return self.proc.returncode

    async def wait(self) -> int:
        """Wait for the child itself to exit."""
        return await self.proc.wait()

    def signal_group(self, sig: int) -> bool:
        """Send ``sig`` to the whole group; False if the group is gone."""
        try:
            os.killpg(self.pgid, sig)
            return True
        except (ProcessLookupError, PermissionError):
            return False

    def kill_group(self) -> None:
        """SIGKILL the whole group."""
        self.signal_group(signal.SIGKILL)

    def group_alive(self) -> bool:
        """Whether any live process of the group is left."""
        return bool(group_members(self.pgid))


async def spawn(
    argv: Sequence[str],
    *,
    env: Mapping[str, str],
    cwd: Path,
    capture: bool = True,
) -> Child:
    """Start ``argv`` (exec'd directly) in its own session, dying with the launcher.

    With ``capture`` its stdout and stderr come merged through :attr:`Child.stdout`.
    Raises OSError if the program cannot be started.
    """
    proc = await asyncio.create_subprocess_exec(
        *argv,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
        stderr=subprocess.STDOUT if capture else subprocess.DEVNULL,
        env=dict(env),
        cwd=str(cwd),
        start_new_session=True,
        preexec_fn=die_with_parent_hook(),
    )
    return Child(proc)


class Sentinel:
    """The helper process that kills our process groups if the launcher dies abruptly."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[bytes] | None = None
        self._broken = False

    @property
    def pid(self) -> int | None:
        """The sentinel's pid, once started."""
        return self._proc.pid if self._proc is not None else None

    def start(self) -> None:
        """Start the sentinel (its own session, so a terminal's Ctrl-C passes it by)."""
        self._proc = subprocess.Popen(
            [sys.executable, "-I", str(SENTINEL_SCRIPT)],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            start_new_session=True,
            close_fds=True,
        )

    def _send(self, line: str) -> None:
        if self._proc is None or self._proc.stdin is None or self._broken:
            return
        try:
            self._proc.stdin.write(line.encode())
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            self._broken = True
            log.warning("the orphan sentinel is gone (%s); grandchildren may outlive a crash", exc)

    def watch(self, pgid: int) -> None:
        """Kill group ``pgid`` if the launcher dies."""
        self._send(f"+{pgid}\n")

    def forget(self, pgid: int) -> None:
        """Group ``pgid`` is gone (reaped and killed by us)."""
        self._send(f"-{pgid}\n")

    def close(self) -> None:
        """Say goodbye: the sentinel kills what is left on its list and exits."""
        if self._proc is None:
            return
        if self._proc.stdin is not None:
            with contextlib.suppress(OSError):
                self._proc.stdin.close()
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


def group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of group ``pgid``, from ``/proc``.

    A reaped-late zombie still counts for ``killpg(pgid, 0)``; where no init
    reaps orphans promptly, waiting on that would wait for nothing.
    """
    try:
        os.killpg(pgid, 0)
    except (ProcessLookupError, PermissionError):
        return []
    members: list[int] = []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return [pgid]
    for entry in entries:
        if not entry.isdigit():
            continue
        info = proc_stat(int(entry))
        if info is not None and info[1] == pgid and info[0] not in ("Z", "X"):
            members.append(int(entry))
    return members


def proc_stat(pid: int) -> tuple[str, int] | None:
    """``(state, pgrp)`` of ``pid`` from ``/proc/PID/stat``, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            text = f.read()
    except OSError:
        return None
    fields = text[text.rfind(")") + 2 :].split()
    if len(fields) < 3:
        return None
    return fields[0], int(fields[2])


def pid_alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie is not)."""
    info = proc_stat(pid)
    if info is None:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return not os.path.isdir("/proc/self")  # no /proc: trust kill()
    return info[0] not in ("Z", "X")
