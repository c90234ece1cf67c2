"""``wingman natnet``: a fleet's bodies served as an OptiTrack Motive NatNet server, no drones.

Every fleet body stays at its start pose but the pointer, which follows
``--pointer SCRIPT`` (``services/sim/pointer.py``); with ``--live`` (or
``--pointer zenoh``) a ``PointerSet`` on ``{prefix}/sim/pointer/set`` puts any
body at a pose. The server is the simulator's (``services/sim/natnet.py``), with
every option of the wire open: transport, NatNet version, up axis, rate, noise,
latency, occlusions. `wingman mocap` reads it as it reads a lab's Motive; the
mocap tests and benchmarks drive ingestion with it. See ``docs/mocap.md``.

Liveliness (with ``--live``): ``sim-natnet/{address}``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import threading

from services.sim.natnet import natnet_options_from_fleet, parse_occlusion, serve_arena
from services.sim.pointer import POINTER_HELP, ScriptedArena, parse_pointer_script
from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_fleet_argument, load_fleet
from shared.models.pointer import PointerSet
from shared.natnet import DEFAULT_GROUP, SUPPORTED_VERSIONS

log = logging.getLogger("wingman.natnet")


def configure(parser: argparse.ArgumentParser) -> None:
    """The NatNet server's options."""
    add_fleet_argument(parser)
    g = parser.add_argument_group("natnet")
    g.add_argument("--host", help="address to serve on (default: the fleet's mocap.host)")
    g.add_argument(
        "--command-port", type=int, help="command port (default mocap.options.port_command or 1510)"
    )
    g.add_argument("--data-port", type=int, default=1511, help="data port (default 1511)")
    g.add_argument("--transport", choices=["unicast", "multicast"], default="unicast")
    g.add_argument("--multicast-group", default=DEFAULT_GROUP)
    g.add_argument(
        "--rate", type=float, dest="rate_hz", help="frames per second (default mocap.rate_hz)"
    )
    g.add_argument(
        "--noise", type=float, default=0.0, dest="noise_std_m", help="position noise std, m"
    )
    g.add_argument("--latency-ms", type=float, default=0.0, help="delay of every frame, ms")
    g.add_argument("--up-axis", choices=["y", "z"], help="streamed up axis (default y)")
    g.add_argument(
        "--natnet-version", default="4.1", choices=[f"{a}.{b}" for a, b in SUPPORTED_VERSIONS]
    )
    g.add_argument(
        "--occlude",
        action="append",
        default=[],
        type=parse_occlusion,
        metavar="BODY@Ts+Ds",
        help="lose BODY T s after start for D s, e.g. d2@10s+1.5s (add ':missing' to drop it "
        "from frames rather than flag it untracked); repeatable",
    )
    g.add_argument("--pointer", default="still", help=POINTER_HELP)
    g.add_argument(
        "--live",
        action="store_true",
        help="also move any body live with PointerSet messages on {prefix}/sim/pointer/set",
    )
    g.add_argument("--duration", type=float, help="stop after this many seconds")
    g.add_argument("--seed", type=int, help="seed of the noise")
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM or ``--duration``."""
    fleet = load_fleet(args.config)
    major, minor = (int(x) for x in args.natnet_version.split("."))
    options = natnet_options_from_fleet(
        fleet,
        address=args.host,
        command_port=args.command_port,
        data_port=args.data_port,
        transport=args.transport,
        multicast_group=args.multicast_group,
        rate_hz=args.rate_hz,
        noise_std_m=args.noise_std_m,
        latency_ms=args.latency_ms,
        up_axis=args.up_axis,
        natnet_version=(major, minor),
        occlusions=tuple(args.occlude),
        seed=args.seed,
    )
    script = parse_pointer_script(args.pointer, fleet)
    arena = ScriptedArena(fleet, script)
    live = args.live or args.pointer.strip() == "zenoh"
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with contextlib.ExitStack() as stack:
        if live:
            bus = stack.enter_context(Bus(zenoh_options(args, fleet.zenoh)))
            bus.subscribe(bus.keys.sim_pointer_set(), PointerSet, arena.set_live)
            bus.alive("sim-natnet", options.address)
        server = serve_arena(fleet, arena.poses, options)
        arena.start(server.elapsed)
        stack.callback(server.stop)
        log.info(
            "serving %s, pointer '%s'%s", fleet.body_ids(), args.pointer, " (live)" if live else ""
        )
        stop.wait(args.duration)
        elapsed = max(server.elapsed(), 1e-9)
        sent = server.stats.frames_sent
        log.info("sent %d frames in %.1f s (%.0f Hz)", sent, elapsed, sent / elapsed)
    return 0
