"""This host, as tests, benchmarks and experiments need it: free ports, a block
of loopback addresses for simulated drones, and a line that names the machine.
"""

from __future__ import annotations

import os
import platform
import random
import socket
from collections.abc import Sequence
from pathlib import Path


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 that was free a moment ago (TCP, or UDP with SOCK_DGRAM)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def bindable(address: str, ports: Sequence[int]) -> bool:
    """Whether every UDP port in ``ports`` can be bound on ``address`` now."""
    socks: list[socket.socket] = []
    try:
        for port in ports:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            s.bind((address, port))
        return True
    except OSError:
        return False
    finally:
        for s in socks:
            s.close()


#: Addresses used of each 127.0.X.0/24 of a block.
PER_BLOCK = 250


def loopback_block(count: int, ports: Sequence[int] = (5556, 5554)) -> list[str]:
    """``count`` addresses 127.0.X.1.. whose AR.Drone ports are free, X random in 10..250;
    past 250 drones they go on in 127.0.X+1, and so on.

    Linux routes all of 127/8 to ``lo``, so each simulated drone can have its own
    address with the real AR.Drone ports (``docs/protocol.md``), and runs in
    parallel do not collide.

    Raises:
        OSError: no free block after 200 tries, or too many drones for 127.0/16.
    """
    blocks = -(-count // PER_BLOCK)
    if blocks > 240:
        raise OSError(f"{count} drones do not fit in 127.0.10-250.x")
    rng = random.Random()
    for _ in range(200):
        block = rng.randint(10, 251 - blocks)
        addresses = [f"127.0.{block + i // PER_BLOCK}.{i % PER_BLOCK + 1}" for i in range(count)]
        if all(bindable(a, ports) for a in addresses):
            return addresses
    raise OSError("no free block of loopback addresses for the simulated drones")


def describe_machine() -> str:
    """CPUs, model, Python and the load average now: what timings depend on."""
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        load = "unknown"
    return (
        f"{os.cpu_count()} CPUs (nproc), {model}, Python {platform.python_version()}, "
        f"load average {load}"
    )
