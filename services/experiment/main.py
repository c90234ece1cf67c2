"""``wingman experiment NAME [-o DIR] [--short] [--duration S] [--law LAW]``.

Flies one experiment (``paper-fig4``, ``paper-fig5``, ``moving-master``,
``chain5``, ``brisk-master``, ``brisk-master-half``; see
:mod:`services.experiment.scenarios`) once per law on the simulated fleet,
each run in ``DIR/<law>/`` with its own process graph,
recording (``run.mcap``), logs and report (``report/index.html``), then writes
``DIR/summary.json`` and ``DIR/index.html``: every run beside the paper's
numbers. Prints the table.

Exit status: 0 when every run completed and every ``default``-law run met the
experiment's goal; 1 otherwise; 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import time
from datetime import datetime
from pathlib import Path

from services.experiment.results import summarize, text_table, write
from services.experiment.runner import RunRecord, run_once
from services.experiment.scenarios import LAWS, SCENARIOS, scenario

log = logging.getLogger("wingman.experiment")


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def default_output(name: str) -> Path:
    """``runs/experiments/<name>-<date>T<time>``."""
    return Path("runs") / "experiments" / f"{name}-{datetime.now().strftime('%Y-%m-%dT%H-%M-%S')}"


def configure(parser: argparse.ArgumentParser) -> None:
    """The experiment's options."""
    parser.add_argument(
        "name",
        choices=list(SCENARIOS),
        help="; ".join(f"{s.name}: {s.title}" for s in SCENARIOS.values()),
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        metavar="DIR",
        help="where the runs, their reports and the summary go "
        "(default runs/experiments/NAME-<date>T<time>); must not hold a run already",
    )
    parser.add_argument(
        "--short",
        action="store_true",
        help="shorter runs (for CI): each scenario's short duration",
    )
    parser.add_argument(
        "--duration",
        type=_positive,
        default=None,
        metavar="S",
        help="each run lasts S seconds from the assignment (overrides --short)",
    )
    parser.add_argument(
        "--law",
        action="append",
        choices=list(LAWS),
        default=None,
        help="fly only this law, repeatable (default: paper, then default)",
    )


def command_line(args: argparse.Namespace, out: Path) -> str:
    """The command that repeats this experiment."""
    words = ["wingman", "experiment", args.name, "-o", str(out)]
    if args.short:
        words.append("--short")
    if args.duration is not None:
        words += ["--duration", f"{args.duration:g}"]
    for law in args.law or []:
        words += ["--law", law]
    return shlex.join(words)


def run(args: argparse.Namespace) -> int:
    """Fly every run, write the summary, print the table."""
    chosen = scenario(args.name)
    laws = list(dict.fromkeys(args.law or chosen.laws))
    out: Path = (args.output or default_output(chosen.name)).resolve()
    taken = [law for law in laws if (out / law / "run.mcap").exists()]
    if taken:
        print(
            f"wingman experiment: {out} already holds a run of {', '.join(taken)}; "
            "pick a fresh -o DIR",
            file=sys.stderr,
        )
        return 2
    duration = chosen.duration(args.short, args.duration)
    command = command_line(args, out)
    began = time.monotonic()
    records: list[RunRecord] = []
    for law in laws:
        print(
            f"{chosen.name} [{law}]: mocap {chosen.mocap_rate_hz:g} Hz, control "
            f"{chosen.control_hz(law):g} Hz, {duration:g} s; in {out / law}",
            flush=True,
        )
        records.append(
            run_once(
                chosen,
                law,
                out / law,
                duration_s=duration,
                progress=lambda text: print(text, flush=True),
            )
        )
    summary = summarize(chosen, records, short=args.short, duration_s=duration, command=command)
    json_path, html_path = write(summary, out)
    print()
    print(text_table(summary))
    print(f"\n{html_path}\n{json_path}\n({time.monotonic() - began:.0f} s)", flush=True)
    return 0 if summary.ok else 1
