"""``wingman formation set|list|show|clear|apply``: formations, through the API.

wingman formation set d2 --master d1 --shape square
wingman formation set d3 --master d1 --shape rectangle --distance 2 --side right --dry-run
wingman formation list
wingman formation clear d2
wingman formation apply batch.yaml        # a list of {drone, spec}; all or nothing
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import yaml

from services.client.http import add_client_arguments, client_from
from services.client.output import tree
from shared.errors import WingmanError


def configure(parser: argparse.ArgumentParser) -> None:
    add_client_arguments(parser)
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    set_ = sub.add_parser("set", help="assign a formation to one drone")
    set_.add_argument("drone")
    set_.add_argument("--master", required=True, help="the body to follow")
    set_.add_argument("--shape", required=True, choices=["rectangle", "square", "trapezoid"])
    set_.add_argument("--distance", type=float, help="L, m (a square defaults it to Lp)")
    set_.add_argument("--side", choices=["left", "right"], help="default left")
    set_.add_argument("--master-span", type=float, help="Lp, m (default 0.5)")
    set_.add_argument("--slave-span", type=float, help="Lq, m (default Lp)")
    set_.add_argument("--altitude-offset", type=float, help="m above the master's segment")
    set_.add_argument("--position-tolerance", type=float, help="Delta, m")
    set_.add_argument("--yaw-tolerance-deg", type=float, help="delta, deg")
    set_.add_argument("--law", choices=["paper", "default"])
    set_.add_argument("--dry-run", action="store_true", help="check only; show the result")

    list_ = sub.add_parser("list", help="the formation graph, from its roots")
    list_.add_argument("--json", action="store_true", help="print the API's JSON")

    show = sub.add_parser("show", help="one drone's assignment, as JSON")
    show.add_argument("drone")

    clear = sub.add_parser("clear", help="clear one drone's formation (it hovers)")
    clear.add_argument("drone")

    apply = sub.add_parser("apply", help="set several drones at once from a YAML/JSON file")
    apply.add_argument("file", type=Path, help="a list of {drone, spec} (spec null clears)")
    apply.add_argument("--dry-run", action="store_true")
    apply.add_argument("--replace", action="store_true", help="clear every drone not listed")


SPEC_OPTIONS = {
    "master": "master",
    "shape": "shape",
    "distance": "distance_m",
    "side": "side",
    "master_span": "master_span_m",
    "slave_span": "slave_span_m",
    "altitude_offset": "altitude_offset_m",
    "position_tolerance": "position_tolerance_m",
    "yaw_tolerance_deg": "yaw_tolerance_deg",
    "law": "law",
}


def spec_from(args: argparse.Namespace) -> dict[str, Any]:
    """The FormationSpec JSON that the options give (unset ones left to the defaults)."""
    return {
        field: getattr(args, option)
        for option, field in SPEC_OPTIONS.items()
        if getattr(args, option) is not None
    }


def print_plan(plan: dict[str, Any]) -> None:
    head = "dry run: nothing changed" if plan["dry_run"] else "applied"
    print(head)
    for change in plan["changes"]:
        rev = f" (revision {change['revision']})" if change.get("revision") else ""
        print(f"  {change['drone']}: {change['action']}{rev}")
    for warning in plan["warnings"]:
        loc = ".".join(str(p) for p in warning["loc"])
        print(f"  warning: {loc}: {warning['msg']}")
    print("\n".join(tree(plan["graph"]["roots"])) or "(no formations)")


def run(args: argparse.Namespace) -> int:
    client = client_from(args)
    try:
        if args.action == "set":
            out = client.put(
                f"/api/v1/formations/{args.drone}", spec_from(args), dry_run=args.dry_run
            )
            if args.dry_run:
                print_plan(out)
            else:
                spec = out["spec"]
                print(
                    f"{out['drone']} follows {spec['master']}: {spec['shape']} on the "
                    f"{spec['side']}, L={spec['distance_m']} m (revision {out['revision']})"
                )
        elif args.action == "list":
            graph = client.get("/api/v1/formations")
            if args.json:
                print(json.dumps(graph, indent=2))
            else:
                print("\n".join(tree(graph["roots"])) or "(no formations)")
                if graph["unassigned"]:
                    print(f"unassigned: {', '.join(graph['unassigned'])}")
        elif args.action == "show":
            print(json.dumps(client.get(f"/api/v1/formations/{args.drone}"), indent=2))
        elif args.action == "clear":
            client.delete(f"/api/v1/formations/{args.drone}")
            print(f"{args.drone}: formation cleared; told to hover")
        elif args.action == "apply":
            try:
                items = yaml.safe_load(args.file.read_text(encoding="utf-8"))
            except (OSError, yaml.YAMLError) as err:
                print(f"wingman formation: cannot read {args.file}: {err}", file=sys.stderr)
                return 2
            print_plan(
                client.put("/api/v1/formations", items, dry_run=args.dry_run, replace=args.replace)
            )
    except WingmanError as err:
        print(f"wingman formation: {err}", file=sys.stderr)
        return 1
    return 0
