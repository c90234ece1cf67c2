"""``wingman record [-o FILE | --runs-dir DIR] [--keys 'wingman/**']``: every key to an MCAP file.

The file is ``-o FILE``, else ``DIR/<date>T<time>.mcap`` (``--runs-dir``, default
``./runs``); its absolute path is logged.

With ``--keys``, one Zenoh subscriber on that key expression. By default every
key under the prefix (``Keys.all_but_body_poses``): the bodies' own pose keys
are heard only while no ``MocapFrame`` comes, since the recorder writes each
frame's bodies on their pose keys itself (``shared/recording/frame_poses.py``;
at 50 drones, 6,120 samples a second that neither the mocap, the router nor the
recorder then handles). A subscriber's callback only stamps the receive time
and enqueues the payload; a writer thread does everything else
(parsing, compression, disk), so Zenoh's thread never waits on the disk
(``services/record/inbox.py``). If the inbox is full (the disk has stalled) the
newest payload is dropped and counted rather than blocking Zenoh.

SIGINT or SIGTERM: stop subscribing, write what is queued, close the file with
its summary and index. ``kill -9``: the file keeps every chunk written up to
the last flush, at most ``--flush-interval`` ago. See ``docs/recording.md``.
"""

from __future__ import annotations

import argparse
import logging
import re
import signal
import socket
import threading
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

import zenoh

from services.record.inbox import Inbox, WriterThread
from shared.bus import Bus, add_zenoh_arguments, zenoh_options
from shared.fleet import add_fleet_argument, fleet_path, load_fleet
from shared.keys import Keys
from shared.process import leave
from shared.recording.writer import DEFAULT_FLUSH_INTERVAL_S, FlightRecorder

log = logging.getLogger("wingman.record")


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def default_output(runs_dir: Path) -> Path:
    """``RUNS_DIR/<local date and time>.mcap``, absolute."""
    return (runs_dir / f"{datetime.now().strftime('%Y-%m-%dT%H-%M-%S')}.mcap").resolve()


def configure(parser: argparse.ArgumentParser) -> None:
    """The recorder's options."""
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        metavar="FILE",
        help="the MCAP file (default RUNS_DIR/<date>T<time>.mcap); never overwritten",
    )
    parser.add_argument(
        "--runs-dir",
        type=Path,
        default=Path("runs"),
        metavar="DIR",
        help="where the default file goes (default ./runs; `wingman up` passes its own)",
    )
    parser.add_argument(
        "--keys",
        default=None,
        metavar="KEYEXPR",
        help="the key expression to record (default '<prefix>/**', every Wingman key)",
    )
    parser.add_argument(
        "--split-size",
        type=_positive,
        default=None,
        metavar="MB",
        help="start a new numbered file (FILE_000.mcap, ...) before one passes MB megabytes",
    )
    parser.add_argument(
        "--split-duration",
        type=_positive,
        default=None,
        metavar="S",
        help="start a new numbered file once one spans S seconds",
    )
    parser.add_argument(
        "--flush-interval",
        type=_positive,
        default=DEFAULT_FLUSH_INTERVAL_S,
        metavar="S",
        help="close the open chunk at least this often, so a crash loses at most S seconds "
        f"(default {DEFAULT_FLUSH_INTERVAL_S})",
    )
    parser.add_argument(
        "--no-fsync",
        action="store_true",
        help="do not fsync after each flush (a crash still loses at most S s; a power cut more)",
    )
    parser.add_argument(
        "--name",
        default=None,
        help="this recorder's liveliness name, record/NAME (default: the host name)",
    )
    parser.add_argument(
        "--queue-size",
        type=int,
        default=100_000,
        metavar="N",
        help="payloads that may wait for the disk before new ones are dropped",
    )
    parser.add_argument(
        "--stats-interval",
        type=_positive,
        default=10.0,
        metavar="S",
        help="log the counts every S seconds",
    )
    add_fleet_argument(parser)
    add_zenoh_arguments(parser)


class Hearing:
    """The recorder's subscriptions: ``expressions`` if given, else every key under the
    prefix, with the bodies' own pose keys only while their poses are not in frames."""

    def __init__(
        self, bus: Bus, put: Callable[[str, bytes], None], expressions: list[str] | None
    ) -> None:
        self.bus = bus
        self.put = put
        self.fixed = expressions is not None
        chosen = expressions if expressions is not None else bus.keys.all_but_body_poses()
        self.subscribers = [bus.subscribe_raw(e, put) for e in chosen]
        self.poses: zenoh.Subscriber[None] | None = None

    def follow(self, poses_in_frames: bool) -> None:
        """Hear the pose keys, or stop hearing them, as the frames come or stop."""
        if self.fixed:
            return
        if not poses_in_frames and self.poses is None:
            self.poses = self.bus.subscribe_raw(self.bus.keys.body_pose("*"), self.put)
            log.info("no MocapFrame: hearing each body's own pose key")
        elif poses_in_frames and self.poses is not None:
            self.bus.undeclare(self.poses)
            self.poses = None
            log.info("MocapFrames come: recording the bodies' poses from them")

    def undeclare(self) -> None:
        """Stop hearing anything."""
        for subscriber in [*self.subscribers, *([self.poses] if self.poses else [])]:
            self.bus.undeclare(subscriber)
        self.subscribers, self.poses = [], None


def token_name(text: str) -> str:
    """``text`` as one chunk of a key: anything but [A-Za-z0-9_.-] becomes '-'."""
    return re.sub(r"[^A-Za-z0-9_.-]", "-", text) or "recorder"


def _log_counts(recorder: FlightRecorder, dropped: int, since: float, written_before: int) -> int:
    written = recorder.stats.total_written()
    elapsed = max(time.monotonic() - since, 1e-9)
    log.info(
        "%d messages on %d keys (%.0f/s), %d skipped (not JSON), %d dropped (queue full), "
        "%s ~%.1f MB",
        written,
        len(recorder.stats.written),
        (written - written_before) / elapsed,
        recorder.stats.total_skipped(),
        dropped,
        recorder.current_path,
        recorder.size_estimate() / 1e6,
    )
    return written


def run(args: argparse.Namespace) -> int:
    """Record until SIGINT or SIGTERM; 1 if the file could not be written."""
    fleet = load_fleet(args.config)
    fleet_file = fleet_path(args.config)
    options = zenoh_options(args, fleet.zenoh)
    keys = Keys(options.prefix)
    expression = args.keys or keys.all()
    try:
        zenoh.KeyExpr(expression)
    except zenoh.ZError as err:
        log.error("--keys %r is not a key expression: %s", expression, err)
        return 2
    output = args.output.resolve() if args.output else default_output(args.runs_dir)
    name = token_name(args.name or socket.gethostname())
    try:
        recorder = FlightRecorder(
            output,
            keys=keys,
            fleet_text=fleet_file.read_text(encoding="utf-8"),
            metadata={"fleet_path": str(fleet_file), "keys": expression, "recorder": name},
            flush_interval_s=args.flush_interval,
            split_size_bytes=None if args.split_size is None else int(args.split_size * 1e6),
            split_duration_s=args.split_duration,
            fsync=not args.no_fsync,
        )
    except FileExistsError as err:
        log.error("%s exists; recordings are never overwritten", err.filename or output)
        return 1
    except OSError as err:
        log.error("cannot create %s: %s", output, err)
        return 1
    inbox = Inbox(args.queue_size)
    writer = WriterThread(recorder, inbox)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    writer.start()
    try:
        with Bus(options) as bus:
            hearing = Hearing(bus, inbox.put, [args.keys] if args.keys else None)
            bus.alive("record", name)
            log.info("recording %s to %s as record/%s", expression, output, name)
            since, written = time.monotonic(), 0
            while not stop.is_set() and not writer.failed.is_set():
                hearing.follow(recorder.poses_in_frames(time.time_ns()))
                stop.wait(min(0.5, args.stats_interval))
                if time.monotonic() - since >= args.stats_interval:
                    written = _log_counts(recorder, inbox.dropped, since, written)
                    since = time.monotonic()
            hearing.undeclare()
    finally:
        # The session is closed: nothing more is enqueued. Write the rest, then close.
        inbox.close()
        writer.join()
        try:
            recorder.close()
        except OSError as err:
            log.error("could not close %s: %s", recorder.current_path, err)
            writer.error = writer.error or err
    stats = recorder.stats
    for key, count in sorted(stats.written.items()):
        log.info("  %s: %d", key, count)
    for topic, count in sorted(stats.derived.items()):
        log.info("  %s: %d (derived, for Foxglove)", topic, count)
    log.info(
        "recorded %d messages on %d keys into %s; %d skipped (not JSON), %d invalid, "
        "%d dropped (queue full)",
        stats.total_written(),
        len(stats.written),
        ", ".join(str(p) for p in stats.parts),
        stats.total_skipped(),
        sum(stats.invalid.values()),
        inbox.dropped,
    )
    leave(1 if writer.error is not None else 0)  # the session is closed, the file written
