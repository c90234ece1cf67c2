"""Health probes: an HTTP URL, a Zenoh liveliness token, or a command.

All Zenoh use of the launcher is in :class:`LivelinessClient`: one client
session (a :class:`shared.bus.Bus`, as every Wingman process opens it), opened
on the first liveliness probe (the router it connects to is usually one of the
services being started, so it cannot be opened earlier), and re-opened on the
next probe while it cannot connect.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import threading
import urllib.error
import urllib.request
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

from services.launcher.expand import HealthSpec
from services.launcher.process import spawn
from shared.bus import DEFAULT_ENDPOINT, Bus, zenoh_options

log = logging.getLogger("wingman.launcher.health")

#: The router liveliness probes ask when none is given: every process's default.
DEFAULT_CONNECT = DEFAULT_ENDPOINT


def http_ok(url: str, timeout: float) -> bool:
    """Whether ``url`` answers a GET with 2xx or 3xx within ``timeout`` seconds."""
    request = urllib.request.Request(url, method="GET", headers={"User-Agent": "wingman-launcher"})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return 200 <= response.status < 400
    except (urllib.error.URLError, OSError, ValueError):
        return False


class LivelinessClient:
    """A Zenoh client session for liveliness queries, shared by every probe."""

    def __init__(self, connect: Sequence[str]) -> None:
        self.connect = list(connect) or [DEFAULT_CONNECT]
        self._bus: Bus | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._warned = False

    def _open(self) -> Bus:
        # The environment's Zenoh config (e.g. TLS) applies, as for every other process.
        options = dataclasses.replace(
            zenoh_options(None), mode="client", connect=tuple(self.connect)
        )
        return Bus(options).open()

    def bus(self) -> Bus | None:
        """The bus, opening it if needed; None while no router answers."""
        with self._lock:
            if self._closed:
                return None
            if self._bus is None:
                try:
                    self._bus = self._open()
                except Exception as exc:  # zenoh.ZError: no router at the endpoints yet
                    if not self._warned:
                        log.debug("no Zenoh router at %s yet: %s", ", ".join(self.connect), exc)
                        self._warned = True
                    return None
            return self._bus

    def alive(self, key: str, timeout: float) -> bool:
        """Whether a liveliness token matching ``key`` is declared now (blocking)."""
        bus = self.bus()
        if bus is None:
            return False
        try:
            return bool(bus.alive_now(key, timeout_s=max(timeout, 0.05)))
        except Exception as exc:  # a closed or broken session: drop it, reopen next time
            log.debug("liveliness query for %s failed: %s", key, exc)
            with self._lock:
                self._bus = None
            return False

    def alive_all(self, keys: Sequence[str], timeout: float) -> bool:
        """Whether every one of ``keys`` is declared now: one query for exact keys of one
        parent (``.../controller/d1``, ``.../controller/d2``), else one per key."""
        parents = {k.rpartition("/")[0] for k in keys}
        if len(keys) == 1 or len(parents) != 1 or any("*" in k for k in keys):
            return all(self.alive(k, timeout) for k in keys)
        bus = self.bus()
        if bus is None:
            return False
        try:
            found = set(bus.alive_now(f"{parents.pop()}/*", timeout_s=max(timeout, 0.05)))
        except Exception as exc:
            log.debug("liveliness query for %s failed: %s", keys[0], exc)
            with self._lock:
                self._bus = None
            return False
        return all(k in found for k in keys)

    def close(self) -> None:
        """Close the session (idempotent)."""
        with self._lock:
            self._closed = True
            bus, self._bus = self._bus, None
        if bus is not None:
            try:
                bus.close()
            except Exception as exc:
                log.debug("closing the Zenoh session: %s", exc)


class Probe(Protocol):
    """One health check: True when healthy."""

    async def check(self) -> bool:
        """Run the check once, within its timeout."""
        ...


class HttpProbe:
    """GET a URL."""

    def __init__(self, url: str, timeout: float) -> None:
        self.url = url
        self.timeout = timeout

    async def check(self) -> bool:
        """Whether the URL answers 2xx/3xx."""
        return await asyncio.to_thread(http_ok, self.url, self.timeout)


class LivelinessProbe:
    """Ask Zenoh whether liveliness tokens are declared (every one of ``keys``)."""

    def __init__(self, keys: Sequence[str], timeout: float, client: LivelinessClient) -> None:
        self.keys = tuple(keys)
        self.timeout = timeout
        self.client = client

    async def check(self) -> bool:
        """Whether every token is alive."""
        return await asyncio.to_thread(self.client.alive_all, self.keys, self.timeout)


class CommandProbe:
    """Run docker's ``["CMD", ...]`` or ``["CMD-SHELL", "..."]``; exit 0 is healthy."""

    def __init__(
        self, test: Sequence[str], timeout: float, env: Mapping[str, str], cwd: Path
    ) -> None:
        if test[0] == "CMD-SHELL":
            self.argv = ["/bin/sh", "-c", test[1]]
        else:
            self.argv = list(test[1:])
        self.timeout = timeout
        self.env = dict(env)
        self.cwd = cwd

    async def check(self) -> bool:
        """Whether the command exits 0 in time."""
        try:
            proc = await spawn(self.argv, env=self.env, cwd=self.cwd, capture=False)
        except OSError as exc:
            log.debug("health command %s: %s", self.argv, exc)
            return False
        try:
            return await asyncio.wait_for(proc.wait(), self.timeout) == 0
        except TimeoutError:
            return False
        finally:
            if proc.returncode is None:
                proc.kill_group()
                await proc.wait()


def make_probe(
    spec: HealthSpec,
    *,
    liveliness: LivelinessClient | None,
    env: Mapping[str, str],
    cwd: Path,
) -> Probe:
    """The probe ``spec`` describes (a liveliness probe needs ``liveliness``)."""
    if spec.kind == "http":
        return HttpProbe(spec.target, spec.timeout)
    if spec.kind == "liveliness":
        if liveliness is None:
            raise ValueError("a liveliness probe needs a LivelinessClient")
        return LivelinessProbe(spec.keys or (spec.target,), spec.timeout, liveliness)
    return CommandProbe(spec.command, spec.timeout, env, cwd)
