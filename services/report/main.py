"""``wingman report FILE [FILE ...] -o DIR [--paper-reference fig4|fig5]``.

Writes ``DIR/index.html`` with ``trajectory.png``, one ``error-<slave>.png`` per
slave and ``summary.json`` beside it. Exit code 0 on success, 1 if a recording
is missing, unreadable or holds nothing to report. See ``docs/recording.md``.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from mcap.exceptions import McapError

from services.report.build import EmptyRecordingError, build_report
from services.report.metrics import DEFAULT_STEADY_WINDOW_S
from services.report.reference import PAPER_REFERENCES
from services.report.summary import HTML_NAME

log = logging.getLogger("wingman.report")


def _seconds(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative number of seconds, got {text}")
    return value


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


def run(args: argparse.Namespace) -> int:
    """Write the report; print where it is and one line per slave."""
    files: list[Path] = args.files
    out: Path = args.output or default_output(files[0])
    try:
        summary = build_report(
            files,
            out,
            args.paper_reference,
            hold_s=args.hold,
            steady_window_s=args.steady_window,
        )
    except (OSError, McapError, EmptyRecordingError) as err:
        log.error("%s", err)
        return 1
    for slave in summary.slaves:
        m = slave.metrics
        converge = (
            f"{m.time_to_converge_s:.2f} s" if m.time_to_converge_s is not None else "not converged"
        )
        print(f"{slave.drone}: converged {converge}, failsafe {m.failsafe_s:.2f} s")
    print(out / HTML_NAME)
    return 0
