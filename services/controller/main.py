"""``wingman controller --drone d1 [--drone d2 ...]``: the formation controller of each
drone named.

Each follows the master named by its drone's assignment (``wingman/formations/d1``),
publishing FlightCommands on ``wingman/drones/d1/cmd`` and its FormationStatus
on ``wingman/drones/d1/formation/status``; see :mod:`services.controller.loop`.
Several drones in one process share one frame decode and one timer
(:mod:`services.controller.group`). A controller never takes off by itself:
until its drone's telemetry says it is flying, it only reports ``holding``.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from services.controller.group import ControllerGroup
from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_drone_argument, add_fleet_argument, drones_of, load_fleet

log = logging.getLogger("wingman.controller")


def configure(parser: argparse.ArgumentParser) -> None:
    """The controller's options."""
    add_fleet_argument(parser)
    add_drone_argument(parser)
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run until SIGINT or SIGTERM."""
    fleet = load_fleet(args.config)
    try:
        drones_of(fleet, args.drone)
    except KeyError as err:
        print(f"wingman controller: {err.args[0]}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with Bus(zenoh_options(args, fleet.zenoh)) as bus:
        group = ControllerGroup(bus, fleet, args.drone)
        group.start()
        for controller in group.controllers:
            bus.alive("controller", controller.id)
            log.info(
                "controller of %s up (rate %.0f Hz)", controller.id, fleet.control.control_rate_hz
            )
        stop.wait()
        group.stop()
        for controller in group.controllers:
            log.info(
                "controller of %s stopped: %d commands, %d degenerate geometries, "
                "%d dropped assignments",
                controller.id,
                controller.commands_sent,
                controller.geometry_errors,
                controller.assignments.dropped,
            )
        log.info("%d malformed payloads dropped", bus.dropped.total())
    return 0
