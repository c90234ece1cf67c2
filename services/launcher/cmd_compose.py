"""``wingman compose``: print the expanded graph, or with ``--docker`` a docker compose file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from services.launcher import docker
from services.launcher.health import DEFAULT_CONNECT
from services.launcher.main import connect_endpoints, describe
from services.launcher.project import add_selection_arguments, load_plan
from shared.errors import WingmanError


def configure(parser: argparse.ArgumentParser) -> None:
    """``wingman compose``'s options."""
    parser.description = (
        "Print the graph `wingman up` would run (per-drone services expanded); "
        "with --docker, write the equivalent docker compose file."
    )
    add_selection_arguments(parser)
    parser.add_argument(
        "--docker", action="store_true", help="write a docker compose file (one wingman image)"
    )
    parser.add_argument("-o", "--output", metavar="FILE", help="write here instead of stdout")
    parser.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"Zenoh router the liveliness healthchecks ask (default {DEFAULT_CONNECT})",
    )
    parser.add_argument(
        "--grace", type=float, default=5.0, metavar="SECONDS", help="stop_grace_period (default 5)"
    )
    parser.add_argument(
        "--context",
        metavar="DIR",
        help="docker build context (default: the Wingman checkout, relative to the output)",
    )


def run(args: argparse.Namespace) -> int:
    """``wingman compose``."""
    out = Path(args.output) if args.output else None
    try:
        if args.docker:
            _, plan = load_plan(
                args,
                python="python",
                fleet_as=docker.CONTAINER_FLEET,
                runs_dir_as=docker.CONTAINER_RUNS,
            )
            context = args.context or docker.relative_context(out)
            document = docker.to_docker(
                plan, context=context, connect=connect_endpoints(args), grace=args.grace
            )
            text = docker.dump(document, plan.compose_path)
        else:
            _, plan = load_plan(args)
            text = describe(plan) + "\n"
    except WingmanError as exc:
        print(f"wingman compose: {exc}", file=sys.stderr)
        return 2
    if out is None:
        sys.stdout.write(text)
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}", file=sys.stderr)
    return 0
