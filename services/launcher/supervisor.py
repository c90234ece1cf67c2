"""The process graph's lifecycle: start in dependency order, restart, give up, stop.

Each service has a :class:`Runner` task. It waits for each dependency's
condition (``service_started``: the dependency's process has been started;
``service_healthy``: its healthcheck has passed), so independent services start
in parallel and a dependent never starts before what it needs. A service that
exits is restarted under its policy after a backoff (``backoff`` doubling up to
``backoff_max``, back to ``backoff`` once a run lasted ``reset_after``); more
than ``max_restarts`` crashes within ``window`` and it is given up on.

Stopping (:meth:`Supervisor.request_stop`) runs the ``before_stop`` hook, then
stops the graph in reverse dependency order: a service is sent SIGTERM (to its
whole process group) only once everything that depends on it has stopped, and
SIGKILL after its grace period. A second request kills what is left at once.
When every service has ended by itself the supervisor returns too.
"""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import contextlib
import logging
import os
import signal
import time
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from services.launcher.expand import Plan, ServiceSpec
from services.launcher.health import LivelinessClient, Probe, make_probe
from services.launcher.output import LogRouter, pump
from services.launcher.process import Child, Sentinel, spawn
from services.launcher.state import FINAL_STATES, Health, ServiceRecord, ServiceState

log = logging.getLogger("wingman.launcher")


@dataclass
class SupervisorOptions:
    """How the supervisor runs the graph."""

    grace: float = 5.0
    environ: Mapping[str, str] = field(default_factory=lambda: dict(os.environ))
    zenoh_connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    before_stop: Callable[[], Awaitable[None]] | None = None


def describe_exit(code: int) -> str:
    """``exited with code 1`` / ``was killed by SIGKILL``."""
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


class Runner:
    """One service: waits for its dependencies, runs, restarts, stops."""

    def __init__(self, spec: ServiceSpec, supervisor: Supervisor) -> None:
        self.spec = spec
        self.sup = supervisor
        self.state = ServiceState.WAITING
        self.health: Health | None = None  # while it runs
        self.pid: int | None = None
        self.restarts = 0
        self.exit_code: int | None = None
        self.started_at: float | None = None
        self.message = ""
        self.gave_up = False
        self.started = asyncio.Event()  # its process has been started (once is enough)
        self.healthy = asyncio.Event()  # its healthcheck has passed (once is enough)
        self.finished = asyncio.Event()  # the runner is done; state is final
        self.stop_requested = asyncio.Event()
        self.task: asyncio.Task[None] | None = None
        self._child: Child | None = None

    # -- bookkeeping ------------------------------------------------------------

    def _set(self, state: ServiceState, message: str | None = None) -> None:
        self.state = state
        if message is not None:
            self.message = message
        self.sup.changed()

    def snapshot(self) -> ServiceRecord:
        """What ``wingman ps`` shows."""
        return ServiceRecord(
            state=self.state,
            health=self.health,
            pid=self.pid,
            restarts=self.restarts,
            exit_code=self.exit_code,
            started_at=self.started_at,
            drones=list(self.spec.drones),
            depends_on=dict(self.spec.depends_on),
            message=self.message,
        )

    @property
    def cwd(self) -> Path:
        """Where the service runs."""
        base = self.sup.plan.project_dir
        return base / self.spec.working_dir if self.spec.working_dir else base

    def child_env(self) -> dict[str, str]:
        """The launcher's environment, then ours, then the service's own."""
        env = dict(self.sup.options.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        env["WINGMAN_SERVICE"] = self.spec.name
        env["WINGMAN_PROJECT"] = self.sup.plan.project
        for key, value in self.spec.environment.items():
            if value is not None:
                env[key] = value
        return env

    # -- the task ---------------------------------------------------------------

    async def run(self) -> None:
        """The whole life of the service."""
        try:
            if await self._wait_dependencies():
                await self._run_loop()
        finally:
            if self.state not in FINAL_STATES:
                self._set(ServiceState.STOPPED)
            self.finished.set()
            self.sup.changed()

    async def _wait_dependencies(self) -> bool:
        for dep_name, condition in self.spec.depends_on.items():
            dep = self.sup.runners[dep_name]
            event = dep.healthy if condition == "service_healthy" else dep.started
            wanted = "healthy" if condition == "service_healthy" else "started"
            if event.is_set():
                continue
            self._set(ServiceState.WAITING, f"waiting for {dep_name} to be {wanted}")
            log.info("%s waits for %s to be %s", self.spec.name, dep_name, wanted)
            waits = {
                asyncio.ensure_future(event.wait()),
                asyncio.ensure_future(dep.finished.wait()),
                asyncio.ensure_future(self.stop_requested.wait()),
            }
            try:
                await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for w in waits:
                    w.cancel()
            if self.stop_requested.is_set():
                self._set(ServiceState.STOPPED, "stopped before it started")
                return False
            if not event.is_set():
                why = f"{dep_name} is {dep.state}" + (" (gave up)" if dep.gave_up else "")
                self._set(
                    ServiceState.BLOCKED, f"not started: it needs {dep_name} {wanted}, but {why}"
                )
                log.error(
                    "%s will not start: it needs %s to be %s, but %s",
                    self.spec.name,
                    dep_name,
                    wanted,
                    why,
                )
                return False
        return True

    async def _run_loop(self) -> None:
        spec = self.spec
        limits = spec.limits
        crashes: collections.deque[float] = collections.deque()
        step = 0
        while True:
            began = time.monotonic()
            code = await self._run_once()
            ran_for = time.monotonic() - began
            if self.stop_requested.is_set():
                self._set(ServiceState.STOPPED, f"stopped ({describe_exit(code)})")
                log.info("%s stopped (%s)", spec.name, describe_exit(code))
                return
            restart = spec.restart == "always" or (spec.restart == "on-failure" and code != 0)
            if not restart:
                if code == 0:
                    self._set(ServiceState.EXITED, "exited with code 0")
                    log.info("%s exited with code 0", spec.name)
                else:
                    self._set(ServiceState.FAILED, describe_exit(code))
                    log.error("%s %s (restart: %s)", spec.name, describe_exit(code), spec.restart)
                return
            now = time.monotonic()
            crashes.append(now)
            while crashes and now - crashes[0] > limits.window:
                crashes.popleft()
            if len(crashes) > limits.max_restarts:
                self._give_up(code, len(crashes))
                return
            if ran_for >= limits.reset_after:
                step = 0
            delay = min(limits.backoff * (2**step), limits.backoff_max)
            step += 1
            log.warning(
                "%s %s after %.1f s; restart %d in %.3g s",
                spec.name,
                describe_exit(code),
                ran_for,
                self.restarts + 1,
                delay,
            )
            self._set(
                ServiceState.RESTARTING, f"{describe_exit(code)}; restarting in {delay:.3g} s"
            )
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.stop_requested.wait(), delay)
            if self.stop_requested.is_set():
                self._set(ServiceState.STOPPED, "stopped while waiting to restart")
                return
            self.restarts += 1

    def _give_up(self, code: int, crashes: int) -> None:
        spec = self.spec
        self.gave_up = True
        waiting = [
            name
            for name in self.sup.plan.dependents(spec.name)
            if self.sup.plan.services[name].depends_on[spec.name] == "service_healthy"
        ]
        tail = ""
        if waiting:
            verb = "depends" if len(waiting) == 1 else "depend"
            tail = f"; {', '.join(waiting)} {verb} on it being healthy"
        self._set(
            ServiceState.FAILED, f"gave up after {crashes} crashes within {spec.limits.window:g} s"
        )
        log.error(
            "giving up on %s: it crashed %d times within %g s (last: %s)%s",
            spec.name,
            crashes,
            spec.limits.window,
            describe_exit(code),
            tail,
        )

    async def _run_once(self) -> int:
        """Start the process, wait for it to end (or stop it); its exit status."""
        spec = self.spec
        try:
            child = await spawn(spec.argv, env=self.child_env(), cwd=self.cwd)
        except OSError as exc:
            log.error("cannot start %s: %s", spec.name, exc)
            self.exit_code = 127
            self.started_at = None
            self.pid = None
            return 127
        self._child = child
        self.sup.sentinel.watch(child.pgid)
        self.pid = child.pid
        self.exit_code = None
        self.started_at = time.time()
        if spec.health is not None:
            self.health = "starting"
        log.info("started %s (pid %d)%s", spec.name, child.pid, self._restart_note())
        self._set(ServiceState.RUNNING, "")
        self.started.set()
        assert child.stdout is not None
        pumping = asyncio.ensure_future(pump(child.stdout, self.sup.logs.for_service(spec.name)))
        checking = self._start_health()
        try:
            code = await self._wait_or_stop(child)
        finally:
            if checking is not None:
                checking.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await checking
            if child.group_alive():  # what the service left behind dies with it
                child.kill_group()
            try:
                await asyncio.wait_for(asyncio.shield(pumping), 2.0)
            except TimeoutError:
                pumping.cancel()
            self.sup.sentinel.forget(child.pgid)
            self._child = None
        self.exit_code = code
        self.pid = None
        self.health = None
        return code

    def _restart_note(self) -> str:
        return f", restart {self.restarts}" if self.restarts else ""

    async def _wait_or_stop(self, child: Child) -> int:
        exited = asyncio.ensure_future(child.wait())
        stop = asyncio.ensure_future(self.stop_requested.wait())
        await asyncio.wait({exited, stop}, return_when=asyncio.FIRST_COMPLETED)
        stop.cancel()
        if not exited.done():
            await self._terminate(child, exited)
        return exited.result()

    async def _terminate(self, child: Child, exited: asyncio.Future[int]) -> None:
        spec = self.spec
        grace = (
            spec.stop_grace_period if spec.stop_grace_period is not None else self.sup.options.grace
        )
        deadline = time.monotonic() + grace
        self._set(ServiceState.STOPPING, "")
        log.info("stopping %s (pid %d)", spec.name, child.pid)
        child.signal_group(signal.SIGTERM)
        force = asyncio.ensure_future(self.sup.force.wait())
        try:
            waiting: set[asyncio.Future[Any]] = {exited, force}
            await asyncio.wait(waiting, timeout=grace, return_when=asyncio.FIRST_COMPLETED)
        finally:
            force.cancel()
        if not exited.done():
            if not self.sup.force.is_set():
                log.warning("%s did not stop within %g s; killing it", spec.name, grace)
            child.kill_group()
            await exited
            return
        # The service is gone; give what it started the rest of the grace period.
        while child.group_alive() and time.monotonic() < deadline and not self.sup.force.is_set():
            await asyncio.sleep(0.05)

    def _start_health(self) -> asyncio.Task[None] | None:
        spec = self.spec.health
        if spec is None:
            return None
        probe = make_probe(
            spec, liveliness=self.sup.liveliness(), env=self.child_env(), cwd=self.cwd
        )
        return asyncio.ensure_future(self._monitor(probe))

    async def _monitor(self, probe: Probe) -> None:
        spec = self.spec.health
        assert spec is not None
        began = time.monotonic()
        failures = 0
        passed = False
        while True:
            try:
                ok = await asyncio.wait_for(probe.check(), spec.timeout + 1.0)
            except TimeoutError:
                ok = False
            if ok:
                failures = 0
                passed = True
                if self.health != "healthy":
                    self.health = "healthy"
                    log.info("%s is healthy", self.spec.name)
                    self.healthy.set()
                    self.sup.changed()
            elif passed or time.monotonic() - began >= spec.start_period:
                failures += 1
                if failures >= spec.retries and self.health != "unhealthy":
                    self.health = "unhealthy"
                    self._log_unhealthy(failures)
                    self.sup.changed()
            await asyncio.sleep(spec.interval if passed else spec.start_interval)

    def _log_unhealthy(self, failures: int) -> None:
        spec = self.spec.health
        assert spec is not None
        waiting = [
            name
            for name in self.sup.plan.dependents(self.spec.name)
            if self.sup.runners[name].state == ServiceState.WAITING
            and self.sup.plan.services[name].depends_on[self.spec.name] == "service_healthy"
        ]
        tail = f"; {', '.join(waiting)} wait for it" if waiting else ""
        log.warning(
            "%s is unhealthy: %d %s checks of %s failed%s",
            self.spec.name,
            failures,
            spec.kind,
            spec.target,
            tail,
        )


class Supervisor:
    """Runs a :class:`Plan` until every service has ended or a stop is requested."""

    def __init__(
        self,
        plan: Plan,
        *,
        logs: LogRouter,
        options: SupervisorOptions | None = None,
        on_change: Callable[[], None] | None = None,
    ) -> None:
        self.plan = plan
        self.logs = logs
        self.options = options or SupervisorOptions()
        self.on_change = on_change
        self.runners = {name: Runner(spec, self) for name, spec in plan.services.items()}
        self.sentinel = Sentinel()
        self.stop = asyncio.Event()
        self.force = asyncio.Event()
        self.stopping = False
        self._liveliness: LivelinessClient | None = None
        self._write_pending = False
        self._loop: asyncio.AbstractEventLoop | None = None

    def liveliness(self) -> LivelinessClient:
        """The shared Zenoh client for liveliness probes (made on first use)."""
        if self._liveliness is None:
            self._liveliness = LivelinessClient(self.options.zenoh_connect)
        return self._liveliness

    def request_stop(self) -> None:
        """First call: stop the graph gracefully. Second: kill what is left now."""
        if self.stop.is_set():
            if not self.force.is_set():
                log.warning("stopping now: killing every service that is left")
                self.force.set()
            return
        self.stop.set()

    def snapshot(self) -> dict[str, ServiceRecord]:
        """Every service's state, in start order."""
        return {name: r.snapshot() for name, r in self.runners.items()}

    def changed(self) -> None:
        """Something changed: call ``on_change`` soon (a burst calls it once)."""
        if self.on_change is None or self._write_pending:
            return
        self._write_pending = True
        loop = self._loop or asyncio.get_running_loop()
        loop.call_soon(self._write)

    def _write(self) -> None:
        self._write_pending = False
        if self.on_change is not None:
            try:
                self.on_change()
            except OSError as exc:
                log.warning("cannot write the run state: %s", exc)

    def all_up(self) -> bool:
        """Every service runs, and every one with a healthcheck has passed it."""
        return not self.stop.is_set() and all(
            r.state == ServiceState.RUNNING and (r.spec.health is None or r.healthy.is_set())
            for r in self.runners.values()
        )

    def exit_code(self) -> int:
        """1 if a service failed, gave up or was blocked; else 0."""
        bad = [
            r
            for r in self.runners.values()
            if r.state in (ServiceState.FAILED, ServiceState.BLOCKED)
        ]
        return 1 if bad else 0

    async def run(self) -> int:
        """Run the graph; returns :meth:`exit_code` once it has ended or been stopped."""
        self._loop = asyncio.get_running_loop()
        # Probes block in threads (HTTP, Zenoh); a fleet has many, the default pool is small.
        self._loop.set_default_executor(
            concurrent.futures.ThreadPoolExecutor(max_workers=32, thread_name_prefix="probe")
        )
        self.sentinel.start()
        try:
            for runner in self.runners.values():
                runner.task = asyncio.ensure_future(runner.run())
            tasks = [r.task for r in self.runners.values() if r.task is not None]
            everything = asyncio.ensure_future(asyncio.gather(*tasks, return_exceptions=True))
            stop = asyncio.ensure_future(self.stop.wait())
            either: set[asyncio.Future[Any]] = {everything, stop}
            await asyncio.wait(either, return_when=asyncio.FIRST_COMPLETED)
            stop.cancel()
            if not everything.done():
                self.stopping = True
                self.changed()
                if self.options.before_stop is not None:
                    await self._before_stop()
                await self._stop_graph()
            for result in await everything:
                if isinstance(result, BaseException):
                    log.error("internal error in a service runner: %r", result)
        finally:
            for runner in self.runners.values():
                if runner._child is not None:  # only after an internal error
                    runner._child.kill_group()
            self.sentinel.close()
            if self._liveliness is not None:
                await asyncio.to_thread(self._liveliness.close)
            self._write()
        if self.stopping:
            log.info("stopped")
        return self.exit_code()

    async def _before_stop(self) -> None:
        assert self.options.before_stop is not None
        hook = asyncio.ensure_future(self.options.before_stop())
        force = asyncio.ensure_future(self.force.wait())
        await asyncio.wait({hook, force}, return_when=asyncio.FIRST_COMPLETED)
        force.cancel()
        if not hook.done():
            hook.cancel()
        elif hook.exception() is not None:
            log.error("before-stop hook failed: %r", hook.exception())

    async def _stop_graph(self) -> None:
        stops: dict[str, asyncio.Task[None]] = {}

        async def stop_one(name: str) -> None:
            before = [stops[d] for d in self.plan.dependents(name) if d in stops]
            if before:
                await asyncio.gather(*before)
            runner = self.runners[name]
            runner.stop_requested.set()
            await runner.finished.wait()

        # plan.services is in start order, so each service's dependents come later.
        for name in reversed(list(self.plan.services)):
            stops[name] = asyncio.ensure_future(stop_one(name))
        await asyncio.gather(*stops.values())
