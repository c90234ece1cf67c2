"""``wingman report FILE [FILE ...] -o DIR [--paper-reference fig4|fig5] [--from T] [--to T]``.

Writes ``DIR/index.html`` with ``trajectory.png``, one ``error-<slave>.png`` per
slave and ``summary.json`` beside it, and prints one line per slave. Only time
in flight counts (``services/report/episode.py``); ``--from``/``--to`` cut a
window of the recording. Exit code 0 on success, 1 if a recording is missing,
unreadable or holds nothing to report (in the window), 2 for bad options. See
``docs/recording.md``.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from mcap.exceptions import McapError

from services.report.build import EmptyRecordingError, build_report
from services.report.metrics import DEFAULT_STEADY_WINDOW_S
from services.report.reference import PAPER_REFERENCES
from services.report.summary import HTML_NAME, SlaveReport
from shared.duration import parse_duration

log = logging.getLogger("wingman.report")


def _seconds(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative number of seconds, got {text}")
    return value


def _time(text: str) -> float:
    """``90``, ``90s``, ``1m30s``: seconds since the recording's start."""
    try:
        return _seconds(text)
    except (ValueError, argparse.ArgumentTypeError):
        pass
    try:
        return parse_duration(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _positive_seconds(text: str) -> float:
    value = _seconds(text)
    if value == 0:
        raise argparse.ArgumentTypeError("must be positive")
    return value


def default_output(first: Path) -> Path:
    """``runs/flight.mcap`` -> ``runs/flight-report``."""
    return first.with_name(f"{first.stem}-report")


def configure(parser: argparse.ArgumentParser) -> None:
    """The report's options."""
    parser.add_argument(
        "files",
        nargs="+",
        type=Path,
        metavar="FILE",
        help="the recording: MCAP files (one timeline) or a split recording's base name",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        metavar="DIR",
        help="the report's directory (default: FILE's name with -report, next to it)",
    )
    parser.add_argument(
        "--paper-reference",
        choices=sorted(PAPER_REFERENCES),
        default=None,
        help="set the paper's numbers of Fig. 4 or Fig. 5 beside the run's",
    )
    parser.add_argument(
        "--hold",
        type=_seconds,
        default=None,
        metavar="S",
        help="converged once the band has held S seconds (default: until the end of the flight)",
    )
    parser.add_argument(
        "--steady-window",
        type=_positive_seconds,
        default=DEFAULT_STEADY_WINDOW_S,
        metavar="S",
        help=f"the steady error is over the last S seconds (default {DEFAULT_STEADY_WINDOW_S:g})",
    )
    parser.add_argument(
        "--from",
        dest="from_s",
        type=_time,
        default=None,
        metavar="T",
        help="report from T into the recording (seconds, or 1m30s; since its first pose, "
        "status or assignment, as the page's times)",
    )
    parser.add_argument(
        "--to",
        dest="to_s",
        type=_time,
        default=None,
        metavar="T",
        help="report up to T into the recording",
    )


def slave_line(slave: SlaveReport) -> str:
    """One slave's verdict: converged or not, steady error, time in failsafe."""
    m = slave.metrics
    if not m.flight_samples:
        return f"{slave.drone}: no status in flight"
    parts = [
        f"converged in {m.time_to_converge_s:.2f} s"
        if m.time_to_converge_s is not None
        else "not converged"
    ]
    if m.steady_error_mean_m is not None:
        parts.append(f"steady error {m.steady_error_mean_m:.3f} m")
    parts.append(f"failsafe {m.failsafe_s:.2f} s")
    parts.append(f"{m.flight_duration_s:.1f} s in flight")
    return f"{slave.drone}: " + ", ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Write the report; print where it is and one line per slave."""
    files: list[Path] = args.files
    out: Path = args.output or default_output(files[0])
    if args.from_s is not None and args.to_s is not None and args.from_s >= args.to_s:
        log.error("--from %g s must be before --to %g s", args.from_s, args.to_s)
        return 2
    try:
        summary = build_report(
            files,
            out,
            args.paper_reference,
            hold_s=args.hold,
            steady_window_s=args.steady_window,
            from_s=args.from_s,
            to_s=args.to_s,
        )
    except (OSError, McapError, EmptyRecordingError) as err:
        log.error("%s", err)
        return 1
    for slave in summary.slaves:
        print(slave_line(slave))
    print(out / HTML_NAME)
    return 0
