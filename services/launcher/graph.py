"""Run the process graph from a program: ``wingman up`` as a child process, watched, stopped.

A library, not a role: ``wingman demo`` and ``wingman experiment`` fly the graph
with it. The public API::

    graph = Graph(["--sim", "-f", "compose.yaml"], state=RunDir(root, project),
                  output=Path("launcher.log"))
    with graph:                                      # start(); stop() on the way out
        graph.wait_until(api.ready, 120, "the API")  # GraphError if the graph goes down first
        graph.sleep(5.0)                             # the same, while nothing is awaited
        graph.check()                                # GraphError if it has gone down
    graph.returncode                                 # 0, or -SIGTERM once stopped

``Graph(up_args, ...)`` runs ``python -m services up UP_ARGS``, dying with this
process (:func:`shared.process.die_with_parent_hook`). Its logs: each service's
in ``up``'s own ``--log-dir`` (pass it in ``up_args``), the launcher's output in
``output`` (default: this process's stdout and stderr). The graph has gone down
when the launcher has exited or, given its run ``state`` (read through
:class:`~services.launcher.state.RunDir`), when a service has ended, failed, is
restarting or has restarted. :meth:`stop` sends SIGTERM (``wingman up`` then
stops the graph in reverse order) and SIGKILL after ``stop_timeout_s``.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import TracebackType

from services.launcher.errors import LauncherError
from services.launcher.state import RunDir, ServiceRecord, ServiceState
from shared.process import die_with_parent_hook

#: Service states that mean the graph is no longer the one started.
DOWN_STATES = frozenset(
    {
        ServiceState.EXITED,
        ServiceState.FAILED,
        ServiceState.BLOCKED,
        ServiceState.STOPPED,
        ServiceState.RESTARTING,
    }
)
POLL_S = 0.2


class GraphError(LauncherError):
    """The graph went down (or a wait timed out) while a program was flying it."""


def _down(name: str, service: ServiceRecord) -> str | None:
    """Why ``service`` counts as down, or None."""
    if service.state not in DOWN_STATES and not service.restarts:
        return None
    exit_code = f" (exit {service.exit_code})" if service.exit_code is not None else ""
    return f"{name} {service.state}{exit_code}"


class Graph:
    """``wingman up UP_ARGS`` as a child of this process; see the module doc."""

    def __init__(
        self,
        up_args: Sequence[str],
        *,
        state: RunDir | None = None,
        output: Path | None = None,
        env: Mapping[str, str] | None = None,
        cwd: Path | None = None,
        stop_timeout_s: float = 30.0,
    ) -> None:
        self.command = [sys.executable, "-m", "services", "up", *up_args]
        self.state = state
        self.output = output
        self.env = None if env is None else dict(env)
        self.cwd = cwd
        self.stop_timeout_s = stop_timeout_s
        self._launcher: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> Graph:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    @property
    def returncode(self) -> int | None:
        """The launcher's exit status (negative: killed by that signal); None while it runs."""
        return None if self._launcher is None else self._launcher.poll()

    def start(self) -> None:
        """Start the launcher (OSError if it cannot be)."""
        out = open(self.output, "wb") if self.output else None  # noqa: SIM115 - the child keeps it
        try:
            self._launcher = subprocess.Popen(
                self.command,
                stdout=out,
                stderr=subprocess.STDOUT if out else None,
                env=self.env,
                cwd=self.cwd,
                preexec_fn=die_with_parent_hook(),
            )
        finally:
            if out is not None:
                out.close()

    def stop(self) -> int | None:
        """SIGTERM the launcher, SIGKILL it after ``stop_timeout_s``; its exit status."""
        launcher = self._launcher
        if launcher is not None and launcher.poll() is None:
            launcher.send_signal(signal.SIGTERM)
            try:
                launcher.wait(self.stop_timeout_s)
            except subprocess.TimeoutExpired:
                launcher.kill()
                launcher.wait()
        return self.returncode

    def problem(self) -> str | None:
        """Why the graph is down, or None while it runs as started."""
        if self._launcher is None:
            return "the launcher has not been started"
        code = self._launcher.poll()
        if code is not None:
            return f"the launcher exited ({code})"
        state = self.state.read() if self.state is not None else None
        if state is None:
            return None  # not written yet: nothing to say
        down = [d for name, svc in state.services.items() if (d := _down(name, svc))]
        return f"not every service is running: {', '.join(down)}" if down else None

    def check(self) -> None:
        """GraphError if the graph is down."""
        problem = self.problem()
        if problem is not None:
            raise GraphError(problem)

    def wait_until(
        self,
        condition: Callable[[], object],
        timeout_s: float,
        what: str,
        *,
        ignore: tuple[type[Exception], ...] = (),
        stop: threading.Event | None = None,
    ) -> bool:
        """Poll ``condition`` until it holds (is truthy: True) or ``stop`` is set (False).

        ``condition`` raising one of ``ignore`` counts as not yet. GraphError if
        the graph goes down first or ``timeout_s`` passes.
        """
        deadline = time.monotonic() + timeout_s
        stop = stop or threading.Event()
        while not stop.is_set():
            problem = self.problem()
            if problem is not None:
                raise GraphError(f"{problem} while waiting for {what}")
            with contextlib.suppress(*ignore):
                if condition():
                    return True
            if time.monotonic() >= deadline:
                raise GraphError(f"timed out after {timeout_s:.0f} s waiting for {what}")
            stop.wait(POLL_S)
        return False

    def sleep(self, seconds: float) -> None:
        """Sleep, raising GraphError at once if the graph goes down."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.check()
            time.sleep(min(0.25, left))
