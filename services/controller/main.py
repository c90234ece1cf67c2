"""``wingman controller --drone d1``: the formation controller of one drone.

It follows the master named by the drone's assignment (``wingman/formations/d1``),
publishing FlightCommands on ``wingman/drones/d1/cmd`` and its FormationStatus
on ``wingman/drones/d1/formation/status``; see :mod:`services.controller.loop`.
It never takes off by itself: until the drone's telemetry says it is flying,
it only reports ``holding``.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from services.controller.loop import Controller
from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_drone_argument, add_fleet_argument, load_fleet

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
        fleet.drone(args.drone)
    except KeyError as err:
        print(f"wingman controller: {err.args[0]}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with Bus(zenoh_options(args, fleet.zenoh)) as bus:
        controller = Controller(bus, fleet, args.drone)
        controller.start()
        bus.alive("controller", args.drone)
        log.info("controller of %s up (rate %.0f Hz)", args.drone, fleet.control.control_rate_hz)
        stop.wait()
        controller.stop()
        log.info(
            "controller of %s stopped: %d commands, %d degenerate geometries, %d dropped payloads",
            args.drone,
            controller.commands_sent,
            controller.geometry_errors,
            bus.dropped.total() + controller.assignments.dropped,
        )
    return 0
