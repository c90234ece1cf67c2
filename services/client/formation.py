"""``wingman formation set|list|show|clear|apply``: formations, through the API.

wingman formation set d2 --master d1 --shape square
wingman formation set d3 --master d1 --shape rectangle --distance 2 --side right --dry-run
wingman formation list
wingman formation clear d2
wingman formation clear --all
wingman formation restore                 # re-apply what was in force at the last stop
wingman formation apply batch.yaml        # a list of {drone, spec}; all or nothing
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

import yaml

from services.client.http import ApiRequestError, add_client_arguments, client_from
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
    set_.add_argument(
        "--master-span", type=float, help="Lp, m (default: the master's marker_span_m)"
    )
    set_.add_argument(
        "--slave-span",
        type=float,
        help="Lq, m (default Lp; a trapezoid needs its own)",
    )
    set_.add_argument("--altitude-offset", type=float, help="m above the master's segment")
    set_.add_argument("--position-tolerance", type=float, help="Delta, m")
    set_.add_argument("--yaw-tolerance-deg", type=float, help="delta, deg")
    set_.add_argument("--law", choices=["paper", "default", "predictive"])
    set_.add_argument("--dry-run", action="store_true", help="check only; show the result")

    list_ = sub.add_parser("list", help="the formation graph, from its roots")
    list_.add_argument("--json", action="store_true", help="print the API's JSON")

    show = sub.add_parser("show", help="one drone's assignment, as JSON")
    show.add_argument("drone")

    clear = sub.add_parser("clear", help="clear a drone's formation (it hovers), or --all")
    clear.add_argument("drone", nargs="?")
    clear.add_argument("--all", action="store_true", help="every drone's formation")

    restore = sub.add_parser(
        "restore", help="re-apply the formations in force when this run of `wingman up` started"
    )
    restore.add_argument("--dry-run", action="store_true")

    apply = sub.add_parser("apply", help="set several drones at once from a YAML/JSON file")
    apply.add_argument("file", type=Path, help="a list of {drone, spec} (spec null clears)")
    apply.add_argument("--dry-run", action="store_true")
    apply.add_argument("--replace", action="store_true", help="clear every drone not listed")
    for action in (set_, list_, show, clear, restore, apply):  # `formation set ... --config F`
        add_client_arguments(action, again=True)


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


#: a FormationSpec field -> the `formation set` option that gives it
OPTION_OF = {field: "--" + option.replace("_", "-") for option, field in SPEC_OPTIONS.items()}


def in_option_terms(err: ApiRequestError) -> str:
    """The API's problems with ``formation set``'s options named, not the JSON's fields:
    ``body.0.spec.slave_span_m: ... slave_span_m ...`` -> ``--slave-span: ... --slave-span``."""
    if not isinstance(err.detail, list):
        return str(err)
    fields = [f for f in OPTION_OF if "_" in f]  # not 'master', 'side': plain words too
    pattern = re.compile(r"\b(" + "|".join(map(re.escape, fields)) + r")\b")
    lines = [f"HTTP {err.status}"]
    for item in err.detail:
        if not isinstance(item, dict):
            lines.append(f"  {item}")
            continue
        loc = [str(p) for p in item.get("loc", [])]
        where = OPTION_OF.get(loc[-1]) if loc else None
        if where is None:
            where = (
                "drone" if loc[-2:] == ["0", "drone"] or loc[-1:] == ["drone"] else ".".join(loc)
            )
        msg = pattern.sub(lambda m: OPTION_OF[m.group(1)], str(item.get("msg", "")))
        lines.append(f"  {where}: {msg}" if where else f"  {msg}")
    return "\n".join(lines)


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
    print_warnings(plan)
    print("\n".join(tree(plan["graph"]["roots"])) or "(no formations)")


def print_warnings(plan: dict[str, Any]) -> None:
    for warning in plan["warnings"]:
        loc = [str(p) for p in warning["loc"]]
        where = OPTION_OF.get(loc[-1], ".".join(loc)) if loc else ""
        print(f"  warning: {where}: {warning['msg']}")


def run(args: argparse.Namespace) -> int:
    client = client_from(args)
    try:
        if args.action == "set":
            # the batch route, to have the warnings of every set, not only of a dry run
            try:
                plan = client.put(
                    "/api/v1/formations",
                    [{"drone": args.drone, "spec": spec_from(args)}],
                    dry_run=args.dry_run,
                )
            except ApiRequestError as err:
                print(f"wingman formation set: {in_option_terms(err)}", file=sys.stderr)
                return 1
            if args.dry_run:
                print_plan(plan)
            else:
                out = plan["changes"][0]["assignment"]
                spec = out["spec"]
                print(
                    f"{out['drone']} follows {spec['master']}: {spec['shape']} on the "
                    f"{spec['side']}, L={spec['distance_m']} m, Lp={spec['master_span_m']} m, "
                    f"Lq={spec['slave_span_m']} m (revision {out['revision']})"
                )
                print_warnings(plan)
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
            if args.all == bool(args.drone):
                print("wingman formation clear: name a drone, or give --all", file=sys.stderr)
                return 2
            if args.all:
                plan = client.put("/api/v1/formations", [], replace=True)
                cleared = [c["drone"] for c in plan["changes"] if c["action"] == "clear"]
                print(
                    f"formations cleared: {', '.join(cleared)}; told to hover"
                    if cleared
                    else "no formation was in force"
                )
            else:
                client.delete(f"/api/v1/formations/{args.drone}")
                print(f"{args.drone}: formation cleared; told to hover")
        elif args.action == "restore":
            print_plan(client.post_query("/api/v1/formations/restore", dry_run=args.dry_run))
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
