"""Children's output: each line to the console with the service's name, and to files.

Console lines look like docker compose's, ``gateway-d1  | text``, the name in
colour when the console is a terminal (and ``NO_COLOR`` is unset). Every line
also goes to the service's file in the run-state directory (what ``wingman
logs`` follows) and, with ``--log-dir``, to a second file there.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import queue
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import IO, TextIO

_COLOURS = ("36", "33", "32", "35", "34", "96", "93", "92", "95", "94", "31", "91")
_MAX_LINE = 64 * 1024


def colour_wanted(stream: TextIO, flag: bool | None) -> bool:
    """``--no-color`` off, ``NO_COLOR`` unset, and the stream is a terminal."""
    if flag is not None:
        return flag
    if os.environ.get("NO_COLOR"):
        return False
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


class ServiceLog:
    """Where one service's lines go."""

    def __init__(self, prefix: str, console: Console, files: list[IO[str]]) -> None:
        self.prefix = prefix
        self.console = console
        self.files = files

    def line(self, text: str) -> None:
        """One line of the child's output (without its newline)."""
        self.console.write(self.prefix + text + "\n")
        for f in self.files:
            with contextlib.suppress(OSError, ValueError):
                f.write(text + "\n")

    def close(self) -> None:
        """Close this service's files."""
        for f in self.files:
            with contextlib.suppress(OSError):
                f.close()
        self.files = []


class Console:
    """The launcher's stdout, shared by every service.

    Lines are queued and written by a thread, so a slow or paused terminal (or
    an unread pipe) never stalls the supervisor; past ``capacity`` queued lines
    new ones are dropped from the console (never from the files) and counted.
    A closed pipe silences it.
    """

    def __init__(self, stream: TextIO, capacity: int = 10000) -> None:
        self.stream = stream
        self._queue: queue.Queue[str | None] = queue.Queue(maxsize=capacity)
        self._dropped = 0
        self._dead = False
        self._thread = threading.Thread(target=self._drain, name="console", daemon=True)
        self._thread.start()

    def write(self, text: str) -> None:
        """Queue ``text`` for the console."""
        if self._dead:
            return
        try:
            self._queue.put_nowait(text)
        except queue.Full:
            self._dropped += 1

    def _drain(self) -> None:
        while True:
            text = self._queue.get()
            if text is None:
                return
            if self._dropped:
                dropped, self._dropped = self._dropped, 0
                text = f"[wingman: {dropped} lines not shown; the log files have them]\n" + text
            try:
                self.stream.write(text)
                self.stream.flush()
            except (BrokenPipeError, ValueError, OSError):
                self._dead = True

    def close(self, timeout: float = 2.0) -> None:
        """Write what is queued (for up to ``timeout`` s) and stop the thread."""
        if not self._thread.is_alive():
            return
        try:
            self._queue.put(None, timeout=timeout)
        except queue.Full:
            return
        self._thread.join(timeout)


class LogRouter:
    """Makes each service's :class:`ServiceLog`."""

    def __init__(
        self,
        names: Iterable[str],
        *,
        console: TextIO,
        colour: bool,
        state_logs: Path | None,
        log_dir: Path | None = None,
    ) -> None:
        self.names = list(names)
        self.width = max((len(n) for n in self.names), default=0)
        self.console = Console(console)
        self.colour = colour
        self.state_logs = state_logs
        self.log_dir = log_dir
        self._logs: dict[str, ServiceLog] = {}
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)

    def for_service(self, name: str) -> ServiceLog:
        """The (one) ServiceLog of ``name``; files open in append mode."""
        if name in self._logs:
            return self._logs[name]
        index = self.names.index(name) if name in self.names else len(self._logs)
        label = f"{name:<{self.width}} | "
        if self.colour:
            label = f"\033[{_COLOURS[index % len(_COLOURS)]}m{name:<{self.width}}\033[0m | "
        files: list[IO[str]] = []
        for directory in (self.state_logs, self.log_dir):
            if directory is not None:
                files.append(open(directory / f"{name}.log", "a", encoding="utf-8", buffering=1))  # noqa: SIM115
        log = ServiceLog(label, self.console, files)
        self._logs[name] = log
        return log

    def close(self) -> None:
        """Flush the console and close every file."""
        self.console.close()
        for log in self._logs.values():
            log.close()


async def pump(reader: asyncio.StreamReader, log: ServiceLog) -> None:
    """Copy ``reader`` to ``log`` line by line until EOF (very long lines are split)."""
    pending = b""
    while True:
        chunk = await reader.read(_MAX_LINE)
        if not chunk:
            break
        pending += chunk
        *lines, pending = pending.split(b"\n")
        for raw in lines:
            log.line(raw.rstrip(b"\r").decode("utf-8", errors="replace"))
        while len(pending) >= _MAX_LINE:
            log.line(pending[:_MAX_LINE].decode("utf-8", errors="replace"))
            pending = pending[_MAX_LINE:]
    if pending:
        log.line(pending.rstrip(b"\r").decode("utf-8", errors="replace"))
