"""One run's files: its fleet file and the process graph ``wingman up --sim`` starts.

Every run gets its own Zenoh router port, key prefix, API port, NatNet ports
and block of loopback addresses for its simulated drones, so that runs (and
tests) can fly side by side on one machine. The graph has the services of the
checkout's ``deploy/compose.yaml`` (router, sim, mocap, a gateway and a
controller per drone, api, record), written out here with what an experiment
needs on top: every service gets the run's router endpoint, the simulator holds
the pointer still and lets the runner move it live (``--live``), the recorder
writes the run's own ``run.mcap``, the API keeps its store in the run
directory, and no service is restarted behind the experiment's back
(``restart: "no"``: a crash shows as a failed run).
"""

from __future__ import annotations

import os
import random
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from services.experiment.scenarios import Scenario
from shared.fleet import Fleet
from shared.host import free_port, loopback_block
from shared.models.formation import Law

#: File names inside a run's directory.
FLEET_NAME = "fleet.yaml"
COMPOSE_NAME = "compose.yaml"
RECORDING_NAME = "run.mcap"
API_DB_NAME = "api.sqlite3"


@dataclass(frozen=True)
class Endpoints:
    """Where one run's processes meet."""

    router_port: int
    api_port: int
    natnet_command_port: int
    natnet_data_port: int
    prefix: str
    addresses: tuple[str, ...]

    @property
    def router(self) -> str:
        """The Zenoh router's endpoint."""
        return f"tcp/127.0.0.1:{self.router_port}"

    @property
    def api_url(self) -> str:
        """The REST API's base URL."""
        return f"http://127.0.0.1:{self.api_port}"

    @classmethod
    def allocate(cls, drones: int, tag: str) -> Endpoints:
        """Fresh ports and addresses; ``tag`` goes into the key prefix."""
        safe = "".join(c if c.isalnum() or c in "-_" else "-" for c in tag)
        return cls(
            router_port=free_port(),
            api_port=free_port(),
            natnet_command_port=free_port(socket.SOCK_DGRAM),
            natnet_data_port=free_port(socket.SOCK_DGRAM),
            prefix=f"exp-{safe}-{os.getpid()}-{random.randrange(16**6):06x}",
            addresses=tuple(loopback_block(drones)),
        )


def fleet_data(scenario: Scenario, law: Law, endpoints: Endpoints, run_dir: Path) -> dict[str, Any]:
    """The fleet file of one run of ``scenario`` flown by ``law``."""
    if len(endpoints.addresses) < len(scenario.slaves):
        raise ValueError(
            f"{len(scenario.slaves)} drones need as many addresses, got {endpoints.addresses}"
        )
    return {
        "zenoh": {
            "mode": "client",
            "connect": [endpoints.router],
            "router_listen": [endpoints.router],
            "prefix": endpoints.prefix,
        },
        "drones": [
            {
                "id": slave.drone,
                "address": address,
                "marker_span_m": slave.span_m,
                "segment_axis": "+y",
                "start": {
                    "position": [slave.start_xy[0], slave.start_xy[1], 0.0],
                    "yaw_deg": slave.yaw_deg,
                },
            }
            for slave, address in zip(scenario.slaves, endpoints.addresses, strict=False)
        ],
        "bodies": [
            {
                "id": "pointer",
                "marker_span_m": scenario.pointer_span_m,
                "segment_axis": "+x",
                "start": {
                    "position": list(scenario.pointer_start),
                    "yaw_deg": scenario.pointer_yaw_deg,
                },
            }
        ],
        "control": {"control_rate_hz": scenario.control_hz(law)},
        "api": {
            "host": "127.0.0.1",
            "port": endpoints.api_port,
            "db_path": str(run_dir / API_DB_NAME),
        },
        "mocap": {
            "source": "optitrack",
            "host": "127.0.0.1",
            "options": {"port_command": endpoints.natnet_command_port},
            "rate_hz": scenario.mocap_rate_hz,
        },
        "sim": {"seed": scenario.seed},
    }


def compose_data(endpoints: Endpoints, project: str) -> dict[str, Any]:
    """The process graph of one run (paths relative to the run directory)."""
    common = "--config ${fleet} --prefix ${prefix} --connect " + endpoints.router
    no_restart = "no"

    def liveliness(key: str) -> dict[str, Any]:
        return {"liveliness": key, "start_period": "5s"}

    return {
        "name": project,
        "x-wingman": {
            "prefix": endpoints.prefix,
            "fleet": FLEET_NAME,
            "api_url": endpoints.api_url,
        },
        "services": {
            "router": {
                "command": "wingman router --config ${fleet} --prefix ${prefix}",
                "restart": no_restart,
                "healthcheck": liveliness("router/*"),
            },
            "sim": {
                "profiles": ["sim"],
                "command": (
                    f"wingman sim {common} --pointer still --live "
                    f"--natnet-data-port {endpoints.natnet_data_port}"
                ),
                "depends_on": {"router": {"condition": "service_healthy"}},
                "restart": no_restart,
                "healthcheck": liveliness("sim/*"),
            },
            "mocap": {
                "command": f"wingman mocap {common}",
                "depends_on": {
                    "router": {"condition": "service_healthy"},
                    "sim": {"condition": "service_healthy"},
                },
                "restart": no_restart,
                "healthcheck": liveliness("mocap/*"),
            },
            "gateway-${drone}": {
                "x-wingman": {"per_drone": True},
                "command": f"wingman gateway {common} --drone ${{drone}}",
                "depends_on": {
                    "router": {"condition": "service_healthy"},
                    "sim": {"condition": "service_healthy"},
                },
                "restart": no_restart,
                "healthcheck": liveliness("gateway/${drone}"),
            },
            "controller-${drone}": {
                "x-wingman": {"per_drone": True},
                "command": f"wingman controller {common} --drone ${{drone}}",
                "depends_on": {"gateway-${drone}": {"condition": "service_healthy"}},
                "restart": no_restart,
                "healthcheck": liveliness("controller/${drone}"),
            },
            "api": {
                "command": (
                    f"wingman api {common} --port {endpoints.api_port} "
                    f"--db {API_DB_NAME} --instance experiment"
                ),
                "depends_on": {"router": {"condition": "service_healthy"}},
                "restart": no_restart,
                "healthcheck": {
                    "http": f"{endpoints.api_url}/healthz",
                    "start_period": "5s",
                },
            },
            "record": {
                "profiles": ["record"],
                "command": f"wingman record {common} -o {RECORDING_NAME}",
                "depends_on": {"router": {"condition": "service_healthy"}},
                "restart": no_restart,
            },
        },
    }


def write_run_files(
    scenario: Scenario, law: Law, endpoints: Endpoints, run_dir: Path, project: str
) -> tuple[Path, Path]:
    """Write ``fleet.yaml`` and ``compose.yaml`` into ``run_dir``; (fleet, compose).

    The fleet file is validated before it is written (a scenario that breaks a
    fleet rule fails here, not in a child process).
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    fleet = fleet_data(scenario, law, endpoints, run_dir.resolve())
    Fleet.model_validate(fleet)
    fleet_path = run_dir / FLEET_NAME
    compose_path = run_dir / COMPOSE_NAME
    header = f"# Generated by `wingman experiment {scenario.name}` ({law} law); do not edit.\n"
    fleet_path.write_text(header + yaml.safe_dump(fleet, sort_keys=False), encoding="utf-8")
    compose_path.write_text(
        header + yaml.safe_dump(compose_data(endpoints, project), sort_keys=False),
        encoding="utf-8",
    )
    return fleet_path, compose_path


def scrubbed_environ(environ: dict[str, str] | None = None) -> dict[str, str]:
    """The environment a run's launcher starts from: ours without any ``WINGMAN_*``
    setting, so that nothing outside the run's own files can redirect it."""
    env = dict(os.environ if environ is None else environ)
    for key in list(env):
        if key.startswith("WINGMAN_"):
            del env[key]
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env
