"""``wingman demo``: start the simulated fleet, take off, and fly the chain
pointer -> d1 -> d2 -> d3 (a rectangle, a square and a trapezoid) through the REST API.

It keeps running until Ctrl-C. ``--headless-for 30s`` runs it for a fixed time
and exits 0 only if every slave converged (and held) by then.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import threading
import time
from pathlib import Path

from services.client.http import ApiClient
from services.client.swarm import Swarm
from services.launcher.graph import Graph, GraphError
from shared.duration import parse_duration
from shared.fleet import Fleet, add_fleet_argument, fleet_path, load_fleet
from shared.models import FormationSpec

log = logging.getLogger("wingman.demo")


#: The shapes of the demo's chain, link by link: pointer -> d1 -> d2 -> d3.
SHAPES = ("rectangle", "square", "trapezoid")
#: How long the graph may take to serve a ready API, s.
API_TIMEOUT_S = 120.0


def chain(slaves: list[str], spans: dict[str, float], root: str) -> dict[str, FormationSpec]:
    """The demo's chain: each slave follows the one before it, the first the root.

    Lengths come from the fleet file's marker spans (m): Lp is the master's, Lq
    the slave's, and L is 2.0 m for the first link and 1.5 m after it (a square
    takes L = Lp). The default fleet's spans fit a rectangle, a square and a
    trapezoid; a fleet whose spans do not fit fails here with the shape's rule.
    """
    specs: dict[str, FormationSpec] = {}
    master = root
    for i, slave in enumerate(slaves):
        shape = SHAPES[i % len(SHAPES)]
        lengths = {"master_span_m": spans[master], "slave_span_m": spans[slave]}
        if shape != "square":
            lengths["distance_m"] = 2.0 if i == 0 else 1.5
        specs[slave] = FormationSpec.model_validate({"master": master, "shape": shape, **lengths})
        master = slave
    return specs


def configure(parser: argparse.ArgumentParser) -> None:
    """The demo's options."""
    add_fleet_argument(parser)
    parser.add_argument(
        "--headless-for",
        metavar="DURATION",
        help="run for this long (e.g. 30s), then exit 0 only if every slave converged",
    )
    parser.add_argument(
        "--api-url", help="where `wingman up` serves the API (default: the fleet file's api)"
    )
    parser.add_argument("--log-dir", type=Path, help="also keep one log file per service here")
    parser.add_argument(
        "--project-directory",
        type=Path,
        help="where the services run (default: the checkout's deploy/)",
    )
    parser.add_argument(
        "--runs-dir",
        type=Path,
        help="where the recording goes (default ./runs of the directory the demo runs in)",
    )


def run(args: argparse.Namespace) -> int:
    """Start the fleet, fly the chain, and report."""
    fleet_file = fleet_path(args.config).resolve()
    fleet = load_fleet(fleet_file)
    headless_s = parse_duration(args.headless_for) if args.headless_for else None
    up = ["--sim", "--fleet", str(fleet_file)]
    if args.log_dir:
        up += ["--log-dir", str(args.log_dir)]
    if args.project_directory:
        up += ["--project-directory", str(args.project_directory)]
    if args.runs_dir:
        up += ["--runs-dir", str(args.runs_dir)]
    if args.api_url is None:
        args.api_url = f"http://127.0.0.1:{fleet.api.port}"
    if headless_s is not None:
        up += ["--no-color"]
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with Graph(up) as graph:
        return _fly(args, fleet, headless_s, graph, stop)


def _fly(
    args: argparse.Namespace,
    fleet: Fleet,
    headless_s: float | None,
    graph: Graph,
    stop: threading.Event,
) -> int:
    api = ApiClient(args.api_url, actor="demo")
    try:
        if not graph.wait_until(api.ready, API_TIMEOUT_S, "the API to be ready", stop=stop):
            return 130
    except GraphError as err:
        log.error("%s", err)
        return 1
    swarm = Swarm(args.api_url, actor="demo")
    drones = [d.id for d in fleet.drones]
    root = fleet.bodies[0].id if fleet.bodies else drones[0]
    spans = {d.id: d.marker_span_m for d in fleet.drones} | {
        b.id: b.marker_span_m for b in fleet.bodies
    }
    slaves = drones if root not in drones else drones[1:]
    specs = chain(slaves, spans, root)
    if not swarm.wait_linked(timeout_s=60):
        log.error("not every drone's gateway hears its drone after 60 s")
        return 1
    log.info("taking off: %s", ", ".join(drones))
    if not swarm.wait_flying(timeout_s=30, retry_s=3.0):
        log.error("not every drone is flying after 30 s")
        return 1
    swarm.assign(specs, replace=True)
    started = time.monotonic()
    _print_help(args.api_url, specs)
    if headless_s is None:
        stop.wait()
        swarm.land()
        return 0
    converged = False
    while not stop.is_set() and time.monotonic() - started < headless_s:
        converged = all(swarm[d].converged() for d in specs)
        stop.wait(0.5)
    converged = converged and all(swarm[d].converged() for d in specs)
    for drone in specs:
        status = (swarm[drone].status().get("formation_status") or {}).get("message") or {}
        distance, theta = status.get("distance_m", math.nan), status.get("theta", math.nan)
        print(
            f"{drone}: {status.get('state', '?')}, |T| = {distance:.3f} m, "
            f"theta = {math.degrees(theta):.1f} deg, converged = {status.get('converged')}"
        )
    swarm.land()
    print("every slave converged" if converged else "NOT every slave converged")
    return 0 if converged else 1


def _print_help(url: str, specs: dict[str, FormationSpec]) -> None:
    lines = [
        "",
        "Wingman demo: the simulated fleet is flying.",
        f"  Live:  {url}/  (the map, the table, the controls)",
        f"  API:   {url}",
        f"  Docs:  {url}/docs",
        "  Chain: " + " -> ".join([next(iter(specs.values())).master, *specs]),
        "",
        "Change a formation:",
        f"  curl -X PUT {url}/api/v1/formations/d2 -H 'Content-Type: application/json' \\",
        '       -d \'{"master": "d1", "shape": "rectangle", "distance_m": 2.0, "side": "right"}\'',
        "  wingman formation set d2 --master d1 --shape rectangle --distance 2.0 --side right",
        "  wingman status",
        "",
        "Ctrl-C lands and stops everything.",
        "",
    ]
    print("\n".join(lines), flush=True)
