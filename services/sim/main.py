"""``wingman sim``: every fleet drone as a simulated AR.Drone 2.0, in one arena.

Each drone answers the real AT / navdata protocol on UDP 5556 / 5554 of its
own loopback address from the fleet file (``127.0.1.1``, ``127.0.1.2``, ...;
Linux routes all of 127/8 to ``lo`` without setup), so any AR.Drone client
(``wingman gateway``, node-ar-drone, pyardrone) can fly it. The arena steps
every body at ``sim.rate_hz`` and publishes the ground truth of every body on
``wingman/sim/truth`` at ``sim.truth_rate_hz``. Liveliness: ``sim/main``.

Other arena services (the NatNet mocap server) read :meth:`Arena.poses`; the
pointer scripts call :meth:`Arena.set_motion`. See ``services/sim/arena.py``.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time

from services.sim.arena import Arena
from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_fleet_argument, load_fleet

log = logging.getLogger("wingman.sim")


def configure(parser: argparse.ArgumentParser) -> None:
    """The simulator's options."""
    add_fleet_argument(parser)
    parser.add_argument(
        "--drone",
        action="append",
        metavar="ID",
        help="simulate only this drone, repeatable (default: every fleet drone)",
    )
    parser.add_argument("--seed", type=int, default=None, help="override sim.seed")
    parser.add_argument(
        "--rate-hz", type=float, default=None, help="physics steps a second (sim.rate_hz)"
    )
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run until SIGINT or SIGTERM."""
    fleet = load_fleet(args.config)
    arena = Arena(fleet, drones=args.drone, seed=args.seed, rate_hz=args.rate_hz)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        arena.open()
    except OSError as err:
        log.error("cannot bind the simulated drones' UDP ports: %s", err)
        return 1
    try:
        with Bus(zenoh_options(args, fleet.zenoh)) as bus:
            bus.alive("sim", "main")
            truth = bus.publisher(bus.keys.sim_truth())
            arena.start()
            for drone in arena.drones.values():
                log.info(
                    "%s listening on %s (AT %d, navdata %d)",
                    drone.id,
                    drone.address,
                    drone.at_port,
                    drone.navdata_port,
                )
            period = 1.0 / fleet.sim.truth_rate_hz
            next_t = time.monotonic()
            while not stop.is_set():
                try:
                    truth.put(arena.truth(time.time_ns()))
                except Exception:
                    log.exception("cannot publish the sim truth")
                next_t += period
                delay = next_t - time.monotonic()
                if delay < -1.0:
                    next_t = time.monotonic()
                stop.wait(max(0.0, delay))
    finally:
        arena.close()
    for drone in arena.drones.values():
        log.info("%s: %s", drone.id, drone.stats)
    log.info("sim stopped after %.1f s simulated, %d overruns", arena.time_s, arena.overruns)
    return 0
