"""``wingman takeoff|land|hover|emergency|reset DRONE... | --all``, through the API.

``--all`` is for land, hover and emergency only (``/api/v1/fleet/{command}``):
taking off or resetting the whole fleet at once is left to one drone at a time.
"""

from __future__ import annotations

import argparse
import sys

from services.client.http import add_client_arguments, client_from
from shared.errors import WingmanError

FLEET_WIDE = {"land", "hover", "emergency"}


def configure(parser: argparse.ArgumentParser) -> None:
    add_client_arguments(parser)
    parser.add_argument("drones", nargs="*", metavar="DRONE", help="drone ids, e.g. d1 d2")
    parser.add_argument(
        "--all", action="store_true", help="every drone (land, hover and emergency only)"
    )


def run(args: argparse.Namespace) -> int:
    mode = args.role
    name = f"wingman {mode}"
    if args.all == bool(args.drones):
        print(f"{name}: name drones, or give --all", file=sys.stderr)
        return 2
    if args.all and mode not in FLEET_WIDE:
        print(f"{name}: --all is only for {', '.join(sorted(FLEET_WIDE))}", file=sys.stderr)
        return 2
    client = client_from(args)
    failed = 0
    try:
        if args.all:
            answer = client.post(f"/api/v1/fleet/{mode}")
            sent = answer["sent"]
            for refused in answer.get("not_sent", []):
                print(f"{name}: {refused['msg']}", file=sys.stderr)
                failed += 1
        else:
            sent = []
            for drone in args.drones:
                try:
                    sent += client.post(f"/api/v1/drones/{drone}/{mode}")["sent"]
                except WingmanError as err:
                    print(f"{name}: {err}", file=sys.stderr)
                    failed += 1
    except WingmanError as err:
        print(f"{name}: {err}", file=sys.stderr)
        return 1
    for command in sent:
        print(f"{command['drone']}: {command['mode']} sent (seq {command['seq']})")
    return 1 if failed else 0
