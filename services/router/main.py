"""``wingman router --listen tcp/127.0.0.1:7447``: the hub the services connect to.

On one host every service connects to this router. Past one host, run one router
per host and join them with ``--connect`` to the other hosts' routers (the fleet
file's ``zenoh.router_connect``). A dedicated router host may run ``zenohd``
instead; see ``docs/deploy.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import signal
import threading

from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_fleet_argument, load_fleet

log = logging.getLogger("wingman.router")


def configure(parser: argparse.ArgumentParser) -> None:
    """The router's options."""
    add_fleet_argument(parser)
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run until SIGINT or SIGTERM."""
    fleet = load_fleet(args.config)
    zenoh = fleet.zenoh
    if args.listen is None:
        args.listen = list(zenoh.router_listen)
    if args.connect is None:
        args.connect = list(zenoh.router_connect)
    options = zenoh_options(args, zenoh, default_mode="router")
    options = dataclasses.replace(options, mode="router")
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with Bus(options) as bus:
        bus.alive("router", bus.zid)
        log.info("router %s listening on %s", bus.zid, ", ".join(options.listen))
        stop.wait()
    log.info("router stopped")
    return 0
