"""The sockets around each drone's :class:`~services.gateway.session.DroneSession`, and
the one loop that serves every drone of a gateway process.

One process may hold several drones (``wingman gateway --drone d1 --drone d2``);
each keeps its own session, sockets, keys, liveliness token and statistics.
Threads: :func:`serve` (every drone's link timers and 30 ms command batch, and
every navdata socket, through one selector) and Zenoh's callback thread for
commands. Each drone's lock serialises its session and its AT socket, so its AT
sequence numbers leave in order.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from collections.abc import Callable, Sequence

from services.gateway.session import DroneSession
from shared.ardrone import NAVDATA_START
from shared.models import FlightCommand, Telemetry

log = logging.getLogger("wingman.gateway")

#: Every drone's session is ticked this often, s (the batch period is the session's 30 ms).
TICK_S = 0.01
#: Most navdata datagrams read from one socket in one pass, so one drone cannot starve others.
READS_PER_PASS = 8


class Gateway:
    """One drone's sockets around its :class:`DroneSession`.

    Args:
        session: the protocol logic.
        address: the drone's IPv4 address.
        at_port: the drone's AT port.
        navdata_port: the drone's navdata port.
        at_sock: bound UDP socket AT commands leave from.
        nav_sock: bound UDP socket start packets leave from and navdata arrives at.
        publish: called with every Telemetry (from the serving thread).
    """

    def __init__(
        self,
        session: DroneSession,
        address: str,
        at_port: int,
        navdata_port: int,
        at_sock: socket.socket,
        nav_sock: socket.socket,
        publish: Callable[[Telemetry], None],
    ) -> None:
        self.session = session
        self.drone = session.drone
        self.at_target = (address, at_port)
        self.nav_target = (address, navdata_port)
        self.at_sock = at_sock
        self.nav_sock = nav_sock
        self.publish = publish
        self.lock = threading.Lock()
        self.foreign_datagrams = 0
        self.send_errors = 0
        self.publish_errors = 0
        nav_sock.setblocking(False)

    def _send_at(self, datagrams: list[bytes]) -> None:
        for datagram in datagrams:
            try:
                self.at_sock.sendto(datagram, self.at_target)
            except OSError as err:
                self.send_errors += 1
                if self.send_errors == 1 or self.send_errors % 100 == 0:
                    log.warning(
                        "%s: AT send failed (%d so far): %s", self.drone, self.send_errors, err
                    )

    def _publish(self, telemetry: Telemetry | None) -> None:
        if telemetry is None:
            return
        try:
            self.publish(telemetry)
        except Exception:
            self.publish_errors += 1
            log.exception("%s: cannot publish telemetry", self.drone)

    def on_command(self, command: FlightCommand) -> None:
        """Zenoh callback: act on a command and send a batch at once."""
        with self.lock:
            datagrams = self.session.on_command(command, time.monotonic_ns(), time.time_ns())
            self._send_at(datagrams)

    def read_navdata(self) -> None:
        """Take the datagrams waiting on the navdata socket; drop those from anyone but
        the drone."""
        for _ in range(READS_PER_PASS):
            try:
                data, sender = self.nav_sock.recvfrom(65535)
            except BlockingIOError:
                return
            except OSError as err:
                log.debug("%s: navdata receive error: %s", self.drone, err)
                return
            if sender[0] != self.nav_target[0]:
                self.foreign_datagrams += 1
                continue
            with self.lock:
                telemetry, datagrams = self.session.on_datagram(
                    data, time.monotonic_ns(), time.time_ns()
                )
                self._send_at(datagrams)
            self._publish(telemetry)

    def tick(self) -> None:
        """Let time pass for this drone: link timers, the batch, the start packet."""
        with self.lock:
            out = self.session.tick(time.monotonic_ns(), time.time_ns())
            if out.send_start:
                try:
                    self.nav_sock.sendto(NAVDATA_START, self.nav_target)
                except OSError as err:
                    self.send_errors += 1
                    log.debug("%s: start packet send failed: %s", self.drone, err)
            self._send_at(out.at)
        self._publish(out.telemetry)


def serve(gateways: Sequence[Gateway], stop: threading.Event) -> None:
    """Every drone's ticks and navdata, in this thread, until ``stop``.

    A failure in one drone's tick or datagram is logged and that drone goes on;
    the others are not held up.
    """
    with selectors.DefaultSelector() as selector:
        for gateway in gateways:
            selector.register(gateway.nav_sock, selectors.EVENT_READ, gateway)
        due = time.monotonic()
        while not stop.is_set():
            for key, _ in selector.select(timeout=max(0.0, due - time.monotonic())):
                gateway = key.data
                try:
                    gateway.read_navdata()
                except Exception:
                    log.exception("%s: navdata handling failed", gateway.drone)
            now = time.monotonic()
            if now >= due:
                for gateway in gateways:
                    try:
                        gateway.tick()
                    except Exception:
                        log.exception("%s: tick failed", gateway.drone)
                # the next tick one period on; after a stall, from now (no burst)
                due = due + TICK_S if now - due < TICK_S else now + TICK_S
