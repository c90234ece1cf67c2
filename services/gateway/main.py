"""``wingman gateway --drone ID [--address IP]``: the one process that talks to a drone.

It subscribes to ``wingman/drones/{id}/cmd`` (:class:`FlightCommand`), flies
the drone over AT commands (UDP to its ``at_port``, 5556), starts and reads its
navdata (UDP from its ``navdata_port``, 5554), and publishes
``wingman/drones/{id}/telemetry`` (:class:`Telemetry`) for every packet, and
``link: lost`` when navdata stops. Liveliness: ``gateway/{id}``.

AT commands go out from local UDP port 5556 as the SDK's do (some firmwares
expect it), or from an ephemeral port when 5556 is taken (several gateways on
one host). ``--at-bind`` / ``--navdata-bind`` choose the local endpoints.

Threads: the main loop (link timers and the 30 ms command batch), the navdata
receiver, and Zenoh's callback thread for commands. One lock serialises the
:class:`~services.gateway.session.DroneSession` and the AT socket, so AT
sequence numbers leave in order.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import signal
import socket
import threading
import time
from collections.abc import Callable

from services.gateway.session import DroneSession
from services.gateway.udp import SDK_AT_PORT, bind_udp, default_local_host, parse_bind
from shared.ardrone import NAVDATA_START
from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_drone_argument, add_fleet_argument, load_fleet
from shared.models import FlightCommand, Telemetry

log = logging.getLogger("wingman.gateway")

#: How long the navdata receiver blocks before checking for a stop, s.
RECV_TIMEOUT_S = 0.05
#: The main loop wakes this often, s (the batch period is the session's 30 ms).
TICK_S = 0.01


def _ipv4(text: str) -> str:
    try:
        ipaddress.IPv4Address(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an IPv4 address") from None
    return text


def _bind(text: str) -> tuple[str, int]:
    try:
        return parse_bind(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"'{text}': {err}") from None


def configure(parser: argparse.ArgumentParser) -> None:
    """The gateway's options."""
    add_fleet_argument(parser)
    add_drone_argument(parser)
    parser.add_argument(
        "--address", type=_ipv4, default=None, help="the drone's IPv4 address (default: fleet file)"
    )
    parser.add_argument(
        "--at-bind",
        type=_bind,
        default=None,
        metavar="HOST:PORT",
        help=f"local endpoint AT commands leave from (default: port {SDK_AT_PORT}, or an "
        "ephemeral one if taken; 127.0.0.1 for a loopback drone)",
    )
    parser.add_argument(
        "--navdata-bind",
        type=_bind,
        default=None,
        metavar="HOST:PORT",
        help="local endpoint navdata arrives at (default: an ephemeral port)",
    )
    add_zenoh_arguments(parser)


class Gateway:
    """The sockets and threads around one :class:`DroneSession`.

    Args:
        session: the protocol logic.
        address: the drone's IPv4 address.
        at_port: the drone's AT port.
        navdata_port: the drone's navdata port.
        at_sock: bound UDP socket AT commands leave from.
        nav_sock: bound UDP socket start packets leave from and navdata arrives at.
        publish: called with every Telemetry (from the navdata and main threads).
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
        self.at_target = (address, at_port)
        self.nav_target = (address, navdata_port)
        self.at_sock = at_sock
        self.nav_sock = nav_sock
        self.publish = publish
        self.lock = threading.Lock()
        self.foreign_datagrams = 0
        self.send_errors = 0
        self.publish_errors = 0

    def _send_at(self, datagrams: list[bytes]) -> None:
        for datagram in datagrams:
            try:
                self.at_sock.sendto(datagram, self.at_target)
            except OSError as err:
                self.send_errors += 1
                if self.send_errors == 1 or self.send_errors % 100 == 0:
                    log.warning("AT send failed (%d so far): %s", self.send_errors, err)

    def _publish(self, telemetry: Telemetry | None) -> None:
        if telemetry is None:
            return
        try:
            self.publish(telemetry)
        except Exception:
            self.publish_errors += 1
            log.exception("cannot publish telemetry")

    def on_command(self, command: FlightCommand) -> None:
        """Zenoh callback: act on a command and send a batch at once."""
        with self.lock:
            datagrams = self.session.on_command(command, time.monotonic_ns(), time.time_ns())
            self._send_at(datagrams)

    def receive_navdata(self, stop: threading.Event) -> None:
        """Read navdata until ``stop``; drop datagrams from anyone but the drone."""
        self.nav_sock.settimeout(RECV_TIMEOUT_S)
        while not stop.is_set():
            try:
                data, sender = self.nav_sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError as err:
                if stop.is_set():
                    return
                log.debug("navdata receive error: %s", err)
                time.sleep(RECV_TIMEOUT_S)
                continue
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
        """One pass of the main loop."""
        with self.lock:
            out = self.session.tick(time.monotonic_ns(), time.time_ns())
            if out.send_start:
                try:
                    self.nav_sock.sendto(NAVDATA_START, self.nav_target)
                except OSError as err:
                    self.send_errors += 1
                    log.debug("start packet send failed: %s", err)
            self._send_at(out.at)
        self._publish(out.telemetry)

    def run(self, stop: threading.Event) -> None:
        """The main loop, until ``stop``."""
        receiver = threading.Thread(
            target=self.receive_navdata, args=(stop,), name="navdata", daemon=True
        )
        receiver.start()
        try:
            while not stop.is_set():
                self.tick()
                stop.wait(TICK_S)
        finally:
            stop.set()
            receiver.join(timeout=1.0)


def run(args: argparse.Namespace) -> int:
    """Run until SIGINT or SIGTERM."""
    fleet = load_fleet(args.config)
    try:
        drone = fleet.drone(args.drone)
    except KeyError as err:
        log.error("%s", err.args[0])
        return 2
    address = args.address or drone.address
    local = default_local_host(address)
    at_host, at_port = args.at_bind if args.at_bind is not None else (local, SDK_AT_PORT)
    nav_host, nav_port = args.navdata_bind if args.navdata_bind is not None else (local, 0)
    try:
        at_sock = bind_udp(at_host, at_port, fallback=args.at_bind is None)
        nav_sock = bind_udp(nav_host, nav_port, fallback=False)
    except OSError as err:
        log.error("cannot bind the gateway's UDP sockets: %s", err)
        return 1
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    session = DroneSession(drone.id, fleet.control.command_timeout_ms)
    try:
        with Bus(zenoh_options(args, fleet.zenoh)) as bus:
            telemetry = bus.publisher(bus.keys.telemetry(drone.id))
            gateway = Gateway(
                session,
                address,
                drone.at_port,
                drone.navdata_port,
                at_sock,
                nav_sock,
                telemetry.put,
            )
            bus.subscribe(bus.keys.command(drone.id), FlightCommand, gateway.on_command)
            bus.alive("gateway", drone.id)
            log.info(
                "gateway %s: drone %s (AT %d, navdata %d), AT from %s:%d, navdata at %s:%d",
                drone.id,
                address,
                drone.at_port,
                drone.navdata_port,
                *at_sock.getsockname(),
                *nav_sock.getsockname(),
            )
            gateway.run(stop)
            log.info(
                "gateway %s stopped: %s; foreign datagrams %d, send errors %d, bad payloads %d",
                drone.id,
                session.stats,
                gateway.foreign_datagrams,
                gateway.send_errors,
                bus.dropped.total(),
            )
    finally:
        at_sock.close()
        nav_sock.close()
    return 0
