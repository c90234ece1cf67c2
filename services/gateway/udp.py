"""The gateway's UDP sockets: where they bind."""

from __future__ import annotations

import ipaddress
import socket

__all__ = ["bind_udp", "default_local_host", "parse_bind"]

#: The local port the SDK sends AT commands from (the drone does not require it).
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


def bind_udp(host: str, port: int) -> socket.socket:
    """A UDP socket bound to (host, port); port 0 is an ephemeral one.

    Raises:
        OSError: it cannot be bound (e.g. the port is taken).
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    return sock
