"""``wingman wait --converged [DRONE ...] [--timeout S]``: until drones hold their formations.

With no drone named, every drone with a formation in force. A drone counts as
converged when its controller's latest status (less than ``STALE_S`` old) says
``converged`` about the assignment in force (its revision). Exit 0 once every one
is, 1 at the timeout (or with no formation to wait for), 2 for an unknown drone;
the status table is printed either way.

    wingman formation set d2 --master d1 --shape square
    wingman wait --converged d2 --timeout 30s && echo "d2 is in place"
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from services.client.http import add_client_arguments, client_from
from services.client.status import fetch, is_converged, render
from shared.duration import parse_duration
from shared.errors import WingmanError

#: How often the API is asked, s.
POLL_S = 0.2
DEFAULT_TIMEOUT = "60s"


def _seconds(text: str) -> float:
    """``30``, ``30s``, ``1m30s``: seconds."""
    try:
        return parse_duration(float(text))
    except ValueError:
        pass
    try:
        return parse_duration(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def configure(parser: argparse.ArgumentParser) -> None:
    add_client_arguments(parser, request_timeout=False)
    parser.add_argument(
        "--converged",
        action="store_true",
        help="wait until the drones hold their formations (the condition to wait for)",
    )
    parser.add_argument(
        "drones", nargs="*", metavar="DRONE", help="default: every drone with a formation"
    )
    parser.add_argument(
        "--timeout",
        type=_seconds,
        default=DEFAULT_TIMEOUT,
        metavar="S",
        help=f"give up after this long: seconds, or 30s, 2m (default {DEFAULT_TIMEOUT})",
    )


def waited_for(args: argparse.Namespace, drones: list[dict[str, Any]]) -> list[str]:
    """The drones to wait for; SystemExit(2) for one the fleet does not have."""
    known = [d["id"] for d in drones]
    unknown = [d for d in args.drones if d not in known]
    if unknown:
        print(
            f"wingman wait: no drone {', '.join(unknown)} in the fleet ({', '.join(known)})",
            file=sys.stderr,
        )
        raise SystemExit(2)
    return list(args.drones) or [d["id"] for d in drones if d.get("formation")]


def run(args: argparse.Namespace) -> int:
    if not args.converged:
        print("wingman wait: say what to wait for: --converged", file=sys.stderr)
        return 2
    client = client_from(args)
    client.timeout_s = max(1.0, min(client.timeout_s, args.timeout))
    deadline = time.monotonic() + args.timeout
    try:
        seen = fetch(client)
        wanted = waited_for(args, seen["drones"])
        if not wanted:
            print(render(seen))
            print("wingman wait: no drone has a formation in force", file=sys.stderr)
            return 1
        while True:
            by_id = {d["id"]: d for d in seen["drones"]}
            pending = [d for d in wanted if not is_converged(by_id[d])]
            if not pending or time.monotonic() >= deadline:
                break
            time.sleep(min(POLL_S, max(0.0, deadline - time.monotonic())))
            seen = fetch(client)
    except WingmanError as err:
        print(f"wingman wait: {err}", file=sys.stderr)
        return 1
    print(render(seen))
    if pending:
        print(
            f"wingman wait: not converged after {args.timeout:g} s: {', '.join(pending)}",
            file=sys.stderr,
        )
        return 1
    print(f"converged: {', '.join(wanted)}")
    return 0
