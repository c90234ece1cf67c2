"""``wingman fleet new --drones 50 -o fleet.yaml [--plan plan.json]``: write a fleet file.

The file holds drones d1..dN on their own loopback addresses (127.0.1.1, ...)
with starts and marker spans, and a pointer; it is validated before it is
written. ``--plan`` also writes the formation batch for ``PUT /api/v1/formations``
(or ``wingman formation apply``) that flies the whole fleet in two chains behind
the pointer (``shared/fleet_layout.py``)::

    wingman fleet new --drones 50 -o fleet.yaml --plan plan.json
    wingman up --sim --fleet fleet.yaml
    wingman takeoff --all && wingman formation apply plan.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml
from pydantic import TypeAdapter, ValidationError

from shared.fleet import Fleet
from shared.fleet_layout import new_fleet
from shared.models import FormationSpec

HEADER = """\
# A generated fleet: `wingman fleet new {args}`.
# {drones} simulated AR.Drones on loopback addresses and a pointer; every field is
# documented in shared/fleet.py. Fly it: wingman up --sim --fleet THIS_FILE
"""


def configure(parser: argparse.ArgumentParser) -> None:
    """The fleet tool's options."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    new = sub.add_parser("new", help="write a fleet file of N simulated drones")
    new.add_argument("--drones", type=int, required=True, metavar="N", help="how many drones")
    new.add_argument(
        "--layout",
        choices=["line", "grid"],
        default="line",
        help="line: each drone starts under its goal; grid: parked in rows (default line)",
    )
    new.add_argument(
        "--spacing", type=float, default=1.5, metavar="M", help="L and grid pitch, m (1.5)"
    )
    new.add_argument(
        "--marker-span", type=float, default=1.0, metavar="M", help="every segment, m (1.0)"
    )
    new.add_argument("-o", "--output", type=Path, required=True, metavar="FILE")
    new.add_argument(
        "--plan", type=Path, metavar="FILE", help="also write the formation batch (JSON)"
    )
    new.add_argument("--force", action="store_true", help="overwrite existing files")


def run(args: argparse.Namespace) -> int:
    """Write the files; 2 on a bad option or an existing file."""
    try:
        plan = new_fleet(
            args.drones, layout=args.layout, spacing_m=args.spacing, marker_span_m=args.marker_span
        )
    except ValueError as err:
        print(f"wingman fleet new: {err}", file=sys.stderr)
        return 2
    targets = [args.output] + ([args.plan] if args.plan else [])
    existing = [str(p) for p in targets if p.exists() and not args.force]
    if existing:
        print(
            f"wingman fleet new: {', '.join(existing)} exists (--force overwrites)", file=sys.stderr
        )
        return 2
    try:
        Fleet.model_validate(plan.fleet)
        specs = TypeAdapter(list[FormationSpec]).validate_python([b["spec"] for b in plan.batch])
    except ValidationError as err:  # a bug here, not the user's: say so plainly
        print(f"wingman fleet new: generated an invalid fleet: {err}", file=sys.stderr)
        return 1
    shown = " ".join(a for a in sys.argv[sys.argv.index("new") + 1 :]) if "new" in sys.argv else ""
    text = HEADER.format(args=shown, drones=args.drones)
    text += yaml.safe_dump(plan.fleet, sort_keys=False, default_flow_style=None)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    print(f"wrote {args.output}: {args.drones} drones and a pointer ({args.layout})")
    if args.plan:
        batch = [
            {"drone": b["drone"], "spec": s.model_dump(mode="json", exclude_defaults=True)}
            for b, s in zip(plan.batch, specs, strict=True)
        ]
        args.plan.parent.mkdir(parents=True, exist_ok=True)
        args.plan.write_text(json.dumps(batch, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.plan}: {len(batch)} formations (PUT /api/v1/formations)")
    return 0
