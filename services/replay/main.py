"""``wingman replay FILE [--keys PATTERN ...] [--speed 1.0] [--loop]``.

Republishes a recording's payloads on their keys with the original timing
(relative log times, divided by ``--speed``), on a monotonic clock. ``--keys``
takes Zenoh key expressions (``'wingman/bodies/**'``, ``'**/cmd'``); repeat it
for several. FILE may be a split recording's base name (``runs/a.mcap`` for
``runs/a_000.mcap``, ...) or several files, played as one timeline.

Mocap ingestion replays with :func:`shared.recording.player.replay_mocap`.
"""

from __future__ import annotations

import argparse
import logging
import signal
import socket
import sys
import threading
from pathlib import Path

import zenoh
from mcap.exceptions import McapError

from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_fleet_argument, load_fleet
from shared.recording.player import replay
from shared.recording.reader import Recording, recording_parts
from shared.recording.writer import METADATA_NAME

log = logging.getLogger("wingman.replay")

#: Python hands the interpreter lock over every 5 ms by default; the reader thread
#: would then delay a due message by up to that much.
SWITCH_INTERVAL_S = 0.0005


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def configure(parser: argparse.ArgumentParser) -> None:
    """The player's options."""
    parser.add_argument("files", nargs="+", type=Path, metavar="FILE", help="the recording")
    parser.add_argument(
        "--keys",
        action="append",
        default=None,
        metavar="PATTERN",
        help="replay only keys matching this key expression; repeatable (default: every key)",
    )
    parser.add_argument(
        "--speed", type=_positive, default=1.0, help="time scale: 2 plays twice as fast"
    )
    parser.add_argument("--loop", action="store_true", help="start again at the end, forever")
    parser.add_argument(
        "--rewrite-prefix",
        action="store_true",
        help="publish under this session's prefix (--prefix, the fleet file) instead of the "
        "recorded one",
    )
    parser.add_argument(
        "--drop",
        action="store_true",
        help="drop messages when Zenoh's queues are full, as live publishers do, instead of "
        "waiting (the default, so that a replay loses nothing)",
    )
    parser.add_argument(
        "--name", default=None, help="liveliness name, replay/NAME (default: the host name)"
    )
    add_fleet_argument(parser)
    add_zenoh_arguments(parser)


def _recorded_prefix(files: list[Path]) -> str | None:
    for given in files:
        for path in recording_parts(given):
            with Recording(path) as recording:
                prefix = recording.metadata().get("prefix")
                if prefix:
                    return prefix
    return None


def run(args: argparse.Namespace) -> int:
    """Replay until the end (or, with --loop, until SIGINT or SIGTERM)."""
    fleet = load_fleet(args.config)
    options = zenoh_options(args, fleet.zenoh)
    try:
        for pattern in args.keys or ():
            zenoh.KeyExpr(pattern)
    except zenoh.ZError as err:
        log.error("--keys: not a key expression: %s", err)
        return 2
    try:
        recorded_prefix = _recorded_prefix(args.files)
    except (OSError, McapError) as err:
        log.error("cannot read the recording: %s", err)
        return 1
    if args.rewrite_prefix and recorded_prefix is None:
        log.error("--rewrite-prefix: the recording has no '%s' metadata prefix", METADATA_NAME)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    name = args.name or socket.gethostname()
    with Bus(options) as bus:
        bus.alive("replay", "".join(c if c.isalnum() or c in "_.-" else "-" for c in name))
        log.info(
            "replaying %s at x%g%s",
            ", ".join(map(str, args.files)),
            args.speed,
            ", looping" if args.loop else "",
        )
        stats = replay(
            bus,
            args.files,
            keys=args.keys,
            speed=args.speed,
            loop=args.loop,
            stop=stop,
            from_prefix=recorded_prefix if args.rewrite_prefix else None,
            to_prefix=options.prefix if args.rewrite_prefix else None,
            block=not args.drop,
        )
    log.info(
        "replayed %d messages on %d keys in %d pass(es); latest message %.1f ms after its time",
        stats.total(),
        len(stats.published),
        stats.passes,
        stats.max_late_s * 1e3,
    )
    if stats.total() == 0 and not stop.is_set():
        log.error("no message matched %s", args.keys or "any key")
        return 1
    return 0
