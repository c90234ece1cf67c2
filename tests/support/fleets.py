"""The default fleet file, moved onto ports and loopback addresses of a test's own,
so that end-to-end tests of the whole graph can run in parallel.
"""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any

import yaml

from shared.fleet import DEFAULT_FLEET_PATH, Fleet, load_fleet
from shared.host import loopback_block
from tests.support.procs import free_port


def isolated_fleet(tmp_path: Path, source: Path = DEFAULT_FLEET_PATH) -> tuple[Path, Fleet]:
    """``source`` with its own router port, drone addresses, API port and store, and
    NatNet ports; written to ``tmp_path/fleet.yaml``."""
    data: dict[str, Any] = yaml.safe_load(source.read_text())
    router = f"tcp/127.0.0.1:{free_port()}"
    data["zenoh"] = {**data.get("zenoh", {}), "connect": [router], "router_listen": [router]}
    for drone, address in zip(data["drones"], loopback_block(len(data["drones"])), strict=True):
        drone["address"] = address
    data["api"] = {
        **data.get("api", {}),
        "port": free_port(),
        "db_path": str(tmp_path / "api.sqlite3"),
    }
    mocap = data.setdefault("mocap", {})
    mocap["host"] = "127.0.0.1"
    mocap["options"] = {**mocap.get("options", {}), "port_command": free_port(socket.SOCK_DGRAM)}
    data.setdefault("sim", {})["natnet_data_port"] = free_port(socket.SOCK_DGRAM)
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path, load_fleet(path)
