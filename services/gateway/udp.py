"""The gateway's UDP sockets: where they bind, with the SDK's port when free."""

from __future__ import annotations

import errno
import ipaddress
import logging
import socket

__all__ = ["bind_udp", "default_local_host", "parse_bind"]

log = logging.getLogger("wingman.gateway.udp")

#: The local port the SDK sends AT commands from (real drones expect it).
SDK_AT_PORT = 5556


def parse_bind(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT`` or ``HOST`` as (host, port); an empty host is any address.

    Raises:
        ValueError: not an IPv4 address and/or a port in 0-65535.
    """
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = text, "0"
    host = host or "0.0.0.0"
    ipaddress.IPv4Address(host)
    port = int(port_text)
    if not 0 <= port <= 65535:
        raise ValueError(f"port {port} is outside 0-65535")
    return host, port


def default_local_host(drone_address: str) -> str:
    """The local address to bind for talking to ``drone_address``.

    A loopback drone (the simulator) is reached from ``127.0.0.1``, so the
    gateway never takes a wildcard port that a simulated drone on
    ``127.0.1.x`` would need; a real drone from any address.
    """
    return "127.0.0.1" if ipaddress.IPv4Address(drone_address).is_loopback else "0.0.0.0"


def bind_udp(host: str, port: int, *, fallback: bool = True) -> socket.socket:
    """A UDP socket bound to (host, port); if that port is taken and ``fallback``,
    to an ephemeral port on ``host`` instead (logged).

    Raises:
        OSError: it cannot be bound at all.
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError as err:
        if not fallback or port == 0 or err.errno not in (errno.EADDRINUSE, errno.EACCES):
            sock.close()
            raise
        log.warning("UDP %s:%d is taken (%s); using an ephemeral port", host, port, err.strerror)
        sock.bind((host, 0))
    return sock
