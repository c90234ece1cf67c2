"""``wingman health``: one health check, exit 0 when healthy (docker's healthcheck runs it)."""

from __future__ import annotations

import argparse

from services.launcher.health import DEFAULT_CONNECT, LivelinessClient, http_ok


def configure(parser: argparse.ArgumentParser) -> None:
    """``wingman health``'s options."""
    parser.description = "Check once whether a service is healthy; exit 0 if it is, 1 if not."
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--liveliness",
        metavar="KEY",
        nargs="+",
        help="Zenoh liveliness keys that must all be alive, e.g. wingman/alive/gateway/d1",
    )
    what.add_argument("--http", metavar="URL", help="a URL that answers 2xx when healthy")
    parser.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"Zenoh router to ask, repeatable (default {DEFAULT_CONNECT})",
    )
    parser.add_argument("--timeout", type=float, default=2.0, metavar="SECONDS", help="default 2")


def check(args: argparse.Namespace) -> bool:
    """Run the check the options describe."""
    if args.http:
        return http_ok(args.http, args.timeout)
    client = LivelinessClient(args.connect or [DEFAULT_CONNECT])
    try:
        return client.alive_all(args.liveliness, args.timeout)
    finally:
        client.close()


def run(args: argparse.Namespace) -> int:
    """``wingman health``."""
    healthy = check(args)
    target = args.http or " ".join(args.liveliness)
    print(f"{target}: {'healthy' if healthy else 'unhealthy'}")
    return 0 if healthy else 1
